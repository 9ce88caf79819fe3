"""The rig as a robot model: URDF text, fixed transforms and joint poses (no rclpy).

Frames (REP 103: x forward into the wind, y left, z up; docs/interfaces.md "Frames and signs"):

    tunnel --pitch (revolute, axis -y)--> body --fixed--> ft_sensor (the mounting)
                                          body --fixed--> wingbeat_motor
                                          body --stroke_left (revolute, axis +x)--> wing_left
                                          body --stroke_right (revolute, axis -x)--> wing_right

The pitch joint's position is ``TrialSpec.pitch_rad`` / ``WingState.pitch_rad`` (nose-up positive,
hence the axis -y); each stroke joint's position is the wing angle theta (positive = wings up,
theta = +theta_m at the top of the stroke), hence +x on the left wing and -x on the right one.
Sizes are the paper's Table 1; the mounting (``Mounting``) comes from the rig's configuration.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Iterable, Mapping, Optional, Sequence

from flap_common.rig import Rig

TUNNEL_FRAME = 'tunnel'
BODY_FRAME = 'body'
FT_FRAME = 'ft_sensor'
MOTOR_FRAME = 'wingbeat_motor'
WING_LEFT, WING_RIGHT = 'wing_left', 'wing_right'
PITCH_JOINT = 'pitch'
STROKE_LEFT, STROKE_RIGHT = 'stroke_left', 'stroke_right'
JOINT_NAMES = (PITCH_JOINT, STROKE_LEFT, STROKE_RIGHT)
FULL_SPAN_M = 0.675          # Table 1: tip to tip; (FULL_SPAN_M - 2 R) / 2 puts each flapping axis
WING_THICKNESS_M = 0.003     # beside the centre line
ROBOT_NAME = 'flap_rig'


@dataclass(frozen=True)
class Mounting:
    """Where ft_sensor sits in body: ``sensor_xyz_m`` (the sensor centre, body axes) and
    ``sensor_rpy_rad`` (roll, pitch, yaw about fixed x, y, z, REP 103 / URDF: F_b = R F_s)."""
    sensor_xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sensor_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ('sensor_xyz_m', 'sensor_rpy_rad'):
            raw = getattr(self, name)
            try:
                values = tuple(float(v) for v in raw)
            except (TypeError, ValueError):
                values = ()
            if len(values) != 3 or not all(math.isfinite(v) for v in values):
                raise ValueError(f'rig mounting: {name} must be three finite numbers, got {raw!r}')
            object.__setattr__(self, name, values)


def effective_rig(plan_rig: Optional[Rig], plan_sets_mounting: bool,
                  configured: Mounting) -> tuple[Rig, Optional[str]]:
    """The rig a sweep runs with: the plan's geometry (or Table 1) with the configured mounting;
    a plan whose ``rig:`` section gives ``sensor_rpy_rad`` overrides it, with a warning."""
    import dataclasses
    rig = plan_rig or Rig()
    if plan_sets_mounting:
        if tuple(rig.sensor_rpy_rad) == configured.sensor_rpy_rad:
            return rig, None
        return rig, (f'the plan\'s rig.sensor_rpy_rad {list(rig.sensor_rpy_rad)} overrides the rig '
                     f'configuration\'s {list(configured.sensor_rpy_rad)} (rig.sensor_rpy_rad in '
                     'the params file): the mounting belongs to the rig, not to a plan; remove it '
                     'from the plan unless this rig really differs')
    return dataclasses.replace(rig, sensor_rpy_rad=configured.sensor_rpy_rad), None


def _f(values: Iterable[float]) -> str:
    return ' '.join(f'{float(v):.9g}' for v in values)


def rig_urdf(rig: Rig = Rig(), mounting: Mounting = Mounting()) -> str:
    """URDF of the rig: simple shapes sized from ``rig`` (Table 1), the sensor at ``mounting``."""
    hinge_y = max(0.0, (FULL_SPAN_M - 2 * rig.tip_radius_m) / 2)
    sx, _, sz = mounting.sensor_xyz_m
    # the wing: a plate from the leading edge (le_offset_m ahead of the sensor centre) back one
    # chord, from R - l to R out from its flapping axis
    wing_x = sx + rig.le_offset_m - rig.chord_m / 2
    root = rig.tip_radius_m - rig.span_m
    mid = root + rig.span_m / 2
    wing_box = _f((rig.chord_m, rig.span_m, WING_THICKNESS_M))

    def link(name: str, geometry: str = '', xyz=(0, 0, 0), colour: str = '') -> str:
        if not geometry:
            return f'  <link name="{name}"/>'
        mat = f'<material name="{colour}"/>' if colour else ''
        return (f'  <link name="{name}">\n    <visual><origin xyz="{_f(xyz)}" rpy="0 0 0"/>'
                f'<geometry>{geometry}</geometry>{mat}</visual>\n  </link>')

    def joint(name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit='') -> str:
        ax = f'<axis xyz="{_f(axis)}"/>' if axis is not None else ''
        return (f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>{ax}{limit}</joint>')

    a = rig.amplitude_rad
    stroke_limit = f'<limit lower="{-1.2 * a:.6g}" upper="{1.2 * a:.6g}" effort="0" velocity="100"/>'
    pitch_limit = '<limit lower="-0.785398" upper="0.785398" effort="0" velocity="1"/>'
    parts = [
        '<?xml version="1.0"?>',
        "<!-- generated by flap_common.rig_model from the rig configuration; signs: "
        "docs/interfaces.md \"Frames and signs\" -->",
        f'<robot name="{ROBOT_NAME}">',
        '  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>',
        '  <material name="blue"><color rgba="0.2 0.4 0.9 0.8"/></material>',
        '  <material name="orange"><color rgba="1.0 0.5 0.1 1"/></material>',
        link(TUNNEL_FRAME),
        link(BODY_FRAME, '<box size="0.2 0.04 0.04"/>', (sx, 0, sz - 0.04), 'grey'),
        link(FT_FRAME, '<cylinder radius="0.038" length="0.03"/>', (0, 0, 0), 'orange'),
        link(MOTOR_FRAME),
        link(WING_LEFT, f'<box size="{wing_box}"/>', (0, mid, 0), 'blue'),
        link(WING_RIGHT, f'<box size="{wing_box}"/>', (0, -mid, 0), 'blue'),
        joint(PITCH_JOINT, 'revolute', TUNNEL_FRAME, BODY_FRAME, axis=(0, -1, 0), limit=pitch_limit),
        joint('ft_mount', 'fixed', BODY_FRAME, FT_FRAME, mounting.sensor_xyz_m, mounting.sensor_rpy_rad),
        joint('motor_mount', 'fixed', BODY_FRAME, MOTOR_FRAME),
        joint(STROKE_LEFT, 'revolute', BODY_FRAME, WING_LEFT, (wing_x, hinge_y, sz), axis=(1, 0, 0),
              limit=stroke_limit),
        joint(STROKE_RIGHT, 'revolute', BODY_FRAME, WING_RIGHT, (wing_x, -hinge_y, sz), axis=(-1, 0, 0),
              limit=stroke_limit),
        '</robot>',
    ]
    return '\n'.join(parts) + '\n'


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]


@dataclass(frozen=True)
class FrameTransform:
    """child's pose in parent: translation [m] and unit quaternion (x, y, z, w)."""
    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def parse_joints(urdf: str) -> list[Joint]:
    """The joints of a URDF text (ValueError naming the problem if it is not one)."""
    try:
        robot = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise ValueError(f'robot description is not valid XML: {exc}') from exc
    if robot.tag != 'robot':
        raise ValueError(f'robot description: root element is <{robot.tag}>, not <robot>')

    def vec(el, attr, default):
        if el is None or el.get(attr) is None:
            return default
        values = tuple(float(v) for v in el.get(attr).split())
        if len(values) != 3:
            raise ValueError(f'robot description: {attr}="{el.get(attr)}" needs three numbers')
        return values

    joints = []
    for j in robot.findall('joint'):
        origin = j.find('origin')
        parent, child = j.find('parent'), j.find('child')
        if parent is None or child is None:
            raise ValueError(f'robot description: joint {j.get("name")!r} lacks a parent or child')
        joints.append(Joint(j.get('name', ''), j.get('type', ''), parent.get('link', ''),
                            child.get('link', ''), vec(origin, 'xyz', (0.0, 0.0, 0.0)),
                            vec(origin, 'rpy', (0.0, 0.0, 0.0)), vec(j.find('axis'), 'xyz', (1.0, 0.0, 0.0))))
    return joints


def quaternion_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll) (URDF / REP 103 fixed axes)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def _qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def _axis_angle(axis, angle):
    n = math.sqrt(sum(v * v for v in axis)) or 1.0
    s = math.sin(angle / 2) / n
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2))


def fixed_transforms(joints: Sequence[Joint]) -> list[FrameTransform]:
    """Transforms of the fixed joints (what /tf_static carries)."""
    return [FrameTransform(j.parent, j.child, j.xyz, quaternion_rpy(*j.rpy))
            for j in joints if j.kind == 'fixed']


def joint_transforms(joints: Sequence[Joint], positions: Mapping[str, float]) -> list[FrameTransform]:
    """Transforms of the moving joints at ``positions`` [rad] (what /tf carries); a joint
    without a position is left out (not drawn at a made-up angle)."""
    out = []
    for j in joints:
        if j.kind in ('revolute', 'continuous') and j.name in positions:
            q = _qmul(quaternion_rpy(*j.rpy), _axis_angle(j.axis, float(positions[j.name])))
            out.append(FrameTransform(j.parent, j.child, j.xyz, q))
    return out


def joint_positions(pitch_rad: float, theta_rad: float) -> dict[str, float]:
    """Joint positions of the rig from the measured pitch and wing angle (both wings alike)."""
    return {PITCH_JOINT: float(pitch_rad), STROKE_LEFT: float(theta_rad), STROKE_RIGHT: float(theta_rad)}


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Print the rig's URDF: ``python -m flap_common.rig_model [--sensor-rpy R P Y] [--sensor-xyz X Y Z]``."""
    import argparse
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument('--sensor-rpy', nargs=3, type=float, default=(0.0, 0.0, 0.0), metavar=('R', 'P', 'Y'))
    ap.add_argument('--sensor-xyz', nargs=3, type=float, default=(0.0, 0.0, 0.0), metavar=('X', 'Y', 'Z'))
    args = ap.parse_args(argv)
    print(rig_urdf(Rig(), Mounting(tuple(args.sensor_xyz), tuple(args.sensor_rpy))), end='')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
