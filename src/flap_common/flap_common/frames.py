"""Frames: the RPY rotation of REP 103 and the sensor-to-body transform of a wrench.

``sensor_rpy_rad`` (roll, pitch, yaw of the ft_sensor axes in the body frame) gives
R = Rz(yaw) Ry(pitch) Rx(roll), fixed axes x, y, z; F_body = R F_sensor (same origin).
"""
from __future__ import annotations

import math
from typing import Sequence


def rotation_rpy(roll: float, pitch: float, yaw: float):
    """3x3 numpy R = Rz(yaw) Ry(pitch) Rx(roll) (fixed axes x, y, z; REP 103)."""
    import numpy as np
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def wrench_to_body(wrench: Sequence[float], rpy: Sequence[float]) -> list[float]:
    """One sensor-axes wrench [fx fy fz tx ty tz] in the body frame (F_b = R F_s, T_b = R T_s)."""
    rot = rotation_rpy(*(float(v) for v in rpy))
    f = rot @ [float(v) for v in wrench[:3]]
    t = rot @ [float(v) for v in wrench[3:6]]
    return [float(v) for v in f] + [float(v) for v in t]


def wrench_to_sensor(body, rotation):
    """(n, 6) body-frame wrenches -> sensor axes: F_s = R^T F_b, T_s = R^T T_b (same origin)."""
    import numpy as np
    out = np.empty_like(body)
    out[:, :3] = body[:, :3] @ rotation       # row vectors: (R^T f)^T = f^T R
    out[:, 3:] = body[:, 3:] @ rotation
    return out
