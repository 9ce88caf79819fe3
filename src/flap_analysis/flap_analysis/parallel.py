"""Reduce a campaign's bags in parallel: local worker processes or a Dask distributed cluster.

The unit of work is one input bag (a night: a rosbag2 directory with all its segments; bare
.mcap/.db3 files of one directory are one unit, merged in time order as split files of one
recording). A worker streams its bag through its own ContractReader and TrialAssembler and
returns the reduced TrialRows, never the samples, so memory is bounded per worker by what one
bag's reader holds (a chunk and the open windows). The parent merges the units into one
campaign: rows in order of their window's START (ties: input order), so a trial recorded again
on a later night replaces the earlier one (``Campaign.add``). Every unit is reduced by the same
function whichever executor runs it, and the merge does not depend on which finished first, so
``--jobs 1``, ``--jobs N`` and a cluster give bit-identical results.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

from flap_common.rig import Rig

from .bagreader import BagIssue, ContractReader, expand_inputs
from .drift_correction import DriftCorrector
from .progress import Progress
from .records import TrialRow
from .reduction import reduce_trial


@dataclass
class UnitResult:
    """What one worker sends back for one bag."""

    index: int
    rows: list[TrialRow]
    issues: list[BagIssue]
    counts: dict[str, int]
    max_buffered: int
    rig_sources: list[str]
    bags_read: list[str]
    rig: Optional[Rig]                 # the rig in force at the end of the bag, if the bag set one
    aborted: list[tuple[str, str]]
    notes: list[str]
    n_messages: int = 0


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


_QUEUE = None          # a worker's progress queue (set by the pool initializer)


def _init_worker(q) -> None:
    global _QUEUE
    _QUEUE = q


def reduce_unit(index: int, paths: Sequence[str], rig: Optional[Rig] = None, prebuffer_s: float = 30.0,
                report: Optional[Callable[[int, int], None]] = None,
                drift_correction: str = 'plan') -> UnitResult:
    """Read one bag and reduce its windows (runs in a worker; ``report(index, done)`` counts)."""
    if report is None and _QUEUE is not None:
        q = _QUEUE
        report = lambda i, done: q.put((i, done))  # noqa: E731
    cb = (lambda done: report(index, done)) if report is not None else None
    reader = ContractReader(list(paths), rig=rig, progress=False, prebuffer_s=prebuffer_s, on_progress=cb)
    drift = DriftCorrector.from_bags(list(paths), drift_correction)   # the night's own offsets
    rows = []
    for source, win in reader.windows():
        win, corrected = drift.apply(win)
        rows.append(replace(reduce_trial(win), source=source, drift_corrected=corrected))
    own_rig = reader.assembler.rig if (reader.rig_sources and rig is None) else None
    return UnitResult(index, rows, reader.issues, reader.counts, reader.max_buffered, reader.rig_sources,
                      reader.bags_read, own_rig, reader.assembler.aborted,
                      reader.assembler.notes + drift.notes, sum(reader.counts.values()))


def _unit_size(paths: Sequence[str]) -> int:
    """Messages in a unit from the bags' index/metadata (a bag that cannot be opened counts 0:
    its worker reports the problem)."""
    from rosbags.rosbag2 import Reader
    total = 0
    for path in paths:
        try:
            with Reader(Path(path)) as r:
                total += int(r.message_count)
        except Exception:  # noqa: BLE001 - only a progress estimate
            pass
    return total


def units_of(paths: Sequence[Path]) -> list[list[str]]:
    """Units of work: each bag directory alone; bare files of one directory together."""
    units: list[list[str]] = []
    last_dir = None
    for p in paths:
        if p.is_file() and last_dir == p.parent and units:
            units[-1].append(str(p.resolve()))
        else:
            units.append([str(p.resolve())])
        last_dir = p.parent if p.is_file() else None
    return units


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def read_campaign(paths: Sequence[Union[str, Path]], rig: Optional[Rig] = None, jobs: int = 1,
                  scheduler: Optional[str] = None, progress: Optional[bool] = False,
                  prebuffer_s: float = 30.0, drift_correction: str = 'plan') -> CampaignReading:
    """Reduce every bag of ``paths`` with ``jobs`` local processes, or on the Dask cluster at
    ``scheduler`` (``tcp://host:port``), and merge them into one campaign's rows."""
    if jobs < 1:
        raise ValueError(f'jobs must be >= 1, got {jobs}')
    issues: list[BagIssue] = []
    units = units_of(expand_inputs(paths, issues))
    sizes = [_unit_size(u) for u in units]
    bar = Progress(sum(sizes), 'flap-analyze', enabled=progress or None)
    done = [0] * len(units)

    def count(i: int, n: int) -> None:
        done[i] = n
        bar.update(sum(done))

    if scheduler:
        results = _run_dask(units, rig, prebuffer_s, scheduler, count, drift_correction)
    elif jobs == 1 or len(units) <= 1:
        results = [reduce_unit(i, u, rig, prebuffer_s, count, drift_correction)
                   for i, u in enumerate(units)]
    else:
        results = _run_local(units, rig, prebuffer_s, jobs, count, drift_correction)
    bar.update(sum(done), force=True)
    bar.close()
    out = merge(results, issues)
    out.progress_total, out.progress_done = sum(sizes), sum(done)
    return out


def _run_local(units: list[list[str]], rig: Optional[Rig], prebuffer_s: float, jobs: int,
               count: Callable[[int, int], None], drift_correction: str = 'plan') -> list[UnitResult]:
    # fork: workers start at once with the modules loaded, and are this process's own children
    # (their CPU shows in its rusage); spawn where there is no fork
    ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
    q = ctx.Queue()
    with ProcessPoolExecutor(max_workers=min(jobs, len(units)), mp_context=ctx,
                             initializer=_init_worker, initargs=(q,)) as pool:
        futures = [pool.submit(reduce_unit, i, u, rig, prebuffer_s, None, drift_correction)
                   for i, u in enumerate(units)]
        pending = set(futures)
        while pending:
            try:
                i, n = q.get(timeout=0.2)
                count(i, n)
            except queue_mod.Empty:
                pass
            pending = {f for f in pending if not f.done()}
        results = [f.result() for f in futures]
    while True:                         # progress messages still in the queue
        try:
            count(*q.get_nowait())
        except queue_mod.Empty:
            break
    q.close()
    return results


def _run_dask(units: list[list[str]], rig: Optional[Rig], prebuffer_s: float, scheduler: str,
              count: Callable[[int, int], None], drift_correction: str = 'plan') -> list[UnitResult]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:     # pragma: no cover - distributed is pinned in requirements.txt
        raise RuntimeError('--scheduler needs dask.distributed (pip install -r requirements.txt)') from exc
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise RuntimeError(f'cannot reach the Dask scheduler {scheduler}: {exc} (is the cluster up, '
                           'and is the address tcp://HOST:PORT?)') from exc
    with client:
        futures = [client.submit(reduce_unit, i, u, rig, prebuffer_s, None, drift_correction, pure=False,
                                 key=f'flap-unit-{i}-{os.getpid()}')
                   for i, u in enumerate(units)]
        by_key = {f.key: k for k, f in enumerate(futures)}
        results: list[Optional[UnitResult]] = [None] * len(units)
        for fut in as_completed(futures):
            res = fut.result()
            k = by_key[fut.key]
            results[k] = res
            count(k, res.n_messages)
        return [r for r in results if r is not None]


def merge(results: Sequence[UnitResult], issues: Optional[list[BagIssue]] = None) -> CampaignReading:
    """One campaign from the units: rows by window START (ties in input order), the rest in
    input order; the rig is the last one a bag set (by the bag's first trial)."""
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
        out.notes += res.notes
        out.n_messages += res.n_messages
        tagged += [(row.start_ns, res.index, k, row) for k, row in enumerate(res.rows)]
    tagged.sort(key=lambda x: x[:3])
    out.rows = [x[3] for x in tagged]
    rigged = [r for r in results if r.rig is not None]
    if rigged:
        first = {r.index: min((row.start_ns for row in r.rows), default=0) for r in rigged}
        out.rig = max(rigged, key=lambda r: (first[r.index], r.index)).rig
    return out
