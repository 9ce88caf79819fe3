"""The live path's stopping rules (issue 27): one LiveWindow per open window that has a rule.

A START whose spec carries a rule (TrialSpec.stop_max_wingbeats > 0, from the plan's ``stop``)
opens a ``flap_analysis.stopping.LiveWindow`` fed with the same samples and wingbeat marks as
the assembler; at the first whole wingbeat where the rule is met (n >= min_wingbeats and SE <=
target, or max_wingbeats) ``poll`` gives a ``Stop``: the analysis node publishes it on
/analysis/window_stop and the sweep ends the window after that wingbeat's mark.

The target is the rule's ``se_cm`` on the running C_M_LE, with q = 0.5 rho U^2 from the latest
/tunnel/state before START (the spec's U and the standard density while none came), or, for a
wind-off set (the spec's U = 0) or a rule without ``se_cm``, ``se_moment_nm`` on the pitch
moment about the leading edge in N m. Marks and samples that arrived before START (DDS does not
order topics against each other) are kept for ``prebuffer_s`` and fed when START comes.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from flap_common.rig import Rig

from .stopping import LiveWindow, StopRule

STANDARD_DENSITY_KGPM3 = 1.2


@dataclass(frozen=True)
class Stop:
    """A window whose answer is known (what /analysis/window_stop carries)."""
    sweep_id: str
    trial_id: str
    stamp_ns: int           # the wingbeat mark completing the last whole wingbeat
    n_wingbeats: int
    mean: float
    se: float
    se_target: float
    unit: str               # 'cm_le' | 'N m'
    reason: str             # 'se_target' | 'max_wingbeats'


def _get(spec: Any, name: str, default: Any = 0) -> Any:
    value = spec.get(name, default) if isinstance(spec, Mapping) else getattr(spec, name, default)
    return default if value is None else value


def rule_of(spec: Any) -> Optional[tuple[float, float, int, int]]:
    """(se_cm, se_moment_nm, min, max) of a START's spec (a TrialSpec message or a mapping), or
    None (no rule, a gliding trial, or a sweep from before the fields existed)."""
    hi = int(_get(spec, 'stop_max_wingbeats'))
    if hi <= 0 or float(_get(spec, 'frequency_hz', 0.0)) <= 0:
        return None
    return (float(_get(spec, 'stop_se_cm', 0.0)), float(_get(spec, 'stop_se_moment_nm', 0.0)),
            int(_get(spec, 'stop_min_wingbeats')), hi)


class LiveStops:
    """The open windows with a stopping rule, fed in arrival order; ``poll`` gives the stops."""

    def __init__(self, prebuffer_s: float = 2.0) -> None:
        self.prebuffer_ns = int(prebuffer_s * 1e9)
        self.rig = Rig()
        self._open: dict[tuple[str, str], tuple[LiveWindow, int, float, str]] = {}   # lw, START, target, unit
        self._blocks: deque = deque()      # recent (t, w) arrays, for a START that comes late
        self._marks: deque = deque()       # recent wingbeat stamps
        self._latest_ns = -(2 ** 62)
        self._tunnel: Optional[tuple[float, float]] = None    # latest (U, rho)
        self.notes: list[str] = []

    def add_samples(self, t_ns: np.ndarray, w: np.ndarray) -> None:
        if not np.size(t_ns):
            return
        for lw, *_ in self._open.values():
            lw.add_samples(t_ns, w)
        self._blocks.append((t_ns, w))
        self._latest_ns = max(self._latest_ns, int(t_ns[-1]))
        while self._blocks and int(self._blocks[0][0][-1]) < self._latest_ns - self.prebuffer_ns:
            self._blocks.popleft()

    def add_mark(self, t_ns: int) -> None:
        t_ns = int(t_ns)
        for lw, start, *_ in self._open.values():
            if t_ns >= start:
                lw.add_mark(t_ns)
        self._marks.append(t_ns)
        while self._marks and self._marks[0] < t_ns - self.prebuffer_ns:
            self._marks.popleft()

    def add_tunnel(self, wind_speed_mps: float, air_density_kgpm3: float) -> None:
        if math.isfinite(wind_speed_mps) and wind_speed_mps > 0:
            rho = air_density_kgpm3 if math.isfinite(air_density_kgpm3) and air_density_kgpm3 > 0 \
                else STANDARD_DENSITY_KGPM3
            self._tunnel = (float(wind_speed_mps), float(rho))

    def start(self, t_ns: int, sweep_id: str, spec: Any) -> None:
        """A START: open a LiveWindow when its spec carries a rule."""
        trial_id = str(_get(spec, 'trial_id', ''))
        key = (str(sweep_id), trial_id)
        self._open.pop(key, None)
        rule = rule_of(spec)
        if rule is None:
            return
        se_cm, se_nm, lo, hi = rule
        u = float(_get(spec, 'wind_speed_mps', 0.0))
        q, target, unit = 0.0, se_nm, 'N m'
        if u > 0 and se_cm > 0:
            measured_u, rho = self._tunnel or (u, STANDARD_DENSITY_KGPM3)
            q, target, unit = 0.5 * rho * measured_u ** 2, se_cm, 'cm_le'
        if not target > 0:
            self.notes.append(f'trial {trial_id!r}: its stopping rule has no target for '
                              f'{"a wind-off" if u == 0 else "this"} set (se_cm {se_cm:g}, se_moment_nm '
                              f'{se_nm:g}): the window runs to its count')
            return
        try:
            stop_rule = StopRule(se_target=target, min_wingbeats=max(lo, 3), max_wingbeats=max(hi, lo, 3))
        except ValueError as exc:
            self.notes.append(f'trial {trial_id!r}: stopping rule refused ({exc}): the window runs to its count')
            return
        rig = self.rig
        lw = LiveWindow(stop_rule, rig.le_offset_m, None if rig.sensor_aligned else rig.sensor_rotation,
                        q_pa=q, wing_area_m2=rig.wing_area_m2, chord_m=rig.chord_m)
        t_ns = int(t_ns)
        for t, w in self._blocks:
            if int(t[-1]) >= t_ns:
                sel = t >= t_ns
                lw.add_samples(t[sel], w[sel])
        for m in self._marks:
            if m >= t_ns:
                lw.add_mark(m)
        self._open[key] = (lw, t_ns, target, unit)

    def end(self, sweep_id: str, trial_id: str) -> None:
        """END or ABORT: the window no longer stops."""
        self._open.pop((str(sweep_id), str(trial_id)), None)

    def poll(self) -> list[Stop]:
        """The windows whose answer became known since the last poll (each once)."""
        out = []
        for key, (lw, _, target, unit) in list(self._open.items()):
            why = lw.poll()
            if why:
                del self._open[key]
                r = lw.running
                out.append(Stop(key[0], key[1], int(lw.end_ns), int(r.n), float(r.mean), float(r.se),
                                float(target), unit, why))
        return out

    def open_windows(self) -> int:
        return len(self._open)
