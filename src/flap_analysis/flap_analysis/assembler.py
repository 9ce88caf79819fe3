"""TrialAssembler: cut streams of samples, wingbeats, tunnel states and events into trial windows.

Used by the offline bag reader and the live node alike. Feed the streams in any interleaving:
samples that arrive before their START are kept in a rolling pre-buffer of ``prebuffer_s``;
samples that arrive after the END event (the F/T stream may lag the events by many seconds in a
bag recorded on a busy machine) are still collected until the wrench stream itself has passed
END. A window then closes when its wingbeats are known (a wingbeat at or after END, or enough of
them) and the /tunnel/state stream has passed END too (the window's U is the mean of the states
inside it, and a state may reach the recorder, or the node, after samples stamped later), or once
the wrench is ``wrench_grace_s`` past END; ``grace_s`` (None: off) closes it at the latest when
*any* stream is that far past END, for a live node whose F/T stream died. The offline reader and
the live node close windows by this one rule, so both average the same tunnel states.
Only samples that may belong to a window are kept: memory is bounded by the open windows.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from flap_common.codes import TrialEventCode
from flap_common.rig import Rig
from flap_common.timeutil import NS
from flap_common.window import count_in_window, wingbeats_needed, window_mask

from .trialspec import TrialSpec, to_spec

START, END, ABORT = TrialEventCode.START, TrialEventCode.END, TrialEventCode.ABORT


@dataclass
class TrialWindow:
    """Everything recorded inside one [START, END] window, ready for reduce_trial."""

    spec: TrialSpec
    sweep_id: str
    start_ns: int
    end_ns: int
    t_ns: np.ndarray                 # (n,) int64, sorted, unique, inside [start, end]
    wrench: np.ndarray               # (n, 6) float64 [fx fy fz tx ty tz] in ft_sensor
    wingbeat_ns: np.ndarray          # (k,) int64 sorted stamps inside [start, end]
    wingbeat_index: np.ndarray       # (k,) int64 wingbeat counters (-1 when unknown)
    wind_speed_mps: float            # mean U of the tunnel states in the window (else last before)
    air_density_kgpm3: float
    n_tunnel_states: int             # states inside the window (0: fell back or none)
    tunnel_source: str               # 'window' | 'before-start' | 'none'
    rig: Rig = field(default_factory=Rig)
    problem: str = ''                # non-empty: the window cannot be reduced (why)
    wind_not_measured: bool = False  # a state used says wind_speed_source 'setpoint' or 'operator_setpoint'
    wind_sources: str = ''           # the wind_speed_source values of the states used, sorted, ','-joined
    # the hardware trigger (flap_daq /ft/analog), when the bag has one: its edges in the samples'
    # own time placed t_ns and the wingbeats (inside [START, END]); None: no trigger in the window
    trigger_start_ns: Optional[int] = None
    trigger_end_ns: Optional[int] = None

    @property
    def trial_id(self) -> str:
        return self.spec.trial_id


@dataclass
class _Open:
    spec: TrialSpec
    sweep_id: str
    start_ns: int
    rig: Rig
    end_ns: Optional[int] = None
    t_chunks: list = field(default_factory=list)
    w_chunks: list = field(default_factory=list)
    n: int = 0                                  # samples in t_chunks

    def take(self, t: np.ndarray, w: np.ndarray) -> None:
        self.t_chunks.append(t)
        self.w_chunks.append(w)
        self.n += len(t)

    def n_samples(self) -> int:
        return self.n


def _empty_window(spec: TrialSpec, sweep_id: str, start_ns: int, end_ns: int, rig: Rig,
                  problem: str) -> TrialWindow:
    return TrialWindow(spec, sweep_id, start_ns, end_ns, np.empty(0, np.int64), np.empty((0, 6)),
                       np.empty(0, np.int64), np.empty(0, np.int64), float('nan'), float('nan'),
                       0, 'none', rig, problem)


class TriggerEdges:
    """Edges of the trigger input: a sample at or above ``threshold_v`` is high. The Galil drives
    it high for the averaging window (docs/time.md); an edge is the stamp of the first sample of
    the new level, i.e. in the samples' own time."""

    def __init__(self, threshold_v: float = 2.5, search_s: float = 1.0) -> None:
        self.threshold_v = threshold_v
        self.search_ns = int(search_s * NS)
        self.edges: list[tuple[int, bool]] = []       # (stamp, rising)
        self._level: Optional[bool] = None
        self._last_ns = -(2 ** 62)

    def add(self, t_ns: np.ndarray, volts: np.ndarray) -> None:
        t = np.asarray(t_ns, np.int64).reshape(-1)
        if t.size == 0:
            return
        high = np.asarray(volts).reshape(-1) >= self.threshold_v
        prev = high[0] if self._level is None else self._level
        change = np.flatnonzero(np.diff(np.concatenate([[prev], high]).astype(np.int8)))
        self.edges.extend((int(t[k]), bool(high[k])) for k in change)
        self._level = bool(high[-1])
        self._last_ns = max(self._last_ns, int(t[-1]))

    def window(self, start: int, end: int) -> Optional[tuple[int, int]]:
        """(rise, fall) of the trigger pulse that overlaps [start, end] (the one whose rise is
        nearest START), or None when no trigger was recorded around it."""
        if self._last_ns < start:
            return None
        rises = [t for t, r in self.edges if r and start - self.search_ns <= t <= end]
        if not rises:
            return None
        rise = min(rises, key=lambda t: abs(t - start))
        falls = [t for t, r in self.edges if not r and t > rise]
        return rise, (falls[0] if falls else end)

    def prune(self, horizon_ns: int) -> None:
        self.edges = [e for e in self.edges if e[0] >= horizon_ns - self.search_ns]


class TrialAssembler:
    """Incremental trial-window assembly; see the module docstring."""

    def __init__(self, rig: Optional[Rig] = None, prebuffer_s: float = 2.0,
                 grace_s: Optional[float] = 2.0, wrench_grace_s: float = 2.0) -> None:
        if prebuffer_s < 0 or wrench_grace_s < 0 or (grace_s is not None and grace_s < 0):
            raise ValueError('prebuffer_s, grace_s and wrench_grace_s must be >= 0')
        self._rig = rig or Rig()
        self._pre_ns = int(prebuffer_s * NS)
        self._grace_ns = None if grace_s is None or grace_s == float('inf') else int(grace_s * NS)
        self._wrench_grace_ns = int(wrench_grace_s * NS)
        self._pre: deque = deque()             # (t, w, tmax) chunks of recent samples
        self._n_pre = 0                        # samples in _pre
        self._open: dict[tuple[str, str], _Open] = {}
        self._done: list[TrialWindow] = []
        self._wb_t: list[int] = []
        self._wb_i: list[int] = []
        self._tun: list[tuple[int, float, float]] = []
        self._latest_ns = -(2 ** 62)           # latest stamp on any stream
        self._latest_sample_ns = -(2 ** 62)
        self._latest_wb_ns = -(2 ** 62)
        self._latest_tunnel_ns = -(2 ** 62)
        self.aborted: list[tuple[str, str]] = []   # (sweep_id, trial_id) of ABORTed windows
        self.notes: list[str] = []                 # non-fatal remarks (duplicate START, ...)
        self._trig = TriggerEdges()

    # ----- inputs -------------------------------------------------------------------------
    def set_rig(self, rig: Rig, first: bool = False) -> None:
        """Geometry in force from now on (windows take the rig in force at their END).

        ``first``: the first rig a live node hears of; windows still open (END included) take it
        too, since a recorder had it before them (latched) even if DDS delivered it after."""
        self._rig = rig
        if first:
            for win in self._open.values():
                win.rig = rig

    @property
    def rig(self) -> Rig:
        return self._rig

    def add_wrench(self, t_ns: np.ndarray, w: np.ndarray, owned: bool = False) -> None:
        """Add samples: int64 stamps (n,) and wrenches (n, 6). ``owned``: the caller hands the
        arrays over and never changes them (no defensive copy; the bag reader's fresh arrays)."""
        t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        w = np.asarray(w, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 6 or w.shape[0] != t.shape[0]:
            raise ValueError(f'add_wrench: need t (n,) and w (n, 6), got {t.shape} and {w.shape}')
        if t.size == 0:
            return
        if not owned:
            t = t.copy()
            w = w.copy()
        tmax = int(t.max())
        tmin = int(t.min())
        for win in self._open.values():
            end = win.end_ns if win.end_ns is not None else None
            if tmax < win.start_ns or (end is not None and tmin > end):
                continue
            sel = t >= win.start_ns
            if end is not None:
                sel &= t <= end
            if sel.all():
                win.take(t, w)
            elif sel.any():
                win.take(t[sel], w[sel])
        self._pre.append((t, w, tmax))
        self._n_pre += t.size
        self._latest_sample_ns = max(self._latest_sample_ns, tmax)
        self._latest_ns = max(self._latest_ns, tmax)
        horizon = self._latest_sample_ns - self._pre_ns
        while self._pre and self._pre[0][2] < horizon:
            self._n_pre -= self._pre.popleft()[0].size

    def add_wingbeat(self, t_ns: int, index: int = -1) -> None:
        """Add one /motor/wingbeat (stamp = top of stroke) with its counter."""
        t_ns = int(t_ns)
        self._wb_t.append(t_ns)
        self._wb_i.append(int(index))
        self._latest_wb_ns = max(self._latest_wb_ns, t_ns)
        self._latest_ns = max(self._latest_ns, t_ns)
        if len(self._wb_t) > 20000:
            self._prune()

    def add_tunnel(self, t_ns: int, wind_speed_mps: float, air_density_kgpm3: float,
                   wind_speed_source: str = '') -> None:
        """Add one /tunnel/state (``wind_speed_source`` '' for bags from before that field)."""
        self._tun.append((int(t_ns), float(wind_speed_mps), float(air_density_kgpm3),
                          str(wind_speed_source)))
        self._latest_ns = max(self._latest_ns, int(t_ns))
        self._latest_tunnel_ns = max(self._latest_tunnel_ns, int(t_ns))
        if len(self._tun) > 20000:
            self._prune()

    def add_trigger(self, t_ns: np.ndarray, volts: np.ndarray) -> None:
        """Add trigger samples (the lab's Galil output on an AI, stamps of the F/T samples)."""
        self._trig.add(t_ns, volts)

    def add_event(self, t_ns: int, event: int, sweep_id: str, spec: Any) -> None:
        """Add one /sweep/events TrialEvent (START=0, END=1, ABORT=2)."""
        t_ns = int(t_ns)
        spec = to_spec(spec)
        key = (str(sweep_id), spec.trial_id)
        self._latest_ns = max(self._latest_ns, t_ns)
        if event == START:
            if key in self._open:
                old = self._open.pop(key)
                self._done.append(_empty_window(
                    old.spec, old.sweep_id, old.start_ns, t_ns, old.rig,
                    f'trial {spec.trial_id!r}: START again before END; the first window was dropped'))
            win = _Open(spec, str(sweep_id), t_ns, self._rig)
            for t, w, tmax in self._pre:
                if tmax >= t_ns:
                    sel = t >= t_ns
                    win.take(t[sel], w[sel])
            self._open[key] = win
        elif event == END:
            win = self._open.get(key)
            if win is None or win.end_ns is not None:
                self._done.append(_empty_window(
                    spec, str(sweep_id), t_ns, t_ns, self._rig,
                    f'trial {spec.trial_id!r}: END without a matching START '
                    '(recording started inside the window?)'))
                return
            if t_ns < win.start_ns:
                self._open.pop(key)
                self._done.append(_empty_window(spec, str(sweep_id), win.start_ns, t_ns, self._rig,
                                                f'trial {spec.trial_id!r}: END stamped before START'))
                return
            win.end_ns = t_ns
            win.spec = spec
            win.rig = self._rig
        elif event == ABORT:
            if self._open.pop(key, None) is not None:
                self.aborted.append(key)
            else:
                self.notes.append(f'trial {spec.trial_id!r}: ABORT without an open window')
        else:
            raise ValueError(f'trial {spec.trial_id!r}: unknown TrialEvent.event {event} '
                             '(expected START=0, END=1, ABORT=2)')

    # ----- outputs ------------------------------------------------------------------------
    def pop_complete(self) -> list[TrialWindow]:
        """Windows whose END arrived and whose samples and wingbeats have reached past END."""
        out = self._done
        self._done = []
        for key in [k for k, w in self._open.items() if w.end_ns is not None and self._is_complete(w)]:
            out.append(self._finalize(self._open.pop(key)))
        if out or len(self._wb_t) + len(self._tun) > 2000:
            self._prune()      # what is kept beyond the horizon never changes a window: prune lazily
        return out

    def flush(self) -> list[TrialWindow]:
        """End of input: every window with an END, and problem windows for those without."""
        out = self._done
        self._done = []
        for key, win in list(self._open.items()):
            if win.end_ns is not None:
                out.append(self._finalize(win))
            else:
                out.append(_empty_window(win.spec, win.sweep_id, win.start_ns, self._latest_ns, win.rig,
                                         f'trial {win.spec.trial_id!r}: no END event (input ends '
                                         'inside the window)'))
        self._open.clear()
        self._pre.clear()
        self._n_pre = 0
        return out

    def open_windows(self) -> int:
        return len(self._open)

    def buffered_samples(self) -> int:
        """Samples held right now (pre-buffer + open windows): the memory bound."""
        return self._n_pre + sum(w.n for w in self._open.values())

    # ----- internals ----------------------------------------------------------------------
    def _is_complete(self, win: _Open) -> bool:
        end = win.end_ns
        if self._grace_ns is not None and self._latest_ns >= end + self._grace_ns:
            return True
        if self._latest_sample_ns < end:
            return False
        if self._latest_sample_ns >= end + self._wrench_grace_ns:
            return True
        if self._latest_tunnel_ns < end:
            return False
        if win.spec.gliding or self._latest_wb_ns >= end:
            return True
        return count_in_window(self._wb_t, win.start_ns, end) >= wingbeats_needed(win.spec.n_wingbeats)

    def _finalize(self, win: _Open) -> TrialWindow:
        start, end = win.start_ns, int(win.end_ns)
        trig = self._trig.window(start, end)
        if trig is not None:                  # the trigger's edges place the window
            start, end = max(start, trig[0]), min(end, trig[1] - 1)    # [rise, fall)
        if win.t_chunks:
            t = np.concatenate(win.t_chunks)
            w = np.concatenate(win.w_chunks)
            sel = window_mask(t, start, end)
            if not sel.all():
                t, w = t[sel], w[sel]
            if t.size > 1 and not bool(np.all(t[1:] > t[:-1])):     # the usual case is sorted already
                order = np.argsort(t, kind='stable')
                t, w = t[order], w[order]
                keep = np.ones(t.size, bool)
                keep[1:] = t[1:] != t[:-1]
                t, w = t[keep], w[keep]
        else:
            t, w = np.empty(0, np.int64), np.empty((0, 6))
        wb_t = np.asarray(self._wb_t, np.int64)
        wb_i = np.asarray(self._wb_i, np.int64)
        sel = window_mask(wb_t, start, end)
        wb_t, wb_i = wb_t[sel], wb_i[sel]
        order = np.argsort(wb_t, kind='stable')
        wb_t, wb_i = wb_t[order], wb_i[order]
        if wb_t.size:
            keep = np.ones(wb_t.size, bool)
            keep[1:] = wb_t[1:] != wb_t[:-1]
            wb_t, wb_i = wb_t[keep], wb_i[keep]
        inside = [(u, r) for (tt, u, r, _) in self._tun if start <= tt <= end]
        used = [s for (tt, _, _, s) in self._tun if start <= tt <= end]
        if inside:
            arr = np.asarray(inside)
            u, rho, src = float(arr[:, 0].mean()), float(arr[:, 1].mean()), 'window'
        else:
            before = [s for s in self._tun if s[0] < start]
            if before:
                last = max(before, key=lambda s: s[0])
                u, rho, src = last[1], last[2], 'before-start'
                used = [last[3]]
            else:
                u, rho, src = float('nan'), float('nan'), 'none'
        return TrialWindow(win.spec, win.sweep_id, win.start_ns, int(win.end_ns), t, w, wb_t, wb_i,
                           u, rho, len(inside), src, win.rig,
                           wind_not_measured=bool({'setpoint', 'operator_setpoint'} & set(used)),
                           wind_sources=','.join(sorted({u for u in used if u})),
                           trigger_start_ns=trig[0] if trig else None,
                           trigger_end_ns=trig[1] if trig else None)

    def _prune(self) -> None:
        self._trig.prune(min([w.start_ns for w in self._open.values()],
                             default=self._latest_ns) - self._pre_ns)
        """Forget wingbeats/tunnel states no open or future window can use."""
        horizon = self._latest_ns - self._pre_ns
        for win in self._open.values():
            horizon = min(horizon, win.start_ns)
        if self._wb_t:
            keep = [k for k, t in enumerate(self._wb_t) if t >= horizon]
            if len(keep) < len(self._wb_t):
                self._wb_t = [self._wb_t[k] for k in keep]
                self._wb_i = [self._wb_i[k] for k in keep]
        if self._tun:
            old = [s for s in self._tun if s[0] < horizon]
            new = [s for s in self._tun if s[0] >= horizon]
            self._tun = ([max(old, key=lambda s: s[0])] if old else []) + new
