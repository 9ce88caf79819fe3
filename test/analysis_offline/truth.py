"""A synthetic campaign with a known truth, shared by the end-to-end tests."""
from __future__ import annotations

import math

import numpy as np

from support.synthetic import SetTruth, campaign_trials

ANGLES_DEG = (-12, -9, -6, -3, 0, 3, 6, 9, 12)
ANGLES = [math.radians(a) for a in ANGLES_DEG]
A0 = -0.60                       # gliding slope [1/rad]
BODY = SetTruth(slope_cm=0.30, intercept_cm=0.05, cl_slope=0.8, cl0=0.02, cd0=0.15)
SCATTER = 0.003                  # trial-to-trial cm_le scatter (wings-on and body-only alike)


def wing_truth(f: float, u: float) -> SetTruth:
    st_like = f / u
    return SetTruth(slope_cm=A0 * (1 + 1.5 * st_like ** 2), intercept_cm=-0.02 - 0.01 * st_like,
                    cl_slope=3.0 + 0.5 * st_like, cl0=0.1, cd0=0.05 + 0.02 * st_like)


SETS = {('half', u, f): wing_truth(f, u) for u in (3.0, 5.0) for f in (0.0, 2.0, 4.0)}


def trials(**kw):
    return campaign_trials(SETS, ANGLES, BODY, n_wingbeats=8, glide_s=1.5, scatter=SCATTER, seed=7, **kw)


def true_x_ac(st: SetTruth) -> float:
    """-d cm_le/d alpha / d cn/d alpha over the campaign's angles (least squares, noiseless)."""
    a = np.array(ANGLES)
    cl = st.cl0 + st.cl_slope * a
    cn = cl * np.cos(a) + st.cd0 * np.sin(a)
    return -st.slope_cm / np.polyfit(a, cn, 1)[0]


def expected_slope_se() -> float:
    """SE of a slope from 9 angles when each subtracted trial has scatter sqrt(2) * SCATTER."""
    a = np.array(ANGLES)
    return math.sqrt(2) * SCATTER / math.sqrt(np.sum((a - a.mean()) ** 2))
