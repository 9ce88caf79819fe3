"""Wind-off flapping trials (U = 0): the wings' gravity and inertia bias, and its subtraction.

With the fan off there is no q, so a wind-off trial carries only its mean body wrench. Cycle
averaging removes periodic inertia only when the wing's mean position is the midstroke; the
four-bar's mean sin(theta) is not zero, so a wings-on mean wrench keeps a small gravity/inertia
bias that scales with neither q nor alpha's aerodynamics. Subtracting the wind-off trial at the
same body_config, wings, f and alpha (dimensional mean wrenches, before the coefficients are
formed at the wind-on trial's own q) removes it. Stds are left as measured (the wind-off mean's
own scatter is far smaller than the wind-on cycle-to-cycle spread).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Iterable

import numpy as np

from flap_common.rig import Rig

from .records import TrialRow
from .reduction import coefficients

WRENCH = ('fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm')


def _wrench(row: TrialRow) -> np.ndarray:
    return np.array([getattr(row, k) for k in WRENCH], dtype=float)


def _key(row: TrialRow, f_tol: float, a_tol: float) -> tuple:
    return (row.body_config, row.wings_attached, round(row.frequency_hz / f_tol), round(row.pitch_rad / a_tol))


def subtract_wind_off(rows: Iterable[TrialRow], rig: Rig, f_tol_hz: float = 0.01,
                      alpha_tol_rad: float = math.radians(0.05)) -> tuple[list[TrialRow], list[str]]:
    """Rows with the matching wind-off mean wrench subtracted from every wind-on trial that has one.

    Returns (rows in the same order, notes). Wind-on trials without a wind-off match are kept as
    they are and named in a note (per body_config, wings state) so a mixed set is visible.
    """
    rows = list(rows)
    off: dict[tuple, list[TrialRow]] = {}
    for r in rows:
        if r.valid and r.wind_off and np.all(np.isfinite(_wrench(r))):
            off.setdefault(_key(r, f_tol_hz, alpha_tol_rad), []).append(r)
    out, missing = [], 0
    for r in rows:
        if not r.valid or r.wind_off or not off:
            out.append(r)
            continue
        match = off.get(_key(r, f_tol_hz, alpha_tol_rad))
        w = _wrench(r)
        if not match or not np.all(np.isfinite(w)):
            missing += 1
            out.append(r)
            continue
        bias = np.mean([_wrench(m) for m in match], axis=0)
        wb = w - bias
        c = coefficients(wb, r.pitch_rad, r.wind_speed_mps, r.air_density_kgpm3, rig)
        ids = ','.join(m.trial_id for m in match)
        msg = '; '.join(x for x in (r.message, f'wind-off trial {ids} subtracted') if x)
        out.append(replace(r, cl=float(c['cl'][0]), cd=float(c['cd'][0]), cm_le=float(c['cm_le'][0]),
                           cn=float(c['cn'][0]), wind_off_subtracted=True, message=msg,
                           **dict(zip(WRENCH, (float(v) for v in wb)))))
    notes = []
    if off and missing:
        notes.append(f'wind-off subtraction: {missing} wind-on trial(s) have no matching wind-off trial '
                     '(same body, wings, f, alpha) and are kept unsubtracted')
    return out, notes
