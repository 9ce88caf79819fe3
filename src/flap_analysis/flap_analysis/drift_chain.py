"""The drift followed by the chain of wind-on offsets (issue 27, plans/paper-fast.yaml).

A plan with one tare per rig and wind speed (``tare: {when: model, model_scope: wind_speed}``)
no longer resets the sensor's drift at every angle; its wind-on offsets (wings parked, taken
before and after every trial, ``share_offsets``: one offset is a trial's after and the next
one's before) follow it instead. Two consecutive offsets at the same rig, U and alpha differ
only by the drift between them (nothing moved); across a pitch move the physics changes, and
the drift over the few seconds of the move is carried at the rate of the links just before and
just after it. Summing the same-angle increments
from the block's first offset gives the drift since the tare, D(t), at every offset; a trial
gets the mean of D at its before and after offsets subtracted (in body axes), as if the sensor
had been tared just before it.

Assumptions, stated in the notes: the drift rate does not jump during a pitch move (it takes
seconds, a trial tens of seconds); the chain's own noise
accumulates as a random walk of the offsets' noise (reported: the RMS of the same-angle
increments and the chain's length bound it). A re-tare after a suspend shows as a same-angle
jump and is followed like drift, which is what it is to the tared readings.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

from flap_common.rig import Rig

from .records import TrialRow
from .reduction import coefficients, to_body

WRENCH = ('fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm')


def _nominal_u(r: TrialRow) -> float:
    return r.nominal_wind_speed_mps if math.isfinite(r.nominal_wind_speed_mps) else r.wind_speed_mps


def chain_drift(points: list[tuple[int, float, np.ndarray]], alpha_tol_rad: float = 1e-6
                ) -> dict[int, np.ndarray]:
    """stamp -> drift since the block's first offset, from (stamp_ns, alpha, offsets (6,)) points."""
    pts = []
    for p in sorted(points, key=lambda p: p[0]):
        if not pts or pts[-1][0] != p[0]:
            pts.append(p)
    # the drift rate of each same-angle link [per ns], to carry the drift across a move
    rates = [None] * len(pts)
    for i in range(1, len(pts)):
        if abs(pts[i - 1][1] - pts[i][1]) <= alpha_tol_rad and pts[i][0] > pts[i - 1][0]:
            rates[i] = (pts[i][2] - pts[i - 1][2]) / (pts[i][0] - pts[i - 1][0])
    out: dict[int, np.ndarray] = {}
    d = np.zeros(6)
    for i, (stamp, alpha, v) in enumerate(pts):
        if i:
            if rates[i] is not None:
                d = d + (v - pts[i - 1][2])
            else:       # a move: the mean of the rates just before and just after, over its duration
                near = [r for r in (_last(rates, i), _next(rates, i)) if r is not None]
                if near:
                    d = d + np.mean(near, axis=0) * (stamp - pts[i - 1][0])
        out[stamp] = d.copy()
    return out


def chain_steps(points: list[tuple[int, float, np.ndarray]], alpha_tol_rad: float = 1e-6) -> dict[int, int]:
    """stamp -> how many pitch moves the chain has crossed since the block's first offset."""
    out: dict[int, int] = {}
    k, prev = 0, None
    for stamp, alpha, _ in sorted(points, key=lambda p: p[0]):
        if prev is not None and abs(alpha - prev) > alpha_tol_rad:
            k += 1
        out.setdefault(stamp, k)
        prev = alpha
    return out


def chain_slope_variance(alpha_rad: Sequence[float], steps: Sequence[int], step_var_nm2: Sequence[float],
                         qsc_nm: Sequence[float], chains: Optional[Sequence] = None) -> float:
    """The variance the chain's random walk adds to an OLS slope of C_M against alpha.

    Inside one angle's run of offsets the chain's errors telescope; each pitch move starts the
    next run from the last one's estimate, so the drift's error after k moves is a random walk
    of k steps, each of the variance of a same-angle increment (twice an offset's own variance;
    ``step_var_nm2`` per trial, in the pitch moment). Two trials of one chain (``chains``: a
    label per trial, default all one) after j and k moves share min(j, k) steps; trials of
    different chains share none: var(slope) = sum_jk c_j c_k s_j s_k min(k_j, k_k) [same chain],
    c = the OLS weights over q S c. A smooth error like this moves the whole line, so the fit's
    residuals never see it."""
    a = np.asarray(alpha_rad, dtype=float)
    k = np.asarray(steps, dtype=float)
    q = np.asarray(qsc_nm, dtype=float)
    sd = np.sqrt(np.asarray(step_var_nm2, dtype=float))
    dx = a - a.mean()
    sxx = float(dx @ dx)
    if a.size < 2 or sxx == 0 or not np.all(np.isfinite(sd)):
        return math.nan
    c = dx / sxx / q * sd
    cov = np.minimum.outer(k, k)
    if chains is not None:
        labels = list(chains)
        cov = cov * np.array([[x == y for y in labels] for x in labels], dtype=float)
    return float(c @ cov @ c)


def _last(rates: list, i: int):
    for j in range(i - 1, 0, -1):
        if rates[j] is not None:
            return rates[j]
    return None


def _next(rates: list, i: int):
    for j in range(i + 1, len(rates)):
        if rates[j] is not None:
            return rates[j]
    return None


def correct_rows(rows: Iterable[TrialRow], records: Mapping[tuple[str, str], list], rig: Rig
                 ) -> tuple[list[TrialRow], list[str]]:
    """Rows with the chained drift subtracted; (rows in order, notes).

    ``records``: flap_analysis.drift_correction.read_drift_records (wind-on records only are
    used; a trial's last accepted record is its bracket). Rows without a record are kept as they
    are and counted in a note.
    """
    rows = list(rows)
    brackets: dict[tuple[str, str], object] = {}
    for key, recs in records.items():
        usable = [r for r in recs if r.method == 'wind_on' and r.before_ns > 0 and r.after_ns > 0]
        if usable:
            brackets[key] = ([r for r in usable if r.accepted] or usable)[-1]
    blocks: dict[tuple, list] = {}
    for r in rows:
        rec = brackets.get((r.sweep_id, r.trial_id))
        if rec is None or not r.valid:
            continue
        key = (r.sweep_id, r.body_config, r.wings_attached, round(_nominal_u(r), 6))
        blocks.setdefault(key, []).extend([(rec.before_ns, r.pitch_rad, np.array(rec.before, dtype=float)),
                                           (rec.after_ns, r.pitch_rad, np.array(rec.after, dtype=float))])
    drift = {k: chain_drift(v) for k, v in blocks.items()}
    steps = {k: chain_steps(v) for k, v in blocks.items()}
    step_var = {k: step_variance(v) for k, v in blocks.items()}
    out, missing, notes = [], 0, []
    for r in rows:
        rec = brackets.get((r.sweep_id, r.trial_id))
        w = np.array([getattr(r, k) for k in WRENCH], dtype=float)
        if rec is None or not r.valid or not np.all(np.isfinite(w)):
            missing += r.valid
            out.append(r)
            continue
        block = (r.sweep_id, r.body_config, r.wings_attached, round(_nominal_u(r), 6))
        d_chain = drift[block]
        d = 0.5 * (d_chain[rec.before_ns] + d_chain[rec.after_ns])
        wb = w - to_body(d, rig)[0]
        fields = dict(zip(WRENCH, (float(v) for v in wb)))
        if not r.wind_off:
            c = coefficients(wb, r.pitch_rad, r.wind_speed_mps, r.air_density_kgpm3, rig)
            fields.update(cl=float(c['cl'][0]), cd=float(c['cd'][0]), cm_le=float(c['cm_le'][0]),
                          cn=float(c['cn'][0]))
        msg = '; '.join(x for x in (r.message, 'drift chained from the wind-on offsets') if x)
        out.append(replace(r, message=msg, drift_chain_step=steps[block][rec.before_ns],
                           drift_chain_var_nm2=step_var[block], **fields))
    for key, pts in sorted(blocks.items(), key=lambda kv: str(kv[0])):
        d = np.array(list(drift[key].values()))
        same = _same_angle_increments(pts)
        notes.append(f'drift chain {key[1]} {"wings" if key[2] else "body-only"} U {key[3]:g} m/s: '
                     f'{len(d)} offsets, drift since the tare up to {np.abs(d[:, 4]).max():.2g} N m in the '
                     f'pitch moment (T_y); same-angle increments RMS {same:.2g} N m (the chain\'s noise '
                     'grows as their random walk)')
    if missing and brackets:
        notes.append(f'drift chain: {missing} valid trial(s) without wind-on offsets are not corrected')
    return out, notes


def step_variance(points: list, alpha_tol_rad: float = 1e-6) -> float:
    """The variance of one step of the chain's random walk in the pitch moment [N^2 m^2]: twice
    an offset's own noise variance (a run's last offset minus its first), from the offsets.

    The chain follows the drift itself; what it gets wrong is the offsets' noise. Three
    consecutive offsets at one angle give two links; their increments differ by the noise alone
    when the drift is linear over the pair: d = D2 - rho D1 (rho = dt2 / dt1) has variance
    sigma^2 (1 + (1 + rho)^2 + rho^2). Without such a triple (one trial per angle) the mean square
    of the same-angle increments is used, drift included: an upper bound."""
    pts = sorted({p[0]: p for p in points}.values(), key=lambda p: p[0])
    ests = []
    for a, b, c in zip(pts, pts[1:], pts[2:]):
        if abs(a[1] - b[1]) > alpha_tol_rad or abs(b[1] - c[1]) > alpha_tol_rad:
            continue
        dt1, dt2 = b[0] - a[0], c[0] - b[0]
        if dt1 <= 0 or dt2 <= 0:
            continue
        rho = dt2 / dt1
        d = (c[2][4] - b[2][4]) - rho * (b[2][4] - a[2][4])
        ests.append(d * d / (1.0 + (1.0 + rho) ** 2 + rho ** 2))
    if ests:
        return 2.0 * float(np.mean(ests))
    return _same_angle_increments(points) ** 2


def _same_angle_increments(points: list) -> float:
    pts = sorted({p[0]: p for p in points}.values(), key=lambda p: p[0])
    inc = [b[2][4] - a[2][4] for a, b in zip(pts, pts[1:]) if abs(a[1] - b[1]) <= 1e-6]
    return float(np.sqrt(np.mean(np.square(inc)))) if inc else math.nan


def subtract_chained_drift(rows: Iterable[TrialRow], bags: Iterable, rig: Rig,
                           issues: Optional[list] = None) -> tuple[list[TrialRow], list[str]]:
    """correct_rows with the records read from ``bags`` (flap-analyze --drift-chain)."""
    from .drift_correction import read_drift_records
    return correct_rows(rows, read_drift_records(list(bags), issues), rig)
