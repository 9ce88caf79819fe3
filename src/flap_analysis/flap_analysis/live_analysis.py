"""LiveAnalysis: the live node's pure core, the offline analyzer's code path fed message by message.

Raw /ft/wrench CDR records are decoded in batches with ``cdr.decode_wrench_stamped`` (the bag
reader's decoder), fed with the other streams to a ``TrialAssembler``; complete windows go through
``reduction.reduce_trial`` into a ``Campaign`` whose ``fit`` (``stability.fit_sets``) gives the
slopes. So a bag replayed into the node gives the very numbers ``flap-analyze`` gives.

Over DDS the topics are not ordered against each other, so before asking the assembler for
finished windows this core waits until the tunnel stream has also passed every pending END (the
window's U is the mean of the tunnel states inside it), or ``settle_s`` of wall time went by.

One TrialResult per trial: the trial as measured (``body_subtracted`` false). Body subtraction is
a property of a whole (config, U, f) set and shows on the slopes, which are re-published whenever
a set changes (a new point, its body replicates completed, a new a0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Optional

import numpy as np

from flap_common.rig import Rig

from .assembler import END, TrialAssembler, TrialWindow
from .campaign import Campaign
from flap_common.wrench_cdr import CdrError, decode_wrench_stamped
from .records import SlopeRow, TrialRow
from .reduction import reduce_trial

SetKey = tuple[str, float, float]


def set_key(row: SlopeRow) -> SetKey:
    """(body_config, U, f): a Campaign set is either body-subtracted or raw, never both, so the
    latest message for a key replaces the earlier ones (also when it turns body-subtracted)."""
    return (row.body_config, row.wind_speed_mps, row.frequency_hz)


def _signature(row: SlopeRow) -> tuple:
    """Comparable content of a SlopeRow (NaN-safe, extra excluded)."""
    return tuple(repr(getattr(row, f.name)) for f in fields(row) if f.name != 'extra')


@dataclass
class LiveUpdate:
    """What one poll produced: reduced trials (with their windows) and changed slope sets."""

    trials: list[tuple[TrialRow, TrialWindow]] = field(default_factory=list)
    slopes: list[SlopeRow] = field(default_factory=list)


class LiveAnalysis:
    """Feed messages in arrival order; call :meth:`poll` periodically."""

    def __init__(self, rig: Optional[Rig] = None, se_target_per_rad: Optional[float] = None,
                 prebuffer_s: float = 2.0, grace_s: float = 2.0, settle_s: float = 2.0,
                 batch: int = 4096) -> None:
        if se_target_per_rad is not None and not (math.isfinite(se_target_per_rad) and se_target_per_rad > 0):
            raise ValueError('se_target_per_rad must be a positive number or None (off)')
        if settle_s < 0 or batch < 1:
            raise ValueError('settle_s must be >= 0 and batch >= 1')
        self.assembler = TrialAssembler(rig=rig, prebuffer_s=prebuffer_s, grace_s=grace_s)
        self.campaign = Campaign(rig or Rig())
        self.se_target = se_target_per_rad
        self.settle_s = float(settle_s)
        self.batch = int(batch)
        self._pending: list[bytes] = []
        self._ends: list[tuple[int, float]] = []      # (END stamp, wall time seen) not yet popped
        self._latest_tunnel_ns = -(2 ** 62)
        self._published: dict[SetKey, tuple] = {}
        self.current: dict[SetKey, SlopeRow] = {}     # latest fit of every set (for republishing)
        self.samples_in = 0
        self.corrupt_records = 0
        self.trials_out = 0
        self.notes: list[str] = []

    # ----- inputs -------------------------------------------------------------------------
    def set_rig(self, rig: Rig) -> None:
        self.flush_wrench()
        self.assembler.set_rig(rig)
        self.campaign.rig = rig

    def add_wrench_raw(self, record: bytes) -> None:
        """One serialized WrenchStamped (``raw=True`` subscription)."""
        self._pending.append(record)
        if len(self._pending) >= self.batch:
            self.flush_wrench()

    def add_wrench(self, t_ns: np.ndarray, w: np.ndarray) -> None:
        """Already decoded samples (e.g. a WrenchBlock)."""
        self.flush_wrench()
        self.samples_in += int(np.size(t_ns))
        self.assembler.add_wrench(t_ns, w)

    def flush_wrench(self) -> None:
        if not self._pending:
            return
        records, self._pending = self._pending, []
        try:
            t, w = decode_wrench_stamped(records)
        except CdrError:
            t, w = self._decode_each(records)
        self.samples_in += int(t.size)
        self.assembler.add_wrench(t, w)

    def _decode_each(self, records: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
        ts, ws = [], []
        for raw in records:
            try:
                t, w = decode_wrench_stamped([raw])
            except CdrError as exc:
                self.corrupt_records += 1
                if self.corrupt_records <= 5:
                    self.notes.append(f'/ft/wrench: corrupt record skipped ({exc})')
                continue
            ts.append(t)
            ws.append(w)
        if not ts:
            return np.empty(0, np.int64), np.empty((0, 6))
        return np.concatenate(ts), np.concatenate(ws)

    def add_wingbeat(self, t_ns: int, index: int) -> None:
        self.assembler.add_wingbeat(t_ns, index)

    def add_tunnel(self, t_ns: int, wind_speed_mps: float, air_density_kgpm3: float) -> None:
        self.assembler.add_tunnel(t_ns, wind_speed_mps, air_density_kgpm3)
        self._latest_tunnel_ns = max(self._latest_tunnel_ns, int(t_ns))

    def add_event(self, t_ns: int, event: int, sweep_id: str, spec: Any, wall_s: float) -> None:
        """One TrialEvent; raises ValueError (from the assembler) for an unknown event code."""
        self.flush_wrench()
        self.assembler.add_event(t_ns, event, sweep_id, spec)
        if event == END:
            self._ends.append((int(t_ns), float(wall_s)))

    # ----- outputs ------------------------------------------------------------------------
    def _settled(self, wall_s: float) -> bool:
        return all(self._latest_tunnel_ns >= end or wall_s - seen >= self.settle_s
                   for end, seen in self._ends)

    def poll(self, wall_s: float) -> LiveUpdate:
        """Reduce the windows that are complete; refit and return the slope sets that changed."""
        self.flush_wrench()
        update = LiveUpdate()
        if not self._settled(wall_s):
            return update
        windows = self.assembler.pop_complete()
        if not windows:
            return update
        done_ends = {w.end_ns for w in windows}
        self._ends = [(e, s) for e, s in self._ends if e not in done_ends]
        for win in windows:
            row = self._reduce(win)
            self.campaign.add(row)
            update.trials.append((row, win))
        self.trials_out += len(windows)
        update.slopes = self._changed_slopes()
        return update

    def _reduce(self, win: TrialWindow) -> TrialRow:
        """reduce_trial, but a bug in it costs one trial (reported invalid), not the node."""
        try:
            return reduce_trial(win)
        except Exception as exc:  # noqa: BLE001 - keep the live node alive, say what happened
            message = (f'trial {win.spec.trial_id!r}: reduction failed ({type(exc).__name__}: {exc}); '
                       'please report this with the bag')
            self.notes.append(message)
            s, nan = win.spec, math.nan
            return TrialRow(trial_id=s.trial_id, sweep_id=win.sweep_id, body_config=s.body_config,
                            wings_attached=s.wings_attached, wind_speed_mps=win.wind_speed_mps,
                            air_density_kgpm3=win.air_density_kgpm3, frequency_hz=s.frequency_hz,
                            pitch_rad=s.pitch_rad, strouhal=nan, n_wingbeats_used=0, cl=nan, cd=nan,
                            cm_le=nan, cn=nan, valid=False, message=message,
                            nominal_wind_speed_mps=s.wind_speed_mps, start_ns=int(win.start_ns))

    def _changed_slopes(self) -> list[SlopeRow]:
        changed = []
        fits = self.campaign.fit(se_target=self.se_target)
        self.current = {set_key(row): row for row in fits}
        for row in fits:
            key, sig = set_key(row), _signature(row)
            if self._published.get(key) != sig:
                self._published[key] = sig
                changed.append(row)
        return changed

    def slopes(self) -> list[SlopeRow]:
        """The latest fit of every set (not only the changed ones), sorted by set."""
        return [self.current[k] for k in sorted(self.current)]

    def buffered_samples(self) -> int:
        return self.assembler.buffered_samples() + len(self._pending)
