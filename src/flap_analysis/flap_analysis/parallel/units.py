"""The units of work and what they return: reduce one bag or one segment, open a split bag,
join its segments' results (checked against the neighbours) and merge the rows."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable, Optional, Sequence

import numpy as np

from flap_common import topics
from flap_common.rig import Rig

from ..assembler import START, TrialAssembler
from ..bagreader import STREAM_SKEW_S, BagIssue, ContractReader
from ..drift_correction import DriftCorrector, read_drift_records
from ..records import TrialRow
from ..reduction import reduce_trial
from ..trialspec import to_spec

STREAMS = ('wrench', 'wingbeat', 'tunnel', 'event')
Call = tuple[Any, Callable, tuple, dict]          # (key, function, args, kwargs)
Then = Callable[[Any, Any], list]                 # (key, result) -> the calls that result enables


@dataclass
class Edges:
    """What a segment's neighbours must not overlap (stamps in ns; None: stream absent)."""

    lo: dict[str, int] = field(default_factory=dict)      # first stamp per stream
    hi: dict[str, int] = field(default_factory=dict)      # last stamp per stream
    rig_seen: bool = False              # a /rig/description was read in this unit
    event_before_rig: bool = False      # an event came before any /rig/description
    open_at_end: int = 0                # windows with an END not yet closed when the input ended
    late: list = field(default_factory=list)        # their (sweep_id, trial_id)
    late_notes: int = 0                 # drift notes about them (their place in the notes may differ)
    started: set = field(default_factory=set)       # (sweep_id, trial_id) of every START
    window_problems: int = 0            # windows the assembler could not cut (no START/END...)
    tunnel_fallbacks: int = 0           # windows without a tunnel state inside ('before-start'/'none')
    tunnel_none: int = 0                # windows without any tunnel state before their END


@dataclass
class UnitResult:
    """What one worker sends back for one unit (a bag, or one segment of a bag)."""

    index: int
    rows: list[TrialRow]
    issues: list[BagIssue]
    counts: dict[str, int]
    max_buffered: int
    rig_sources: list[str]
    bags_read: list[str]
    rig: Optional[Rig]                 # the rig in force at the end of the unit, if it set one
    aborted: list[tuple[str, str]]
    notes: list[str]                   # the assembler's remarks
    n_messages: int = 0
    drift_notes: list[str] = field(default_factory=list)
    edges: Edges = field(default_factory=Edges)
    n_open_issues: int = 0             # issues[:n_open_issues] came from opening the input


@dataclass
class BagOpening:
    """A split bag opened as a whole (once, beside its segments): its opening issues and drift records."""

    issues: list[BagIssue]
    bags_read: list[str]
    drift_records: dict
    drift_notes: list[str]
    n_messages: int                    # contract messages its index announces


@dataclass
class CampaignReading:
    """Every unit merged: what ``flap-analyze`` reports (the attributes of a ContractReader)."""

    rows: list[TrialRow] = field(default_factory=list)
    issues: list[BagIssue] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    max_buffered: int = 0                # most samples one worker held at once
    rig_sources: list[str] = field(default_factory=list)
    bags_read: list[str] = field(default_factory=list)
    rig: Rig = field(default_factory=Rig)
    aborted: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    n_messages: int = 0                  # messages the workers read
    progress_total: int = 0              # messages the bags' indexes announced (the bar's 100 %)
    progress_done: int = 0               # what the bar counted, summed over the workers
    units: int = 0                       # units of work dispatched (segments + whole bags)
    rejoined: list[str] = field(default_factory=list)   # split bags read again as one unit


class _EdgeAssembler(TrialAssembler):
    """A TrialAssembler that notes the stamp range of every stream it is fed (for the checks)."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.edges = Edges()

    def _see(self, stream: str, lo: int, hi: int) -> None:
        e = self.edges
        e.lo[stream] = min(e.lo.get(stream, lo), lo)
        e.hi[stream] = max(e.hi.get(stream, hi), hi)

    def set_rig(self, rig: Rig, first: bool = False) -> None:
        super().set_rig(rig, first)
        self.edges.rig_seen = True

    def add_wrench(self, t_ns: np.ndarray, w: np.ndarray, owned: bool = False) -> None:
        super().add_wrench(t_ns, w, owned)
        if len(t_ns):
            self._see('wrench', int(np.min(t_ns)), int(np.max(t_ns)))

    def add_wingbeat(self, t_ns: int, index: int = -1) -> None:
        super().add_wingbeat(t_ns, index)
        self._see('wingbeat', int(t_ns), int(t_ns))

    def add_tunnel(self, t_ns: int, wind_speed_mps: float, air_density_kgpm3: float,
                   wind_speed_source: str = '') -> None:
        super().add_tunnel(t_ns, wind_speed_mps, air_density_kgpm3, wind_speed_source)
        self._see('tunnel', int(t_ns), int(t_ns))

    def add_event(self, t_ns: int, event: int, sweep_id: str, spec: Any) -> None:
        if not self.edges.rig_seen:
            self.edges.event_before_rig = True
        self._see('event', int(t_ns), int(t_ns))
        super().add_event(t_ns, event, sweep_id, spec)
        if event == START:
            self.edges.started.add((str(sweep_id), to_spec(spec).trial_id))


_QUEUE = None          # a local worker's progress queue (set by the pool initializer)


def _init_worker(q) -> None:
    global _QUEUE
    _QUEUE = q


def reduce_unit(index: int, paths: Sequence[str], rig: Optional[Rig] = None, prebuffer_s: float = 30.0,
                report: Optional[Callable[[int, int], None]] = None,
                drift_correction: str = 'plan', label: Optional[str] = None,
                drift_records: Optional[dict] = None) -> UnitResult:
    """Read one unit and reduce its windows (runs in a worker; ``report(index, done)`` counts).

    ``label``: the unit is one segment of the bag ``label`` (sources are named after the bag);
    ``drift_records``: that bag's /sweep/drift_offsets, read once for all its segments.
    """
    if report is None and _QUEUE is not None:
        q = _QUEUE
        report = lambda i, done: q.put((i, done))  # noqa: E731
    cb = (lambda done: report(index, done)) if report is not None else None
    asm = _EdgeAssembler(rig=rig, prebuffer_s=prebuffer_s, grace_s=None, wrench_grace_s=STREAM_SKEW_S)
    reader = ContractReader(list(paths), rig=rig, progress=False, prebuffer_s=prebuffer_s, on_progress=cb,
                            assembler=asm, label=label, check_frame=label is None)
    if drift_records is not None:
        drift = DriftCorrector(drift_records, drift_correction)
    else:
        drift = DriftCorrector.from_bags(list(paths), drift_correction)   # the night's own offsets
    rows, keys, note_counts = [], [], []
    edges = asm.edges
    for source, win in reader.windows():
        if win.problem:
            edges.window_problems += 1
        elif win.tunnel_source != 'window':
            edges.tunnel_fallbacks += 1
            edges.tunnel_none += win.tunnel_source == 'none'
        n_notes = len(drift.notes)
        key = (win.sweep_id, win.spec.trial_id)
        win, corrected = drift.apply(win)
        rows.append(replace(reduce_trial(win), source=source, drift_corrected=corrected))
        keys.append(key)
        note_counts.append(len(drift.notes) - n_notes)
    # the windows still open when the input ended are the last ones yielded (the final flush)
    edges.open_at_end = n_late = min(reader.open_at_end, len(rows))
    edges.late = keys[len(keys) - n_late:]
    edges.late_notes = sum(note_counts[len(keys) - n_late:])
    own_rig = reader.assembler.rig if (reader.rig_sources and rig is None) else None
    return UnitResult(index, rows, reader.issues, reader.counts, reader.max_buffered, reader.rig_sources,
                      reader.bags_read, own_rig, reader.assembler.aborted, list(reader.assembler.notes),
                      sum(reader.counts.values()), drift.notes, edges, reader.n_open_issues)


def reduce_segments(segments: Sequence[tuple[int, str]], rig: Optional[Rig] = None,
                    prebuffer_s: float = 30.0, report: Optional[Callable[[int, int], None]] = None,
                    **kw: Any) -> list[UnitResult]:
    """``reduce_unit`` for each ``(index, segment file)`` in turn (one batch of a bag's segments;
    memory: one segment at a time)."""
    return [reduce_unit(index, [path], rig, prebuffer_s, report, **kw) for index, path in segments]


def open_bag(paths: Sequence[str], rig: Optional[Rig] = None, drift_correction: str = 'plan') -> BagOpening:
    """A split bag opened as a whole, as the sequential reading does (the opening
    issues it reports: missing topics, types, frame), and read its drift records once."""
    reader = ContractReader(list(paths), rig=rig, progress=False)
    bags = reader.open()
    has_drift = any(c.topic == topics.SWEEP_DRIFT_OFFSETS for b in bags for c in b.reader.connections)
    for b in bags:
        try:
            b.reader.close()
        except Exception:  # noqa: BLE001 - closing only
            pass
    notes: list[str] = []
    records = read_drift_records(list(paths), notes) if drift_correction != 'none' and has_drift else {}
    return BagOpening(reader.issues, [str(b.path) for b in bags], records, notes,
                      sum(b.count for b in bags))


def join_segments(bag_index: int, opening: BagOpening, parts: Sequence[UnitResult],
                  rig_override: bool) -> Optional[UnitResult]:
    """The split bag's result as one unit's, or None when reading its segments alone may differ
    from reading the bag in one go (then the bag is read again as one unit)."""
    if not parts or any(not p.bags_read or len(p.issues) > p.n_open_issues for p in parts):
        return None                     # a segment could not be opened or read cleanly
    last = len(parts) - 1
    pre_hi: dict[str, int] = {}         # running max of every stream over the segments before
    any_rig = any_tunnel = False
    for k, p in enumerate(parts):
        e = p.edges
        if e.window_problems and last > 0:
            return None
        if k < last and e.open_at_end:
            # read whole, such a window closes later: fine unless the trial STARTs again before
            # (the sequential reading would drop the first window) or its drift note moves
            if e.late_notes or any(key in q.edges.started for q in parts[k + 1:] for key in e.late):
                return None
        if k > 0:
            if p.notes:                 # e.g. an ABORT whose START is in another segment
                return None
            if e.event_before_rig and any_rig and not rig_override:
                return None
            if 'event' in e.lo and any(pre_hi.get(s, -2**63) >= e.lo['event'] for s in STREAMS):
                return None             # an earlier segment has data inside this one's windows
            if 'event' in pre_hi and any(e.lo.get(s, 2**63) <= pre_hi['event'] for s in STREAMS):
                return None             # this one has data inside an earlier one's windows
            if e.tunnel_none and any_tunnel:
                return None
            if e.tunnel_fallbacks and pre_hi.get('tunnel', -2**63) >= e.lo.get('tunnel', 2**63):
                return None             # the last state before START may be an earlier one
        for s in STREAMS:
            if s in e.hi:
                pre_hi[s] = max(pre_hi.get(s, e.hi[s]), e.hi[s])
        any_rig |= e.rig_seen
        any_tunnel |= 'tunnel' in e.hi
    # the later segments' data must also stay out of every earlier segment's windows
    ev_hi: list = []                    # last event stamp over parts[:k + 1]
    for p in parts:
        h = p.edges.hi.get('event')
        prev = ev_hi[-1] if ev_hi else None
        ev_hi.append(h if prev is None else (prev if h is None else max(prev, h)))
    suf_lo: dict[str, int] = {}
    for k in range(last, 0, -1):
        for s in STREAMS:
            if s in parts[k].edges.lo:
                suf_lo[s] = min(suf_lo.get(s, parts[k].edges.lo[s]), parts[k].edges.lo[s])
        if ev_hi[k - 1] is not None and any(v <= ev_hi[k - 1] for v in suf_lo.values()):
            return None
    counts: dict[str, int] = {}
    for p in parts:
        for key, v in p.counts.items():
            counts[key] = counts.get(key, 0) + v
    rigged = [p.rig for p in parts if p.rig is not None]
    label = opening.bags_read[0] if opening.bags_read else parts[0].bags_read[0]
    return UnitResult(
        bag_index, [r for p in parts for r in p.rows], list(opening.issues), counts,
        max(p.max_buffered for p in parts), [label] if any(p.rig_sources for p in parts) else [],
        list(opening.bags_read), rigged[-1] if rigged else None, [a for p in parts for a in p.aborted],
        list(parts[0].notes), sum(p.n_messages for p in parts),
        list(opening.drift_notes) + [n for p in parts for n in p.drift_notes])


# ----- planning ---------------------------------------------------------------------------
def merge(results: Sequence[UnitResult], issues: Optional[list[BagIssue]] = None) -> CampaignReading:
    """One campaign from the bags' results (in input order): rows by window START (ties in
    input order), the rest in input order; the rig is the last one a bag set (by the bag's
    first trial)."""
    out = CampaignReading(issues=list(issues or []))
    tagged = []
    for res in sorted(results, key=lambda r: r.index):
        out.issues += res.issues
        for k, v in res.counts.items():
            out.counts[k] = out.counts.get(k, 0) + v
        out.max_buffered = max(out.max_buffered, res.max_buffered)
        out.rig_sources += [s for s in res.rig_sources if s not in out.rig_sources]
        out.bags_read += res.bags_read
        out.aborted += res.aborted
        out.notes += res.notes + res.drift_notes
        out.n_messages += res.n_messages
        tagged += [(row.start_ns, res.index, k, row) for k, row in enumerate(res.rows)]
    tagged.sort(key=lambda x: x[:3])
    out.rows = [x[3] for x in tagged]
    rigged = [r for r in results if r.rig is not None]
    if rigged:
        first = {r.index: min((row.start_ns for row in r.rows), default=0) for r in rigged}
        out.rig = max(rigged, key=lambda r: (first[r.index], r.index)).rig
    return out
