"""The coefficient reduction of a body-axes wrench (DESIGN.md definitions, the paper's Eq. 1-3).

lift = Fx sin(a) + Fz cos(a), drag = Fz sin(a) - Fx cos(a), the pitch moment about the
leading edge M_LE = -Ty - le_offset Fz; C = force / (q S), C_M,LE = M_LE / (q S c) with
q = 0.5 rho U^2. Works on floats and on numpy arrays alike (the offline reduction's (k,) columns,
the sweep's drift check's scalars).
"""
from __future__ import annotations

import math
from typing import Any


def dynamic_pressure(air_density_kgpm3: float, wind_speed_mps: float) -> float:
    """q = 0.5 rho U^2 [Pa]."""
    return 0.5 * air_density_kgpm3 * wind_speed_mps ** 2


def coefficients(fx: Any, fz: Any, ty: Any, alpha_rad: float, q_pa: float, rig: Any) -> dict[str, Any]:
    """cl, cd, cm_le, cn of body-axes Fx, Fz, Ty at pitch ``alpha_rad`` and dynamic pressure ``q_pa``.

    ``rig`` needs ``wing_area_m2``, ``chord_m`` and ``le_offset_m`` (a flap_common.rig.Rig)."""
    m_le = -ty - rig.le_offset_m * fz
    sa, ca = math.sin(alpha_rad), math.cos(alpha_rad)
    lift = fx * sa + fz * ca
    drag = fz * sa - fx * ca
    qs = q_pa * rig.wing_area_m2
    return {'cl': lift / qs, 'cd': drag / qs, 'cm_le': m_le / (qs * rig.chord_m), 'cn': fz / qs}
