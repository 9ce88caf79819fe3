"""LiveAnalysis: the live node's pure core, the offline analyzer's code path fed message by message.

Raw /ft/wrench CDR records are decoded in batches with ``cdr.decode_wrench_stamped`` (the bag
reader's decoder), fed with the other streams to a ``TrialAssembler``; complete windows go through
``reduction.reduce_trial`` into a ``Campaign`` whose ``fit`` (``stability.fit_sets``) gives the
slopes. So a bag replayed into the node gives the very numbers ``flap-analyze`` gives.

Over DDS the topics are not ordered against each other, so before asking the assembler for
finished windows this core waits until the tunnel stream has also passed every pending END (the
window's U is the mean of the tunnel states inside it), and until a /rig/description has arrived
(a latched rig may come after the first trials' events), or ``settle_s`` of wall time went by.

One TrialResult per trial: the trial as measured (``body_subtracted`` false). Body subtraction is
a property of a whole (config, U, f) set and shows on the slopes, which are re-published whenever
a set changes (a new point, its body replicates completed, a new a0). Only the sets a trial
touches are refitted (``Campaign.fit_changed``), and only their (body_config, body_subtracted)
power laws, so a refit costs the same at the 14,112th trial as at the 100th.

A window whose START carries a stopping rule (issue 27) is also followed wingbeat by wingbeat
(``live_stops.LiveStops``): ``LiveUpdate.stops`` says when its answer is known, at once, without
waiting for END or the other streams.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Optional

import numpy as np

from flap_common.rig import Rig

from .assembler import ABORT, END, START, TrialAssembler, TrialWindow
from .campaign import Campaign, power_fits
from .live_stops import LiveStops, Stop
from .records import SlopeRow, TrialRow
from .reduction import invalid_row, reduce_trial
from .trialspec import reduced_spec
from .wrench_input import decode_records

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
    removed: list[SetKey] = field(default_factory=list)   # sets that no longer exist
    stops: list[Stop] = field(default_factory=list)       # windows whose answer became known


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
        self.stops = LiveStops(prebuffer_s=prebuffer_s)
        self.stops.rig = rig or Rig()
        self.campaign = Campaign(rig or Rig())
        self.se_target = se_target_per_rad
        self.settle_s = float(settle_s)
        self.batch = int(batch)
        self._pending: list[bytes] = []
        self._ends: list[tuple[int, float]] = []      # (END stamp, wall time seen) not yet popped
        self._latest_tunnel_ns = -(2 ** 62)
        self._rig_seen = False
        self._published: dict[SetKey, tuple] = {}
        self.current: dict[SetKey, SlopeRow] = {}     # latest fit of every set (the full table)
        self._power: dict[tuple[str, bool], Any] = {}       # (config, body_subtracted) -> PowerLawFit
        self._power_dirty: set[tuple[str, bool]] = set()
        self._power_inputs: dict[tuple[str, bool], tuple] = {}   # what each power law was fitted to
        self.samples_in = 0
        self.corrupt_records = 0
        self.trials_out = 0
        self.notes: list[str] = []

    # ----- inputs -------------------------------------------------------------------------
    def set_rig(self, rig: Rig) -> None:
        self.flush_wrench()
        self.assembler.set_rig(rig, first=not self._rig_seen)
        self.stops.rig = rig
        self._rig_seen = True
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
        self.stops.add_samples(t_ns, w)

    def flush_wrench(self) -> None:
        if not self._pending:
            return
        records, self._pending = self._pending, []
        t, w, errors = decode_records(records)
        for exc in errors:
            self.corrupt_records += 1
            if self.corrupt_records <= 5:
                self.notes.append(f'/ft/wrench: corrupt record skipped ({exc})')
        self.samples_in += int(t.size)
        self.stops.add_samples(t, w)
        self.assembler.add_wrench(t, w, owned=True)

    def add_wingbeat(self, t_ns: int, index: int) -> None:
        self.assembler.add_wingbeat(t_ns, index)
        self.stops.add_mark(t_ns)

    def add_tunnel(self, t_ns: int, wind_speed_mps: float, air_density_kgpm3: float,
                   wind_speed_source: str = '') -> None:
        """One /tunnel/state; ``wind_speed_source`` as flap-analyze reads it (setpoint flags)."""
        self.assembler.add_tunnel(t_ns, wind_speed_mps, air_density_kgpm3, wind_speed_source)
        self._latest_tunnel_ns = max(self._latest_tunnel_ns, int(t_ns))
        self.stops.add_tunnel(wind_speed_mps, air_density_kgpm3)

    def add_event(self, t_ns: int, event: int, sweep_id: str, spec: Any, wall_s: float,
                  end_reason: str = '', end_wingbeats: int = 0) -> None:
        """One TrialEvent: its spec (the message's: a START's carries its stopping rule) and an
        END's ``end_reason``/``end_wingbeats`` (a stopped window averages its whole wingbeats,
        ``trialspec.reduced_spec``); raises ValueError for an unknown event code or a bad spec."""
        self.flush_wrench()
        reduced = reduced_spec(spec, event, end_reason, end_wingbeats)
        self.assembler.add_event(t_ns, event, sweep_id, reduced)
        if event == START:
            self.stops.start(t_ns, sweep_id, spec)
        elif event in (END, ABORT):
            self.stops.end(sweep_id, reduced.trial_id)
        if event == END:
            self._ends.append((int(t_ns), float(wall_s)))

    # ----- outputs ------------------------------------------------------------------------
    def _settled(self, wall_s: float) -> bool:
        return all((self._latest_tunnel_ns >= end and self._rig_seen) or wall_s - seen >= self.settle_s
                   for end, seen in self._ends)

    def poll(self, wall_s: float) -> LiveUpdate:
        """Reduce the windows that are complete; refit and return the slope sets that changed."""
        self.flush_wrench()
        update = LiveUpdate(stops=self.stops.poll())
        self.notes.extend(self.stops.notes)
        self.stops.notes.clear()
        if not self._settled(wall_s):
            return update
        windows = self.assembler.pop_complete()
        if not windows:
            return update
        done_ends = {w.end_ns for w in windows}
        self._ends = [(e, s) for e, s in self._ends if e not in done_ends]
        rows = []
        for win in windows:
            row = self._reduce(win)
            rows.append(row)
            update.trials.append((row, win))
        self.trials_out += len(windows)
        update.slopes, update.removed = self.add_rows(rows)
        return update

    def add_rows(self, rows: list[TrialRow]) -> tuple[list[SlopeRow], list[SetKey]]:
        """Add reduced trials to the campaign and refit what they touched.

        Returns (slope sets whose content changed, sets that vanished); ``current`` is brought
        up to date, the touched power laws are refitted on the next ``power_law_fits``.
        """
        for row in rows:
            self.campaign.add(row)
        fit = self.campaign.fit_changed(se_target=self.se_target)
        removed = [k for k, r in self.current.items()
                   if (r.body_config, r.body_subtracted, round(r.frequency_hz, 6)) in fit.covered]
        for k in removed:
            del self.current[k]
        changed = []
        for row in fit.slopes:
            key, sig = set_key(row), _signature(row)
            self.current[key] = row
            if self._published.get(key) != sig:
                self._published[key] = sig
                changed.append(row)
        removed = [k for k in removed if k not in self.current]
        for k in removed:
            self._published.pop(k, None)
        self._power_dirty |= {(r.body_config, r.body_subtracted) for r in changed} | {(c, s) for c, s, _ in fit.covered}
        return changed, removed

    def power_law_fits(self) -> dict[tuple[str, bool], Any]:
        """{(config, body_subtracted): PowerLawFit} of slope = a St^b + c, as ``power_fits`` gives
        for the full table; refits only the groups whose sets changed since the last call."""
        groups, self._power_dirty = self._power_dirty, set()
        if groups:
            members: dict[tuple[str, bool], list[SlopeRow]] = {g: [] for g in groups}
            for _, r in sorted(self.current.items()):
                members.get((r.body_config, r.body_subtracted), []).append(r)
            for g, rows in members.items():
                # a moved a0 or a gliding set changes no flapping (St, slope, SE): same fit
                inputs = tuple(repr((r.strouhal, r.slope_per_rad, r.slope_se_per_rad))
                               for r in rows if r.frequency_hz > 0)
                if self._power_inputs.get(g) == inputs:
                    continue
                self._power_inputs[g] = inputs
                fits = power_fits(rows)       # a group too small to fit is no news
                if g in fits:
                    self._power[g] = fits[g]
                else:
                    self._power.pop(g, None)
        return dict(self._power)

    def _reduce(self, win: TrialWindow) -> TrialRow:
        """reduce_trial, but a bug in it costs one trial (reported invalid), not the node."""
        try:
            return reduce_trial(win)
        except Exception as exc:  # noqa: BLE001 - keep the live node alive, say what happened
            message = (f'trial {win.spec.trial_id!r}: reduction failed ({type(exc).__name__}: {exc}); '
                       'please report this with the bag')
            self.notes.append(message)
            return invalid_row(win, win.rig, message)

    def slopes(self) -> list[SlopeRow]:
        """The latest fit of every set (not only the changed ones), sorted by set."""
        return [self.current[k] for k in sorted(self.current)]

    def buffered_samples(self) -> int:
        return self.assembler.buffered_samples() + len(self._pending)
