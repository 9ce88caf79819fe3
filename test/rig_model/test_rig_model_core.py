"""The rig's URDF and transforms (flap_common.rig_model), against independent derivations:
rotations against Rig.sensor_rotation (rotation_rpy), signs against the picture of the rig."""
import math
from pathlib import Path

import numpy as np
import pytest

from flap_common import rig_model as M
from flap_common.rig import Rig, rotation_rpy

ROOT = Path(__file__).resolve().parents[2]


def matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def by_child(transforms):
    return {t.child: t for t in transforms}


@pytest.mark.parametrize('rpy', [(0.0, 0.0, 0.0), (0.1, -0.2, 3.578), (-1.0, 0.7, -2.0)])
def test_body_to_ft_sensor_is_the_configured_mounting(rpy):
    urdf = M.rig_urdf(Rig(), M.Mounting((0.01, -0.02, 0.03), rpy))
    t = by_child(M.fixed_transforms(M.parse_joints(urdf)))['ft_sensor']
    assert t.parent == 'body' and t.translation == pytest.approx((0.01, -0.02, 0.03))
    # the same R the analysis rotates /ft/wrench with (F_b = R F_s)
    np.testing.assert_allclose(matrix(t.rotation), Rig(sensor_rpy_rad=rpy).sensor_rotation, atol=1e-12)


def test_signs_nose_up_pitch_and_wings_up():
    joints = M.parse_joints(M.rig_urdf())
    tf = by_child(M.joint_transforms(joints, M.joint_positions(math.radians(10), math.radians(30))))
    nose = matrix(tf['body'].rotation) @ np.array([1.0, 0.0, 0.0])
    assert nose[2] > 0.17, 'positive pitch_rad lifts the nose (+x toward +z)'
    left_tip = matrix(tf['wing_left'].rotation) @ np.array([0.0, 1.0, 0.0])
    right_tip = matrix(tf['wing_right'].rotation) @ np.array([0.0, -1.0, 0.0])
    assert left_tip[2] == pytest.approx(0.5) and right_tip[2] == pytest.approx(0.5), \
        'theta = +theta_m (top of stroke) puts both wings up'
    assert tf['wing_left'].translation[1] > 0 > tf['wing_right'].translation[1]


def test_sizes_are_table_1():
    rig = Rig()
    joints = {j.name: j for j in M.parse_joints(M.rig_urdf(rig))}
    hinge = joints['stroke_left'].xyz[1]
    assert 2 * (hinge + rig.tip_radius_m) == pytest.approx(0.675), 'full span 67.5 cm'
    assert 'box size="0.1 0.25 0.003"' in M.rig_urdf(rig), 'wing: chord 10 cm x span 25 cm'


def test_a_missing_joint_position_is_not_drawn():
    joints = M.parse_joints(M.rig_urdf())
    assert {t.child for t in M.joint_transforms(joints, {'pitch': 0.1})} == {'body'}


def test_installed_urdf_is_the_generated_default():
    assert (ROOT / 'src/flap_common/urdf/flap_rig.urdf').read_text() == M.rig_urdf(), \
        'regenerate it: python -m flap_common.rig_model > src/flap_common/urdf/flap_rig.urdf'


def test_bad_mounting_and_bad_urdf_are_named():
    with pytest.raises(ValueError, match='sensor_rpy_rad'):
        M.Mounting(sensor_rpy_rad=(0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match='not valid XML'):
        M.parse_joints('<robot')


def test_plan_mounting_overrides_the_rig_configuration_only_with_a_warning():
    configured = M.Mounting(sensor_rpy_rad=(0.0, 0.0, 3.5))
    rig, warning = M.effective_rig(None, False, configured)
    assert rig.sensor_rpy_rad == (0.0, 0.0, 3.5) and warning is None
    rig, warning = M.effective_rig(Rig(chord_m=0.2), False, configured)
    assert rig.chord_m == 0.2 and rig.sensor_rpy_rad == (0.0, 0.0, 3.5) and warning is None
    rig, warning = M.effective_rig(Rig(sensor_rpy_rad=(0.0, 0.0, 1.0)), True, configured)
    assert rig.sensor_rpy_rad == (0.0, 0.0, 1.0) and 'overrides' in warning


def test_rpy_matches_rotation_rpy_for_random_angles():
    rng = np.random.default_rng(1)
    for rpy in rng.uniform(-3, 3, (20, 3)):
        np.testing.assert_allclose(matrix(M.quaternion_rpy(*rpy)), rotation_rpy(*rpy), atol=1e-12)
