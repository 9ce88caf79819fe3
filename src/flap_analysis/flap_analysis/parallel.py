"""Reduce a campaign's bags in parallel: local worker processes or a Dask distributed cluster.

Units of work. A bag the recorder wrote is a series of segment files (flap_bag.segments: a
segment closes after each trial END, holds every sample of its trials and starts with the
latched /rig/description), so each segment file is one unit and one night uses every core. A
bag of one file, bare .mcap/.db3 files given together, or a bag rosbags cannot open as a whole
is one unit. Units are dispatched largest first; each worker streams only its own segment
(memory: one segment's reader per worker) and returns the reduced TrialRows, never samples.

Exactness. A segment read alone gives the windows the whole bag gives when nothing crosses its
boundaries; every segment unit reports the stamp range of each stream and of its events, the
windows it could not close, whether a window used the rig from before its first
/rig/description, and so on, and ``join_segments`` checks those against the neighbouring
segments. A bag that fails any check is reduced again as one unit (the sequential reading),
so the split can cost time, never a different answer.

Merge. Rows in order of their window's START (ties: input order), so a trial recorded again on
a later night replaces the earlier one (``Campaign.add``); everything else in input order.
``--jobs 1``, ``--jobs N`` and a cluster run the same functions on the same units, and the merge
does not depend on which finished first: their results are bit-identical.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import uuid
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np

from flap_common import topics
from flap_common.rig import Rig

from .assembler import START, TrialAssembler
from .bagreader import BagIssue, ContractReader, expand_inputs
from .drift_correction import DriftCorrector, read_drift_records
from .progress import Progress
from .records import TrialRow
from .reduction import reduce_trial
from .trialspec import to_spec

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
    asm = _EdgeAssembler(rig=rig, prebuffer_s=prebuffer_s, grace_s=None)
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
    bags = reader._open()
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
@dataclass
class _Bag:
    index: int
    paths: list[str]                   # the bag as one unit
    segments: list[tuple[str, int]]    # (storage file, messages) when the bag is split
    drift_listed: bool = True          # metadata.yaml lists /sweep/drift_offsets messages (or may)


def units_of(paths: Sequence[Path]) -> list[list[str]]:
    """Bags: each bag directory alone; bare files of one directory together."""
    units: list[list[str]] = []
    last_dir = None
    for p in paths:
        if p.is_file() and last_dir == p.parent and units:
            units[-1].append(str(p.resolve()))
        else:
            units.append([str(p.resolve())])
        last_dir = p.parent if p.is_file() else None
    return units


def _plan_bag(index: int, paths: list[str]) -> _Bag:
    """A bag directory of several segments: its storage files with their message counts (from
    metadata.yaml), in recording order, and whether it lists drift records; no segments when
    the bag is read as one unit."""
    path = Path(paths[0])
    if len(paths) != 1 or not path.is_dir():
        return _Bag(index, paths, [])
    import yaml
    try:                  # metadata.yaml only: the segments are opened by their workers
        with open(path / 'metadata.yaml', encoding='utf-8') as fh:
            info = yaml.load(fh, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
        meta = info['rosbag2_bagfile_information']
        files = [(str(path / Path(f['path']).name), int(f.get('message_count', 0))) for f in meta['files']]
        drift = [t for t in meta.get('topics_with_message_count') or []
                 if t['topic_metadata']['name'] == topics.SWEEP_DRIFT_OFFSETS]
        drift_listed = any(int(t.get('message_count', 1)) != 0 for t in drift)
    except Exception:  # noqa: BLE001 - old metadata without 'files', or unreadable: one unit
        return _Bag(index, paths, [])
    if len(files) < 2 or not all(Path(f).is_file() for f, _ in files):
        return _Bag(index, paths, [])
    return _Bag(index, paths, files, drift_listed)


def _size(paths: Sequence[str]) -> int:
    """Contract messages a unit's index announces (a bag that cannot be opened counts 0: its
    worker reports the problem)."""
    from rosbags.rosbag2 import Reader
    from flap_bag.contract import CONTRACT_TYPES
    total = 0
    for path in paths:
        try:
            with Reader(Path(path)) as r:
                total += sum(c.msgcount for c in r.connections if CONTRACT_TYPES.get(c.topic) == c.msgtype)
        except Exception:  # noqa: BLE001 - only a progress estimate
            pass
    return total


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _keep_freed_memory() -> None:
    """glibc: keep freed blocks of up to 32 MB in the heap instead of unmapping them.

    Every chunk read allocates a few hundred kB to a few MB (the chunk, the decoded samples)
    and frees them soon after; by default glibc maps and unmaps such blocks, and touching the
    fresh pages cost about 500,000 page faults and a fifth of the CPU per 20 M samples. The
    heap then stays at the reading's peak (one segment), which is the bound anyway. Set in
    this process before the workers fork, so they inherit it; a no-op elsewhere.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return
    _MALLOC_TUNED = True
    try:
        import ctypes
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024)
    mallopt(M_TRIM_THRESHOLD, 256 * 1024 * 1024)


_MALLOC_TUNED = False


# ----- executors ----------------------------------------------------------------------------
def _start_hook(ex: Any) -> None:
    hook, ex.started = getattr(ex, 'started', None), None
    if hook is not None:
        import threading
        threading.Thread(target=hook, name='flap-analyze-setup', daemon=True).start()


class _Serial:
    """Runs the calls here, one after another (``--jobs 1``)."""

    width = 1

    def __init__(self, count: Callable[[Any, int], None]) -> None:
        self.count = count

    def run(self, calls: list[Call], then: Optional[Then] = None) -> dict:
        out = {}
        todo = deque(calls)
        while todo:
            key, fn, args, kw = todo.popleft()
            takes_report = fn is reduce_unit or fn is reduce_segments
            out[key] = fn(*args, **kw, report=self.count) if takes_report else fn(*args, **kw)
            if then is not None:
                todo += then(key, out[key])
        return out

    def close(self) -> None:
        pass


class _Pool:
    """Local worker processes; progress comes back through a queue."""

    def __init__(self, jobs: int, count: Callable[[Any, int], None]) -> None:
        # fork: workers start at once with the modules loaded, and are this process's own
        # children (their CPU shows in its rusage); spawn where there is no fork
        ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
        self.q = ctx.Queue()
        self.count = count
        self.width = jobs
        self.pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init_worker,
                                        initargs=(self.q,))

    def _drain(self, timeout: Optional[float]) -> None:
        try:
            while True:
                item = self.q.get(timeout=timeout) if timeout else self.q.get_nowait()
                if item is None:        # a call finished (see run): stop waiting at once
                    if timeout:
                        return
                    continue
                self.count(*item)
                timeout = None
        except queue_mod.Empty:
            pass

    def run(self, calls: list[Call], then: Optional[Then] = None) -> dict:
        futures: dict = {}
        finished: queue_mod.SimpleQueue = queue_mod.SimpleQueue()

        # completions come by callback (polling every future after every progress message cost
        # O(units^2): about 1 s of the parent's CPU for a thousand segments), and each wakes
        # the wait below at once instead of after its timeout
        def one_done(key: Any) -> None:
            finished.put(key)
            self.q.put(None)

        def submit(batch: list) -> None:
            for key, fn, args, kw in batch:
                futures[key] = f = self.pool.submit(fn, *args, **kw)
                f.add_done_callback(lambda _f, key=key: one_done(key))
        submit(calls)
        if futures:                 # a fork pool has started all its workers at the first submit
            _start_hook(self)
        n_done = 0
        while n_done < len(futures):
            self._drain(0.2)
            while True:
                try:
                    key = finished.get_nowait()
                except queue_mod.Empty:
                    break
                n_done += 1
                if then is not None:
                    submit(then(key, futures[key].result()))
        out = {key: f.result() for key, f in futures.items()}
        self._drain(None)
        return out

    def close(self) -> None:
        self.pool.shutdown()
        self._drain(None)
        self.q.close()


SCHEDULER_CONNECT_TIMEOUT_S = 10.0    # how long --scheduler tries to reach the cluster


class _Dask:
    """A Dask distributed cluster; a unit's messages count when it finishes."""

    def __init__(self, scheduler: str, count: Callable[[Any, int], None]) -> None:
        try:
            from distributed import Client
        except ImportError as exc:     # pragma: no cover - distributed is pinned in requirements.txt
            raise RuntimeError('--scheduler needs dask.distributed (pip install -r requirements.txt)') from exc
        try:
            self.client = Client(scheduler, timeout=SCHEDULER_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise RuntimeError(f'cannot reach the Dask scheduler {scheduler}: {exc} (is the cluster up, '
                               'and is the address tcp://HOST:PORT?)') from exc
        self.count = count
        try:
            self.width = max(1, len(self.client.scheduler_info().get('workers', {})))
        except Exception:  # noqa: BLE001 - only sizes the batches
            self.width = 8
        self.tag = uuid.uuid4().hex[:12]      # keys of this call only, never an earlier call's

    def run(self, calls: list[Call], then: Optional[Then] = None) -> dict:
        from distributed import as_completed
        _start_hook(self)
        by_key: dict = {}

        def submit(batch: list) -> list:
            futs = []
            for key, fn, args, kw in batch:
                fut = self.client.submit(fn, *args, **kw, pure=False,
                                         key=f'flap-{fn.__name__}-{"-".join(map(str, key))}-{self.tag}')
                by_key[fut.key] = key
                futs.append(fut)
            return futs
        out = {}
        pending = as_completed(submit(calls))
        for fut in pending:
            res = fut.result()
            key = by_key[fut.key]
            out[key] = res
            for r in (res if isinstance(res, list) else [res]):
                if isinstance(r, UnitResult):
                    self.count(r.index, r.n_messages)
            if then is not None:
                for more in submit(then(key, res)):
                    pending.add(more)
        return out

    def close(self) -> None:
        self.client.close()


# ----- the campaign -----------------------------------------------------------------------
def read_campaign(paths: Sequence[Union[str, Path]], rig: Optional[Rig] = None, jobs: int = 1,
                  scheduler: Optional[str] = None, progress: Optional[bool] = False,
                  prebuffer_s: float = 30.0, drift_correction: str = 'plan',
                  on_started: Optional[Callable[[], None]] = None) -> CampaignReading:
    """Reduce every bag of ``paths`` with ``jobs`` local processes, or on the Dask cluster at
    ``scheduler`` (``tcp://host:port``), and merge them into one campaign's rows.

    ``on_started`` runs in a thread of this process once the workers exist (never before a
    fork), to overlap the caller's own set-up with the reading; with ``jobs=1`` it is not run.
    """
    if jobs < 1:
        raise ValueError(f'jobs must be >= 1, got {jobs}')
    _keep_freed_memory()
    issues: list[BagIssue] = []
    bags = [_plan_bag(i, u) for i, u in enumerate(units_of(expand_inputs(paths, issues)))]
    whole = {b.index: _size(b.paths) for b in bags if not b.segments}
    done: dict[Any, int] = {}
    bar = Progress(sum(whole.values()), 'flap-analyze', enabled=progress or None)

    def count(key: Any, n: int) -> None:
        done[key] = n
        bar.update(sum(done.values()))

    n_units = sum(len(b.segments) or 1 for b in bags)
    if scheduler:
        ex: Any = _Dask(scheduler, count)
    elif jobs == 1 or n_units <= 1:
        ex = _Serial(count)
    else:
        ex = _Pool(min(jobs, n_units), count)
    slot = iter(range(1 << 30))         # a progress slot per unit run
    rejoined: list[_Bag] = []
    split = {b.index: b for b in bags if b.segments}
    # Consecutive segments of a bag travel in batches of about 1/24 of a worker's share, so that
    # dispatching a thousand small tasks does not keep the parent busy; a worker still reduces
    # them one segment at a time.
    target = max(1, sum(s for b in split.values() for _, s in b.segments) // (24 * ex.width))
    # the bar's 100 %: metadata.yaml's counts for a split bag until it is opened, then its index's
    total = [sum(whole.values())]

    def add_total(n: int) -> None:
        total[0] += n
        bar.total = max(total[0], 1)
    add_total(sum(n for b in split.values() for _, n in b.segments))

    def whole_call(b: _Bag) -> Call:
        return (('bag', b.index), reduce_unit, (next(slot), b.paths, rig, prebuffer_s),
                dict(drift_correction=drift_correction))

    def segment_calls(b: _Bag, drift_records: dict) -> list[tuple[int, Call]]:
        kw = dict(label=b.paths[0], drift_records=drift_records, drift_correction=drift_correction)
        calls, group = [], []
        for k, (path, size) in enumerate(b.segments):
            group.append((next(slot), path, size))
            if sum(g[2] for g in group) >= target or k == len(b.segments) - 1:
                calls.append((sum(g[2] for g in group), (('seg', b.index, k + 1 - len(group)), reduce_segments,
                              ([(i, p) for i, p, _ in group], rig, prebuffer_s), kw)))
                group = []
        return calls

    def largest_first(calls: list[tuple[int, Call]]) -> list[Call]:
        return [c for _, c in sorted(calls, key=lambda c: -c[0])]

    # A split bag is opened whole once (its opening issues and drift records, as the sequential
    # reading finds them); its segments need the drift records, so they wait for that opening
    # unless metadata.yaml lists none (the usual case: then they start at once, beside it).
    early = {i for i, b in split.items() if drift_correction == 'none' or not b.drift_listed}
    now = [(whole[b.index], whole_call(b)) for b in bags if not b.segments]
    for i in early:
        now += segment_calls(split[i], {})

    def then(key: Any, res: Any) -> list[Call]:
        if key[0] != 'open':
            return []
        add_total(res.n_messages - sum(n for _, n in split[key[1]].segments))
        return [] if key[1] in early else largest_first(segment_calls(split[key[1]], res.drift_records))
    try:
        ex.started = on_started
        results = ex.run([(('open', i), open_bag, (b.paths, rig, drift_correction), {}) for i, b in split.items()]
                         + largest_first(now), then)
        by_bag: dict[int, UnitResult] = {}
        for b in bags:
            if not b.segments:
                by_bag[b.index] = results[('bag', b.index)]
                continue
            opening = results[('open', b.index)]
            parts = [r for key in sorted(k for k in results if k[0] == 'seg' and k[1] == b.index)
                     for r in results[key]]
            # read early with no drift records: right only if the opening found none either
            joined = None if (b.index in early and opening.drift_records) else \
                join_segments(b.index, opening, parts, rig is not None)
            if joined is None:
                rejoined.append(b)
            else:
                by_bag[b.index] = joined
        if rejoined:               # bags whose segments do not stand alone, read whole
            add_total(sum(results[('open', b.index)].n_messages for b in rejoined))
            again = ex.run([whole_call(b) for b in sorted(rejoined, key=lambda b: -sum(s for _, s in b.segments))])
            for b in rejoined:
                by_bag[b.index] = again[('bag', b.index)]
    finally:
        ex.close()
    bar.update(sum(done.values()), force=True)
    bar.close()
    out = merge([replace(by_bag[b.index], index=b.index) for b in bags], issues)
    out.progress_total, out.progress_done = bar.total, sum(done.values())
    out.units = n_units
    out.rejoined = [b.paths[0] for b in rejoined]
    return out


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
