"""reduce_trial: one TrialWindow -> one cycle-averaged TrialRow (DESIGN.md frames and signs).

Flapping trials average exactly the first ``n_wingbeats`` complete wingbeats (consecutive
/motor/wingbeat stamps inside the window, counters consecutive when known); each wingbeat is
the mean of its samples in [stamp_k, stamp_k+1) and the trial value is the mean over wingbeats,
so periodic content cancels cycle by cycle. Gliding trials (f = 0) average the whole window;
their std is that of 1 s block means. Anything that would need silent patching gives an
invalid row whose message names the trial and the problem.

/ft/wrench is in the sensor's own axes: every mean wrench is rotated into the body frame by the
rig's mounting (F_b = R F_s, T_b = R T_s, R = Rz(yaw) Ry(pitch) Rx(roll)) before M, L, D, N are
formed; the rotation is linear, so rotating the means equals averaging rotated samples.
Wind-off trials (the spec's U = 0) have no q: they are reduced to their mean body wrench only
(coefficients NaN), for the wind-off subtraction (``Campaign(wind_off_subtract=True)``).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from flap_common.coefficients import coefficients as reduce_coefficients, dynamic_pressure
from flap_common.rig import Rig

from .assembler import NS, TrialWindow
from .records import TrialRow
from .settle_check import settle_z

GLIDE_BLOCK_S = 1.0
WIND_NOT_MEASURED = 'wind speed not measured'
MIN_FILL = 0.5   # a wingbeat with fewer samples than this fraction of the median count is a gap


def to_body(w_sensor: np.ndarray, rig: Rig) -> np.ndarray:
    """(k, 6) wrenches from ft_sensor axes into body axes (identity when the sensor is aligned)."""
    w = np.atleast_2d(np.asarray(w_sensor, dtype=float))
    if rig.sensor_aligned:
        return w
    r = rig.sensor_rotation
    return np.concatenate([w[:, :3] @ r.T, w[:, 3:] @ r.T], axis=1)


def coefficients(mean_w: np.ndarray, alpha_rad: float, wind_speed_mps: float,
                 air_density_kgpm3: float, rig: Rig) -> dict[str, np.ndarray]:
    """cl, cd, cm_le, cn from mean wrenches (k, 6) in BODY axes (flap_common.coefficients)."""
    w = np.atleast_2d(mean_w)
    return reduce_coefficients(w[:, 0], w[:, 2], w[:, 4], alpha_rad,
                               dynamic_pressure(air_density_kgpm3, wind_speed_mps), rig)


def _label(win: TrialWindow) -> str:
    return f'trial {win.spec.trial_id!r} (sweep {win.sweep_id!r})'


def _row(win: TrialWindow, rig: Rig, **kw) -> TrialRow:
    spec = win.spec
    u = win.wind_speed_mps
    base = dict(trial_id=spec.trial_id, sweep_id=win.sweep_id, body_config=spec.body_config,
                wings_attached=spec.wings_attached, wind_speed_mps=u,
                air_density_kgpm3=win.air_density_kgpm3, frequency_hz=spec.frequency_hz,
                pitch_rad=spec.pitch_rad,
                strouhal=rig.strouhal(spec.frequency_hz, u) if math.isfinite(u) else math.nan,
                n_wingbeats_used=0, cl=math.nan, cd=math.nan, cm_le=math.nan, cn=math.nan,
                nominal_wind_speed_mps=spec.wind_speed_mps, start_ns=int(win.start_ns),
                wind_speed_note=WIND_NOT_MEASURED if win.wind_not_measured else '',
                **trigger_offsets(win),
                wind_speed_source=getattr(win, 'wind_sources', ''))
    base.update(kw)
    return TrialRow(**base)


def trigger_offsets(win: TrialWindow) -> dict[str, float]:
    """The trigger's edges minus the host-stamped START / END [s] (NaN without a trigger)."""
    if win.trigger_start_ns is None:
        return {}
    return {'trigger_offset_s': (win.trigger_start_ns - win.start_ns) / NS,
            'trigger_end_offset_s': (win.trigger_end_ns - win.end_ns) / NS}


def _wrench_fields(mean_body: np.ndarray) -> dict[str, float]:
    m = np.asarray(mean_body, dtype=float).reshape(-1)
    return dict(zip(('fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm'), (float(v) for v in m)))


def invalid_row(win: TrialWindow, rig: Rig, message: str, **kw) -> TrialRow:
    return _row(win, rig, valid=False, message=message, **kw)


def complete_wingbeats(stamps: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(m, 2) [begin, end) stamps of complete wingbeats: consecutive stamps, counters +1 when known."""
    if stamps.size < 2:
        return np.empty((0, 2), np.int64)
    a, b = stamps[:-1], stamps[1:]
    ia, ib = index[:-1], index[1:]
    ok = (b > a) & ((ia < 0) | (ib < 0) | (ib == ia + 1))
    return np.stack([a[ok], b[ok]], axis=1)


def reduce_trial(window: TrialWindow, rig: Optional[Rig] = None) -> TrialRow:
    """Cycle-average one window into a TrialRow (invalid row with a message on bad input)."""
    rig = rig or window.rig
    win, spec, name = window, window.spec, _label(window)
    if win.problem:
        return invalid_row(win, rig, win.problem)
    u, rho = win.wind_speed_mps, win.air_density_kgpm3
    if spec.wind_speed_mps == 0:
        return _reduce_wind_off(win, rig, name)
    if win.tunnel_source == 'none':
        return invalid_row(win, rig, f'{name}: no /tunnel/state before or inside the window: '
                                     'cannot form q = 0.5 rho U^2')
    if not (math.isfinite(u) and u > 0 and math.isfinite(rho) and rho > 0):
        return invalid_row(win, rig, f'{name}: tunnel state U = {u}, rho = {rho} is not positive '
                                     'and finite: cannot form coefficients')
    t, w = win.t_ns, win.wrench
    if t.size == 0:
        return invalid_row(win, rig, f'{name}: no /ft/wrench samples inside the window')
    note = '' if win.tunnel_source == 'window' else 'tunnel state taken from before START'

    if spec.gliding:
        n_bad = int(np.count_nonzero(~np.isfinite(w)))
        if n_bad:
            return invalid_row(win, rig, f'{name}: {n_bad} NaN/inf values in /ft/wrench inside '
                                         'the window (not averaged)')
        mean = to_body(w.mean(axis=0), rig)
        coeff = coefficients(mean, spec.pitch_rad, u, rho, rig)
        blocks = ((t - t[0]) // int(GLIDE_BLOCK_S * NS)).astype(np.int64)
        nblk = int(blocks[-1]) + 1
        stds = {k: math.nan for k in ('cl', 'cd', 'cm_le', 'cn')}
        n_blocks = 0
        if nblk >= 2:
            counts = np.bincount(blocks, minlength=nblk)
            full = counts >= MIN_FILL * np.median(counts)
            sums = np.stack([np.bincount(blocks, weights=w[:, j], minlength=nblk) for j in range(6)], 1)
            bm = sums[full] / counts[full, None]
            if bm.shape[0] >= 2:
                c = coefficients(to_body(bm, rig), spec.pitch_rad, u, rho, rig)
                stds = {k: float(np.std(c[k], ddof=1)) for k in stds}
                n_blocks = int(bm.shape[0])
        return _row(win, rig, n_wingbeats_used=0, cl=float(coeff['cl'][0]), cd=float(coeff['cd'][0]),
                    cm_le=float(coeff['cm_le'][0]), cn=float(coeff['cn'][0]), cl_std=stds['cl'],
                    cd_std=stds['cd'], cm_le_std=stds['cm_le'], cn_std=stds['cn'], n_std=n_blocks,
                    message=note, **_wrench_fields(mean[0]))

    try:
        n, raw = _beat_means(win, name)
    except _NotAveraged as exc:
        return invalid_row(win, rig, str(exc), **exc.kw)
    per_beat = to_body(raw, rig)
    c = coefficients(per_beat, spec.pitch_rad, u, rho, rig)
    mean = {k: float(v.mean()) for k, v in c.items()}
    std = {k: float(np.std(c[k], ddof=1)) if n >= 2 else math.nan for k in ('cl', 'cd', 'cm_le', 'cn')}
    return _row(win, rig, n_wingbeats_used=n, cl=mean['cl'], cd=mean['cd'], cm_le=mean['cm_le'],
                cn=mean['cn'], cl_std=std['cl'], cd_std=std['cd'], cm_le_std=std['cm_le'],
                cn_std=std['cn'], n_std=n, settle_z=settle_z(c['cm_le']),
                message=note, **_wrench_fields(per_beat.mean(axis=0)))


class _NotAveraged(Exception):
    """Why a flapping window cannot be averaged (message, extra row fields)."""

    def __init__(self, message: str, **kw) -> None:
        super().__init__(message)
        self.kw = kw


def _beat_means(win: TrialWindow, name: str) -> tuple[int, np.ndarray]:
    """(n, (n, 6) per-wingbeat mean sensor wrenches) over the first n complete wingbeats."""
    spec, t, w = win.spec, win.t_ns, win.wrench
    n = int(spec.n_wingbeats)
    if n <= 0:
        raise _NotAveraged(f'{name}: flapping trial (f = {spec.frequency_hz} Hz) asks '
                           f'for n_wingbeats = {n}: nothing to average')
    beats = complete_wingbeats(win.wingbeat_ns, win.wingbeat_index)
    if beats.shape[0] < n:
        raise _NotAveraged(f'{name}: only {beats.shape[0]} complete wingbeats inside the '
                           f'window ({win.wingbeat_ns.size} /motor/wingbeat stamps), '
                           f'{n} asked: not averaged', n_wingbeats_used=int(beats.shape[0]))
    beats = beats[:n]
    lo = np.searchsorted(t, beats[:, 0], 'left')
    hi = np.searchsorted(t, beats[:, 1], 'left')
    counts = hi - lo
    med = float(np.median(counts))
    gaps = np.flatnonzero(counts < max(1.0, MIN_FILL * med))
    if gaps.size:
        k = int(gaps[0])
        raise _NotAveraged(f'{name}: /ft/wrench samples missing in {gaps.size} of the {n} '
                           f'wingbeats (wingbeat {k}: {int(counts[k])} samples, median '
                           f'{med:.0f}): not averaged')
    used = w[lo[0]:hi[-1]]
    n_bad = int(np.count_nonzero(~np.isfinite(used)))
    if n_bad:
        raise _NotAveraged(f'{name}: {n_bad} NaN/inf values in /ft/wrench in the '
                           f'{n} averaged wingbeats (not averaged)')
    cs = np.zeros((t.size + 1, 6))
    np.cumsum(w[lo[0]:hi[-1]], axis=0, out=cs[lo[0] + 1:hi[-1] + 1])
    cs[hi[-1] + 1:] = cs[hi[-1]]
    return n, (cs[hi] - cs[lo]) / counts[:, None]


def _reduce_wind_off(win: TrialWindow, rig: Rig, name: str) -> TrialRow:
    """Wind-off trial (spec U = 0): the mean body wrench only; q = 0, so no coefficients."""
    spec, w = win.spec, win.wrench
    if w.shape[0] == 0:
        return invalid_row(win, rig, f'{name}: no /ft/wrench samples inside the window', wind_off=True)
    if spec.gliding:
        n_bad = int(np.count_nonzero(~np.isfinite(w)))
        if n_bad:
            return invalid_row(win, rig, f'{name}: {n_bad} NaN/inf values in /ft/wrench inside '
                                         'the window (not averaged)', wind_off=True)
        n, mean = 0, w.mean(axis=0)
    else:
        try:
            n, per_beat = _beat_means(win, name)
        except _NotAveraged as exc:
            return invalid_row(win, rig, str(exc), wind_off=True, **exc.kw)
        mean = per_beat.mean(axis=0)
    from .phase_calibration import trial_offset
    return _row(win, rig, n_wingbeats_used=n, wind_off=True,
                message='wind off (U = 0): mean wrench only, no coefficients',
                **_wrench_fields(to_body(mean, rig)[0]), **trial_offset(win, rig))
