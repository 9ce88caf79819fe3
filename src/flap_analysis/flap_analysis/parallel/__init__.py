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

The package: ``plan`` (units and sizes), ``units`` (the work and the join), ``executors``
(serial, local pool, Dask); ``read_campaign`` here ties them together.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, Union

from flap_common.rig import Rig

from ..bagreader import BagIssue, expand_inputs
from ..progress import Progress
from .executors import SCHEDULER_CONNECT_TIMEOUT_S, _Dask, _Pool, _Serial, _keep_freed_memory
from .plan import _Bag, _plan_bag, _size, default_jobs, units_of
from .units import (STREAMS, BagOpening, Call, CampaignReading, Edges, UnitResult, join_segments,
                    merge, open_bag, reduce_segments, reduce_unit)

__all__ = ['BagOpening', 'CampaignReading', 'Edges', 'SCHEDULER_CONNECT_TIMEOUT_S', 'STREAMS', 'UnitResult',
           'default_jobs', 'join_segments', 'merge', 'open_bag', 'read_campaign', 'reduce_segments',
           'reduce_unit', 'units_of']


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


