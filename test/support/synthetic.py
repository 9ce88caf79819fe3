"""Synthetic contract campaigns with a known truth, written through ContractBagWriter.

Each trial gets a constant tunnel state, wingbeat stamps at 1/f (top of stroke), and /ft/wrench
samples = the mean wrench of the trial's true coefficients + zero-mean periodic content per
wingbeat (harmonics of f, large on purpose) + white noise. Windows open and close half a wingbeat
off the stamps, so only an average over exactly whole wingbeats recovers the truth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Optional, Union

import numpy as np

from flap_common.rig import Rig, rotation_rpy

from flap_analysis.assembler import ABORT, END, START
from support.bagwriter import ContractBagWriter
from flap_analysis.trialspec import TrialSpec

NS = 1_000_000_000
NOISE_SHAPE = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1])   # torques [N m] ~ 0.1 x forces [N]


@dataclass(frozen=True)
class SyntheticTrial:
    """A trial spec plus the coefficients its mean wrench must carry, and how to corrupt it."""

    spec: TrialSpec
    cl: float
    cd: float
    cm_le: float
    wind_speed_mps: float = math.nan   # measured U (default: the nominal one)
    air_density_kgpm3: float = 1.2
    drop_wingbeats_after: Optional[int] = None  # stop wingbeat messages after this many
    nan_samples: int = 0                        # put NaNs into this many samples
    abort: bool = False                         # end with ABORT instead of END
    body_wrench: tuple = ()                     # extra mean [fx fy fz tx ty tz] in body axes (e.g. gravity)


def wrench_from_coefficients(cl: float, cd: float, cm_le: float, alpha: float, u: float,
                             rho: float, rig: Rig) -> np.ndarray:
    """Mean [fx fy fz tx ty tz] in ft_sensor giving these coefficients (inverse of DESIGN.md)."""
    qs = 0.5 * rho * u * u * rig.wing_area_m2
    lift, drag = cl * qs, cd * qs
    fz = lift * math.cos(alpha) + drag * math.sin(alpha)
    fx = lift * math.sin(alpha) - drag * math.cos(alpha)
    m_le = cm_le * qs * rig.chord_m
    m = m_le + rig.le_offset_m * fz
    return np.array([fx, 0.0, fz, 0.0, -m, 0.0])


def write_campaign(path: Union[str, Path], trials: Iterable[SyntheticTrial], rig: Optional[Rig] = None,
                   rate_hz: float = 1000.0, noise: float = 0.05, periodic: float = 0.5,
                   seed: int = 0, sweep_id: str = 'synthetic', storage: str = 'mcap',
                   write_rig: bool = True, topics_: Optional[list[str]] = None,
                   t0_s: float = 100.0, gap_s: float = 0.3, wrench_lag_s: float = 0.0,
                   wingbeat_lag_s: float = 0.0, sensor_rpy_rad: Optional[tuple] = None) -> list[SyntheticTrial]:
    """Write all trials, one after another, to a new bag at ``path``; returns the trials.

    Bag (log) time is the stamp, except that /ft/wrench is logged ``wrench_lag_s`` after its
    stamps, as a recorder starved of CPU receives it, and /motor/wingbeat ``wingbeat_lag_s`` after
    theirs, as a recorder stalled mid-window (SIGSTOP) writes its backlog of wingbeats after the
    samples; messages are written in log-time order.
    ``sensor_rpy_rad`` mounts the cell like that (F_s = R^T F_b) and, unless ``rig`` says
    otherwise, records it in /rig/description.
    """
    rig = rig or Rig()
    if sensor_rpy_rad is not None and rig.sensor_aligned:
        rig = replace(rig, sensor_rpy_rad=tuple(sensor_rpy_rad))
    rot = rotation_rpy(*(sensor_rpy_rad if sensor_rpy_rad is not None else (0.0, 0.0, 0.0)))
    rng = np.random.default_rng(seed)
    trials = list(trials)
    t = int(t0_s * NS)
    dt = 1.0 / rate_hz
    wb_index = 0
    lag = int(wrench_lag_s * NS)
    beat_lag = int(wingbeat_lag_s * NS)
    pending: list = []
    with ContractBagWriter(path, storage=storage, topics_=topics_) as bag:
        if write_rig:
            bag.rig(t, rig)
        for tr in trials:
            s = tr.spec
            u = tr.wind_speed_mps if math.isfinite(tr.wind_speed_mps) else s.wind_speed_mps
            mean = wrench_from_coefficients(tr.cl, tr.cd, tr.cm_le, s.pitch_rad, u,
                                            tr.air_density_kgpm3, rig)
            if tr.body_wrench:
                mean = mean + np.asarray(tr.body_wrench, dtype=float)
            mean = np.concatenate([rot.T @ mean[:3], rot.T @ mean[3:]])     # body -> sensor axes
            if s.gliding:
                length = s.duration_s
                beats = np.empty(0)
                t_start = t + int(gap_s * NS)
            else:
                period = 1.0 / s.frequency_hz
                length = (s.n_wingbeats + 1.0) * period      # half a beat spare on each side
                t_start = t + int(gap_s * NS)
                first = t_start + int(0.5 * period * NS)
                beats = first + (np.arange(s.n_wingbeats + 2 + int(2 * gap_s / period)) * period * NS)
                beats = beats.astype(np.int64) - int(gap_s * NS)
            t_end = t_start + int(length * NS)
            seg_end = t_end + int(gap_s * NS)
            ts = np.arange(t, seg_end, int(dt * NS), dtype=np.int64)
            w = np.tile(mean, (ts.size, 1)) + noise * NOISE_SHAPE * rng.standard_normal((ts.size, 6))
            if not s.gliding:
                ref = int(beats[0])
                ph = 2 * math.pi * s.frequency_hz * (ts - ref) / NS
                shape = np.sin(ph) + 0.5 * np.cos(2 * ph) + 0.3 * np.sin(3 * ph + 0.4)
                w += periodic * shape[:, None] * np.array([1.0, 0.3, 2.0, 0.2, 0.1, 0.05])
            if tr.nan_samples:
                inside = np.flatnonzero((ts > t_start) & (ts < t_end))
                w[inside[:tr.nan_samples], 4] = np.nan
            # tunnel states every 0.1 s, wingbeats, events: interleave by stamp
            msgs: list[tuple[int, str, object]] = []
            for tt in range(t, seg_end, NS // 10):
                msgs.append((tt, 'tunnel', None))
            nb = 0
            for b in beats:
                if t <= b < seg_end:
                    if tr.drop_wingbeats_after is not None and nb >= tr.drop_wingbeats_after:
                        continue
                    msgs.append((int(b), 'beat', wb_index))
                    wb_index += 1
                    nb += 1
            msgs.append((t_start, 'start', None))
            msgs.append((t_end, 'abort' if tr.abort else 'end', None))
            msgs.sort(key=lambda m: m[0])
            k = 0
            for tt, kind, extra in msgs:
                j = int(np.searchsorted(ts, tt, 'left'))
                pending.append((int(ts[k]) + lag if j > k else tt, len(pending), 'wrench', (ts[k:j], w[k:j])))
                k = j
                pending.append((tt + (beat_lag if kind == 'beat' else 0), len(pending), kind,
                                (tt, extra, s, u, tr.air_density_kgpm3)))
            pending.append((int(ts[k]) + lag if ts.size > k else seg_end, len(pending), 'wrench', (ts[k:], w[k:])))
            t = seg_end
            pending = _write_until(bag, pending, t, sweep_id, lag)
        _write_until(bag, pending, None, sweep_id, lag)
    return trials


def _write_until(bag: ContractBagWriter, pending: list, until_ns: Optional[int], sweep_id: str,
                 lag: int) -> list:
    """Write the pending items logged before ``until_ns`` (all of them for None) in log order."""
    pending.sort(key=lambda item: (item[0], item[1]))
    keep = []
    for item in pending:
        log_ns, _, kind, payload = item
        if until_ns is not None and log_ns >= until_ns:
            keep.append(item)
            continue
        if kind == 'wrench':
            ts, w = payload
            bag.wrench(ts, w, log_ns=ts + lag)
            continue
        tt, extra, spec, u, rho = payload
        if kind == 'tunnel':
            bag.tunnel(tt, u, rho)
        elif kind == 'beat':
            bag.wingbeat(tt, extra, 1.0 / spec.frequency_hz, log_ns=log_ns)
        else:
            bag.event(tt, {'start': START, 'end': END, 'abort': ABORT}[kind], sweep_id, spec)
    return [(item[0], k, item[2], item[3]) for k, item in enumerate(keep)]


@dataclass(frozen=True)
class SetTruth:
    """Linear truth of one (body_config, U, f) set of wing-only coefficients."""

    slope_cm: float         # d cm_le / d alpha [1/rad]
    intercept_cm: float
    cl_slope: float = 3.0
    cl0: float = 0.1
    cd0: float = 0.05


def campaign_trials(sets: dict, angles_rad: Iterable[float], body: SetTruth, n_wingbeats: int = 10,
                    glide_s: float = 2.0, scatter: float = 0.0, seed: int = 1,
                    with_body: bool = True) -> list[SyntheticTrial]:
    """Trials for sets {(body_config, U, f): SetTruth}; body replicates carry ``body``'s coefficients.

    Wings-on trials carry wing + body coefficients (at their own q); ``scatter`` adds a random
    trial-to-trial offset to every trial's cm_le (wings-on and body-only independently).
    """
    rng = np.random.default_rng(seed)
    out: list[SyntheticTrial] = []
    for (cfg, u, f), st in sets.items():
        for a in angles_rad:
            for wings in ((True, False) if with_body else (True,)):
                tid = f'{cfg}-U{u:g}-f{f:g}-a{math.degrees(a):+.1f}-{"wings" if wings else "body"}'
                spec = TrialSpec(trial_id=tid, body_config=cfg, wings_attached=wings,
                                 wind_speed_mps=u, frequency_hz=f, pitch_rad=a,
                                 n_wingbeats=0 if f == 0 else n_wingbeats,
                                 duration_s=glide_s if f == 0 else 0.0)
                cl = body.cl0 + body.cl_slope * a
                cd = body.cd0
                cm = body.intercept_cm + body.slope_cm * a
                if wings:
                    cl += st.cl0 + st.cl_slope * a
                    cd += st.cd0
                    cm += st.intercept_cm + st.slope_cm * a
                cm += scatter * rng.standard_normal()
                out.append(SyntheticTrial(spec, cl, cd, cm, wind_speed_mps=u * 1.01))
    return out


def with_changes(trial: SyntheticTrial, **kw) -> SyntheticTrial:
    return replace(trial, **kw)


def three_nights_with_repeats(trials: list) -> list:
    """Split a campaign over three nights: night 2 records trial 0 again (cm_le + 0.05), night 3
    records trial 1 again but invalid (wingbeats lost after 1), so night 1's trial 1 must stay."""
    third = len(trials) // 3
    again = with_changes(trials[0], cm_le=trials[0].cm_le + 0.05)
    bad = with_changes(trials[1], drop_wingbeats_after=1)
    return [trials[:third], trials[third:2 * third] + [again], trials[2 * third:] + [bad]]
