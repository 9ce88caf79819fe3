"""Read contract bags with rosbags and stream them, trial by trial, through a TrialAssembler.

Inputs: rosbag2 directories (metadata.yaml, possibly split into several files), bare .mcap/.db3
files, directories holding several of those, or several such arguments; all are merged in log-time
order. /ft/wrench is decoded in bulk (cdr.py); the other contract topics through the typestore
(msgdefs.py). Problems (missing topic, unknown type, corrupt or truncated file) are collected in
``issues`` with the bag named, and reading goes on with whatever is usable.
"""
from __future__ import annotations

import heapq
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator, Optional, Sequence, Union

import numpy as np
from rosbags.rosbag2 import Reader

from flap_common import topics
from flap_common.rig import Rig
from flap_common.timeutil import stamp_to_ns

from .assembler import TrialAssembler, TrialWindow
from flap_bag.contract import CONTRACT_TYPES
from flap_bag import rosbags_adapter
from flap_bag.mcapfast import eligible_chunks, first_message, read_chunk
from flap_bag.salvage import salvage_copy
from flap_bag.msgdefs import MessageTypeError, build_typestore
from .progress import Progress
from .trialspec import event_spec
from .wrench_input import block_stamps, decode_records

REQUIRED_TOPICS = (topics.FT_WRENCH, topics.MOTOR_WINGBEAT, topics.TUNNEL_STATE, topics.SWEEP_EVENTS)
BAG_SUFFIXES = ('.mcap', '.db3')
CUT_NS = 250_000_000         # fast path: longest run of samples fed without the other topics
# How far one topic's stamps may lead another's in a bag's log order: a recorder that was stalled
# (SIGSTOP, CPU starvation) writes each topic's backlog in whatever order DDS hands it over, e.g.
# 5 s of samples before the wingbeats of the same 5 s. The lossless block path keeps 30 s of
# history (flap_common.ros.qos.BLOCK_HISTORY_S); twice that covers any stall a bag survives whole.
STREAM_SKEW_S = 60.0


@dataclass
class BagIssue:
    source: str
    message: str

    def __str__(self) -> str:
        return f'{self.source}: {self.message}'


def expand_inputs(paths: Sequence[Union[str, Path]], issues: list) -> list[Path]:
    """Bag paths from the command line: bag dirs, bag files, and directories of them."""
    out: list[Path] = []
    for arg in paths:
        p = Path(arg)
        if not p.exists():
            issues.append(BagIssue(str(p), 'no such file or directory'))
        elif p.is_file():
            if p.suffix in BAG_SUFFIXES:
                out.append(p)
            else:
                issues.append(BagIssue(str(p), f'not a bag: expected a rosbag2 directory or a '
                                               f'{"/".join(BAG_SUFFIXES)} file'))
        elif (p / 'metadata.yaml').exists():
            out.append(p)
            writing = p / '.writing'
            if writing.is_dir() and (any(writing.rglob('*.mcap')) or any(writing.rglob('*.db3'))):
                issues.append(BagIssue(str(p), 'holds an unfinished segment in .writing/ (recorder still '
                                               'running, or killed: recover the bag first); not read'))
        else:
            found = sorted(x for x in p.iterdir()
                           if (x.is_file() and x.suffix in BAG_SUFFIXES)
                           or (x.is_dir() and (x / 'metadata.yaml').exists()))
            if not found:
                issues.append(BagIssue(str(p), 'directory holds no bag (no metadata.yaml, no '
                                               '.mcap/.db3 files)'))
            out.extend(found)
    return out


_STORES: dict = {}


rosbags_adapter.cache_qos_parsing()     # rosbags re-parses each channel's QoS YAML per file


def _typestore(conns: list) -> tuple:
    """build_typestore, once per distinct set of definitions in a process: parsing them costs
    about 0.1 s, paid per segment file otherwise."""
    key = tuple(sorted({(c.msgtype, repr(getattr(c, 'msgdef', ''))) for c in conns}))
    if key not in _STORES:
        if len(_STORES) > 16:
            _STORES.clear()
        _STORES[key] = build_typestore(conns)
    return _STORES[key]


@dataclass
class _Bag:
    path: Path
    reader: Reader
    conns: list = field(default_factory=list)      # contract connections with the right type
    count: int = 0


class ContractReader:
    """Stream trial windows out of one or more contract bags.

    ``rig`` overrides /rig/description (``--rig``). ``windows()`` yields ``(source, TrialWindow)``
    as each window completes; memory stays bounded by the open windows (see ``max_buffered``).
    Indexed MCAP files are read a chunk at a time with /ft/wrench gathered by numpy
    (mcapfast.py); other storages, or ``fast=False``, go through rosbags message by message.
    """

    def __init__(self, paths: Sequence[Union[str, Path]], rig: Optional[Rig] = None,
                 progress: Optional[bool] = False, batch: int = 4096,
                 assembler: Optional[TrialAssembler] = None, fast: bool = True,
                 prebuffer_s: float = 30.0, on_progress: Optional[Callable[[int], None]] = None,
                 label: Optional[str] = None, check_frame: bool = True) -> None:
        self.issues: list[BagIssue] = []
        self.label = label               # one segment of a bag: name sources after the bag, not the file
        self.check_frame = check_frame   # warn when /ft/wrench is not in ft_sensor (reads a message)
        self.n_open_issues = 0           # issues found when opening (the rest come from streaming)
        self.open_at_end = 0             # windows still open when the input ended (before the flush)
        self.rig_override = rig
        self.progress = progress
        self.batch = int(batch)
        self.fast = fast                 # chunk-wise numpy path for indexed MCAP (mcapfast.py)
        self.on_progress = on_progress   # called with the messages read so far (parallel runs)
        # A bag holds everything: wait for the F/T stream however far it lags the events
        # (grace off), keep ``prebuffer_s`` of samples for a START logged late, and wait for
        # wingbeats however far the samples lead them (STREAM_SKEW_S).
        self.assembler = assembler or TrialAssembler(rig=rig, prebuffer_s=prebuffer_s, grace_s=None,
                                                     wrench_grace_s=STREAM_SKEW_S)
        self.paths = expand_inputs(paths, self.issues)
        self.counts: dict[str, int] = {t: 0 for t in CONTRACT_TYPES}
        self.max_buffered = 0            # most samples held at once (assembler + pending batch)
        self.rig_sources: list[str] = []
        self.bags_read: list[str] = []
        self._tmp: Optional[tempfile.TemporaryDirectory] = None
        self._bad_chunks: list[tuple] = []   # (source, segment, byte, start log ns, end log ns, why)
        self._trial_log: list[tuple] = []    # (source, log ns, event, trial_id) of /sweep/events

    # ----- opening ------------------------------------------------------------------------
    def _open_one(self, path: Path) -> list[_Bag]:
        """Open one input; a truncated .mcap is salvaged, a broken bag dir is read file by file."""
        try:
            reader = Reader(path)
            reader.open()
            return [_Bag(path, reader)]
        except Exception as exc:  # rosbags raises several types for a bad file
            error = f'{type(exc).__name__}: {exc}'
        if path.is_dir():
            files = sorted(x for x in path.iterdir() if x.is_file() and x.suffix in BAG_SUFFIXES)
            if files:
                self.issues.append(BagIssue(str(path), f'cannot open the bag as a whole ({error}); '
                                                       'reading its storage files one by one'))
                return [b for f in files for b in self._open_one(f)]
        elif path.suffix == '.mcap':
            try:
                if self._tmp is None:
                    self._tmp = tempfile.TemporaryDirectory(prefix='flap-analyze-')
                fixed = Path(self._tmp.name) / f'{len(os.listdir(self._tmp.name))}-{path.name}'
                dropped = salvage_copy(path, fixed)
                reader = Reader(fixed)
                reader.open()
                self.issues.append(BagIssue(str(path), f'truncated or corrupt MCAP ({error}): read the '
                                                       f'complete records, {dropped} bytes at the end '
                                                       'dropped'))
                return [_Bag(path, reader)]
            except Exception as exc2:
                error += f'; salvage failed: {exc2}'
        self.issues.append(BagIssue(str(path), f'cannot open the bag ({error}); truncated or corrupt? '
                                               'skipped'))
        return []

    def _name(self, bag: _Bag) -> str:
        return self.label if self.label is not None else str(bag.path)

    def open(self) -> list[_Bag]:
        """Open every bag and check it against the contract (topics, types, frame): the opened
        bags, their problems in ``issues``. ``read()`` calls it; the parallel planner too."""
        bags: list[_Bag] = []
        for path in self.paths:
            bags.extend(self._open_one(path))
        conns = [c for b in bags for c in b.reader.connections]
        try:
            self.store, self.type_origin = _typestore(conns)
        except MessageTypeError as exc:
            self.issues.append(BagIssue('typestore', str(exc)))
            self.store, self.type_origin = build_typestore(())
        for bag in bags:
            present = {c.topic for c in bag.reader.connections}
            for topic in REQUIRED_TOPICS:
                if topic not in present:
                    self.issues.append(BagIssue(str(bag.path), f'missing contract topic {topic}'))
            for c in bag.reader.connections:
                want = CONTRACT_TYPES.get(c.topic)
                if want is None:
                    continue
                if c.msgtype != want:
                    self.issues.append(BagIssue(str(bag.path), f'topic {c.topic} has type '
                                                               f'{c.msgtype}, the contract says {want}: '
                                                               'topic ignored'))
                    continue
                if c.msgtype not in self.store.fielddefs:
                    self.issues.append(BagIssue(str(bag.path), f'unknown message type {c.msgtype} on '
                                                               f'{c.topic}: no definition in the bag '
                                                               'nor in flap_msgs/msg; topic ignored'))
                    continue
                bag.conns.append(c)
                bag.count += c.msgcount
            if self.check_frame:
                self._check_frame(bag)
        return bags

    def _check_frame(self, bag: _Bag) -> None:
        """Warn once per bag when /ft/wrench is not in the contract's ft_sensor frame."""
        wrench = [c for c in bag.conns if c.topic == topics.FT_WRENCH]
        if not wrench:
            return
        try:
            raw = self._first_fast(bag, wrench) if self.fast else None
            if raw is None:
                _, _, raw = next(iter(bag.reader.messages(connections=wrench)))
            frame = self.store.deserialize_cdr(raw, CONTRACT_TYPES[topics.FT_WRENCH]).header.frame_id
        except Exception:
            return                      # read problems are reported when streaming
        if frame != topics.FT_FRAME:
            self.issues.append(BagIssue(str(bag.path), f'{topics.FT_WRENCH} is in frame {frame!r}, the '
                                                       f'contract says {topics.FT_FRAME!r}: the moments and '
                                                       'wind axes assume ft_sensor (check the DAQ setup)'))

    def _first_fast(self, bag: _Bag, conns: list) -> Optional[bytes]:
        """The first message of ``conns`` through the chunk index (indexed MCAP), else None."""
        plan = self._fast_plan(bag)
        if not plan:
            return None
        storage, chunks, _, _ = plan[0]
        wanted = {(c.topic, c.msgtype) for c in conns}
        ids = {c.id for c in rosbags_adapter.storage_connections(storage) if (c.topic, c.msgtype) in wanted}
        return first_message(storage, chunks, ids)

    def _stream(self, k: int, bag: _Bag) -> Iterator[tuple]:
        """Items ``(sort_ns, k, seq, source, kind, payload)`` of one bag in log-time order.

        kind 'msg': payload (topic, raw CDR); kind 'wrench': payload (t_ns, w) already decoded.
        """
        source = self._name(bag)
        try:
            plan = self._fast_plan(bag) if self.fast else None
            if plan is not None:
                yield from self._stream_fast(k, bag, plan)
                return
            n = 0
            try:
                for conn, log_ns, raw in bag.reader.messages(connections=bag.conns):
                    n += 1
                    yield log_ns, k, n, source, 'msg', (conn.topic, raw)
            except Exception as exc:
                self.issues.append(BagIssue(source, f'read error after {n} messages '
                                                    f'({type(exc).__name__}: {exc}); truncated or '
                                                    'corrupt file? the rest of it is skipped'))
        finally:
            try:
                bag.reader.close()
            except Exception:
                pass

    def _fast_plan(self, bag: _Bag) -> Optional[list]:
        """[(storage, chunks, wrench channel ids, {channel id: topic})] when every storage of the
        bag is an indexed MCAP; None otherwise (then rosbags' per-message path is used)."""
        storages = rosbags_adapter.reader_storages(bag.reader)
        wanted = {(c.topic, c.msgtype) for c in bag.conns}
        plan = []
        for st in storages:
            chunks = eligible_chunks(st)
            if chunks is None:
                return None
            ids = {c.id: c.topic for c in rosbags_adapter.storage_connections(st) if (c.topic, c.msgtype) in wanted}
            wrench = {cid for cid, topic in ids.items() if topic == topics.FT_WRENCH}
            plan.append((st, chunks, wrench, {cid: t for cid, t in ids.items() if cid not in wrench}))
        return plan

    def _stream_fast(self, k: int, bag: _Bag, plan: list) -> Iterator[tuple]:
        source = self._name(bag)
        seq = 0
        for storage, chunks, wrench_ids, other_ids in plan:
            for chunk in chunks:
                try:
                    items = read_chunk(storage, chunk, wrench_ids, set(other_ids))
                except Exception as exc:    # a bad CRC, an impossible offset: named with its trials at the end
                    segment = Path(rosbags_adapter.storage_path(storage) or str(bag.path)).name
                    self._bad_chunks.append((source, segment, int(chunk.chunk_start_offset),
                                             int(chunk.message_start_time), int(chunk.message_end_time),
                                             f'{type(exc).__name__}: {exc}'))
                    continue
                # Samples are fed in slices cut at every event and at least every CUT_NS of log
                # time, so the streams never drift further apart than that (the assembler's
                # pre-buffer and grace period tolerate far more).
                logs = items.wrench_log_ns
                lo, last_cut = 0, None
                for log_ns, cid, raw in items.others:
                    topic = other_ids[cid]
                    if topic == topics.SWEEP_EVENTS or last_cut is None or log_ns - last_cut >= CUT_NS:
                        hi = int(np.searchsorted(logs, log_ns, 'right'))
                        if hi > lo:
                            seq += 1
                            yield int(logs[lo]), k, seq, source, 'wrench', (items.wrench_t_ns[lo:hi],
                                                                             items.wrench[lo:hi])
                            lo = hi
                        last_cut = log_ns
                    seq += 1
                    yield int(log_ns), k, seq, source, 'msg', (topic, raw)
                if logs.size > lo:
                    seq += 1
                    yield int(logs[lo]), k, seq, source, 'wrench', (items.wrench_t_ns[lo:], items.wrench[lo:])

    # ----- streaming ----------------------------------------------------------------------
    def windows(self) -> Iterator[tuple[str, TrialWindow]]:
        bags = self.open()
        self.n_open_issues = len(self.issues)
        self.bags_read = [self._name(b) for b in bags]
        total = sum(b.count for b in bags)
        bar = Progress(total, 'flap-analyze', enabled=self.progress or None)
        asm = self.assembler
        pending: list[bytes] = []
        source_of: dict[tuple[str, str], str] = {}
        done = 0
        shown = shown_cb = 0

        def flush_wrench() -> None:
            if not pending:
                return
            t, w, errors = decode_records(pending)
            if errors:
                self.issues.append(BagIssue(current_source, f'{topics.FT_WRENCH}: {len(errors)} corrupt '
                                                            'records skipped'))
            self.max_buffered = max(self.max_buffered, asm.buffered_samples() + len(pending))
            pending.clear()
            asm.add_wrench(t, w, owned=True)
            self.max_buffered = max(self.max_buffered, asm.buffered_samples())

        current_source = ''
        merged = heapq.merge(*(self._stream(k, b) for k, b in enumerate(bags)))
        for log_ns, _, _, source, kind, payload in merged:
            current_source = source
            if done - shown >= 4096:
                bar.update(done)
                if self.on_progress is not None and done - shown_cb >= 262144:
                    self.on_progress(done)
                    shown_cb = done
                shown = done
            if kind == 'wrench':
                flush_wrench()
                t, w = payload
                done += t.size
                self.counts[topics.FT_WRENCH] += t.size
                self.max_buffered = max(self.max_buffered, asm.buffered_samples() + t.size)
                asm.add_wrench(t, w, owned=True)
                yield from self._pop(asm, source_of)
                continue
            topic, raw = payload
            done += 1
            self.counts[topic] += 1
            if topic == topics.FT_WRENCH:
                pending.append(raw)
                if len(pending) >= self.batch:
                    flush_wrench()
                    yield from self._pop(asm, source_of)
                continue
            try:
                msg = self.store.deserialize_cdr(raw, CONTRACT_TYPES[topic])
            except Exception as exc:
                self.issues.append(BagIssue(source, f'{topic}: a message at log time {log_ns} ns '
                                                    f'cannot be decoded ({exc}): skipped'))
                continue
            if topic == topics.MOTOR_WINGBEAT:
                asm.add_wingbeat(stamp_to_ns(msg.header.stamp), int(msg.index))
            elif topic == topics.TUNNEL_STATE:
                asm.add_tunnel(stamp_to_ns(msg.header.stamp), msg.wind_speed_mps, msg.air_density_kgpm3,
                               getattr(msg, 'wind_speed_source', ''))
            elif topic == topics.SWEEP_EVENTS:
                flush_wrench()
                try:
                    asm.add_event(stamp_to_ns(msg.header.stamp), int(msg.event), msg.sweep_id, event_spec(msg))
                except ValueError as exc:
                    self.issues.append(BagIssue(source, f'{topic}: {exc}'))
                    continue
                source_of.setdefault((msg.sweep_id, msg.spec.trial_id), source)
                self._trial_log.append((source, log_ns, int(msg.event), msg.spec.trial_id))
                yield from self._pop(asm, source_of)
            elif topic == topics.FT_ANALOG:
                add_analog(asm, msg)
            elif topic == topics.RIG_DESCRIPTION:
                if self.rig_override is None:
                    try:
                        asm.set_rig(Rig.from_msg(msg))
                        if source not in self.rig_sources:
                            self.rig_sources.append(source)
                    except ValueError as exc:
                        self.issues.append(BagIssue(source, f'{topic}: {exc}; keeping the previous rig'))
        flush_wrench()
        self._report_bad_chunks()
        self.open_at_end = asm.open_windows()
        bar.update(done, force=True)
        bar.close()
        if self.on_progress is not None:
            self.on_progress(done)
        yield from self._pop(asm, source_of)
        for win in asm.flush():
            yield source_of.pop((win.sweep_id, win.spec.trial_id), ','.join(self.bags_read)), win
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def _report_bad_chunks(self) -> None:
        """One issue per corrupt chunk, naming its segment file and the trials whose windows (by
        the log times of their START/END events) it overlaps: those results are missing or short."""
        for source, segment, byte, lo, hi, why in self._bad_chunks:
            spans: dict[str, list] = {}
            for src, log_ns, event, trial_id in self._trial_log:
                if src != source:
                    continue
                span = spans.setdefault(trial_id, [None, None])
                if event == 0:
                    span[0] = log_ns
                elif span[1] is None:
                    span[1] = log_ns
            hit = [tid for tid, (a, b) in spans.items()
                   if (a is None or a <= hi) and (b is None or b >= lo) and not (a is None and b is None)]
            if hit:
                trials = ', '.join(hit)
            else:       # the chunk held whole trials, their events too: name what brackets it
                before = [tid for src, t, _, tid in self._trial_log if src == source and t < lo]
                after = [tid for src, t, _, tid in self._trial_log if src == source and t > hi]
                trials = (f'unknown, their events were in the chunk: those after '
                          f'{before[-1] if before else "the start of the bag"} and before '
                          f'{after[0] if after else "the end of the bag"}')
            self.issues.append(BagIssue(source, f'segment {segment}: corrupt chunk at byte {byte} (log time '
                                                f'{lo}..{hi} ns; {why}): its messages are skipped; '
                                                f'trial(s) affected: {trials}'))

    def _pop(self, asm: TrialAssembler, source_of: dict) -> Iterator[tuple[str, TrialWindow]]:
        for win in asm.pop_complete():
            yield source_of.pop((win.sweep_id, win.spec.trial_id), '?'), win


def add_analog(asm: TrialAssembler, msg) -> None:
    """The trigger channel of a flap_msgs/AnalogBlock, at its samples' stamps."""
    names = [c.partition(':')[0] for c in msg.channels]
    if 'trigger' not in names or not len(msg.volts):
        return
    v = np.asarray(msg.volts, dtype=np.float64).reshape(-1, len(names))
    t = block_stamps(stamp_to_ns(msg.header.stamp), v.shape[0], msg.sample_rate_hz)
    asm.add_trigger(t, v[:, names.index('trigger')])


def iter_windows(paths: Iterable[Union[str, Path]], rig: Optional[Rig] = None,
                 progress: bool = False) -> Iterator[tuple[str, TrialWindow]]:
    """Convenience: ``ContractReader(paths, rig, progress).windows()``."""
    return ContractReader(list(paths), rig=rig, progress=progress).windows()


