"""Planning: which bags are split into segment units, how large each unit is, how many jobs."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from flap_common import topics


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


