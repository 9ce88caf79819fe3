"""A rosbag2 bag written as a series of self-contained segment files (pure core of the recorder).

Bag layout (one directory per recording, a standard rosbag2 "split" bag)::

    BAG/
      metadata.yaml        rosbag2 v9 metadata; lists only *closed* segments; rewritten
                           atomically (tmp + rename) each time a segment closes
      BAG_0.mcap           closed segments: complete, indexed MCAP files (or .db3)
      BAG_1.mcap
      .writing/BAG_2/      the segment being written (BAG_2.mcap inside); moved up when closed
      journal...           (other tools may keep side files here; the recorder ignores them)

Segments roll
- after each trial END or ABORT on /sweep/events, once the sample stream (/ft/wrench) has
  delivered a sample stamped ``roll_delay_s`` past the END stamp (samples can lag the
  events by seconds under load; ``roll_timeout_s`` after END at the latest) and, for a
  flapping trial, /motor/wingbeat has delivered the n + 1 wingbeat stamps inside the window
  (a stalled recorder may get them seconds after the samples, by the reliable repair), so
  every completed trial, with all its samples and wingbeats, is in a closed, complete file, and
- outside trial windows, when a segment is older than ``segment_max_s``.
A trial window is never split. Every new segment starts with the last message of each
latched topic (/rig/description, /ft/tare_offsets, /sweep/status) re-recorded with the
segment's start time as bag timestamp, so every segment is analysable alone.

Durable before done: with ``fsync`` (the default) a closed segment is fsync'ed, renamed into
the bag, the bag directory fsync'ed, then metadata.yaml written the same way, and only then is
a trial of that segment confirmed: a confirmed trial survives a power cut. The segment index
comes from the files on disk as well as from metadata.yaml: a finished segment the metadata
does not list (a kill between its rename and the metadata write) is listed again, never
overwritten. custom_data (``flap.whole_trials``, ``flap.recovered``, ...) is read back when a
bag is resumed and carried on. Every MCAP chunk carries its CRC32 (``flap_bag.chunkcrc``).

Crash safety: every ``flush_period_s`` the open segment's pending MCAP chunk is written out
and flushed (SQLite: committed). After a kill -9 the closed segments and metadata.yaml are
intact; ``recover(BAG)`` (run automatically when a recorder starts on an existing bag, or
``python -m flap_bag.segments recover BAG``) turns the torn segment into a complete
file holding everything up to the last flush, i.e. at most ``flush_period_s`` is lost.

Whole trials: a trial whose START and END events are in one segment, with /ft/wrench samples
from START to END and no gap above ``max_gap_periods`` sample periods, and (flapping, with
/motor/wingbeat recorded) the n_wingbeats + 1 wingbeat stamps the analysis averages between, is
*whole* (the samples that arrived before a late START event count too). When its
segment closes, ``on_trial_closed(TrialClosed)`` is called (the recorder republishes the END
event on /recorder/trials, latched, so the sweep completes the trial only then) and
metadata.yaml lists it in custom_data ``flap.whole_trials``. A trial that started before the
recorder did (a restart) or lost samples is never confirmed: the sweep redoes it.

A write that fails (ENOSPC: the disk is full; any OSError) stops the recording cleanly: the
open segment is left in .writing/ for recovery, nothing more is written or confirmed, the closed
segments and metadata.yaml stay as they were (every confirmed trial readable), ``failed``
holds the error and ``on_write_error(exc)`` is called once.

Bag timestamps are receive times (as ``ros2 bag record``), made non-decreasing; message
header stamps are untouched.
"""
from __future__ import annotations

import shutil
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence

from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys.store import Typestore

from flap_common.codes import TrialEventCode
from flap_common.timeutil import NS, stamp_to_ns
from flap_common.topics import FT_WRENCH, MOTOR_WINGBEAT, SWEEP_EVENTS
from flap_common.window import count_in_window, stopped_wingbeats, wingbeats_needed
from flap_bag import chunkcrc, rosbags_adapter
from flap_bag import metadata as bag_metadata
from flap_bag.durable import replace_durably
from flap_bag.metadata import FileInfo, TopicCount
from flap_bag.recovery import recover_segment, segment_info

WRITING = '.writing'
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
EXTENSIONS = {'mcap': '.mcap', 'sqlite3': '.db3'}
TRIAL_START, TRIAL_END, TRIAL_ABORT = TrialEventCode.START, TrialEventCode.END, TrialEventCode.ABORT


@dataclass
class TrialClosed:
    """A trial window held whole by a closed segment; ``event`` is the END event's CDR."""
    sweep_id: str
    trial_id: str
    start_ns: int
    end_ns: int
    segment: str
    n_samples: int
    event: bytes


class TrialWatch:
    """Checks that the samples of one trial window [START, END] arrived without gaps."""

    def __init__(self, sweep_id: str, trial_id: str, start_ns: int, wingbeats_needed: int = 0) -> None:
        self.sweep_id, self.trial_id, self.start_ns = sweep_id, trial_id, int(start_ns)
        self.wingbeats_needed = int(wingbeats_needed)   # stamps inside the window (n + 1), 0: none
        self._beats: list[int] = []
        self.end_ns: Optional[int] = None
        self.event = b''
        self.first: Optional[int] = None     # first sample stamp >= START - ...
        self.last: Optional[int] = None
        self.before: Optional[int] = None    # latest sample stamp before START
        self.n = 0
        self.max_gap = 0

    @property
    def complete(self) -> bool:
        """END seen and a sample at or past it: nothing more to watch."""
        return self.end_ns is not None and self.last is not None and self.last >= self.end_ns

    def sample(self, stamp_ns: int) -> None:
        if stamp_ns < self.start_ns:
            self.before = stamp_ns
            return
        if self.complete:
            return                            # the window's samples are all in
        prev = self.last if self.last is not None else self.before
        if prev is not None and stamp_ns > prev:
            self.max_gap = max(self.max_gap, stamp_ns - prev)
        if self.first is None:
            self.first = stamp_ns
        self.last = max(stamp_ns, self.last or stamp_ns)
        self.n += 1

    def wingbeat(self, stamp_ns: int) -> None:
        if stamp_ns >= self.start_ns and (self.end_ns is None or stamp_ns <= self.end_ns):
            self._beats.append(stamp_ns)

    @property
    def wingbeats_in(self) -> bool:
        """The wingbeat stamps the window needs are all in (always, if it needs none)."""
        if not self.wingbeats_needed:
            return True
        return self.end_ns is not None and count_in_window(
            self._beats, self.start_ns, self.end_ns) >= self.wingbeats_needed

    def whole(self, max_gap_periods: float) -> bool:
        """END seen, samples from START (or just before) to past END, no gap too long, and the
        window's wingbeats recorded."""
        if (self.end_ns is None or self.first is None or self.last is None or self.n < 2
                or not self.wingbeats_in):
            return False
        period = (self.last - self.first) / (self.n - 1)
        tol = max_gap_periods * period
        lead = self.first - (self.before if self.before is not None else self.start_ns)
        return self.last >= self.end_ns and self.max_gap <= tol and lead <= tol


def header_stamp_ns(cdr: bytes) -> int:
    """Stamp of a serialized message that starts with a std_msgs/Header (CDR, either endianness)."""
    order = 'little' if cdr[1] & 1 else 'big'
    return (int.from_bytes(cdr[4:8], order, signed=True) * NS
            + int.from_bytes(cdr[8:12], order))


class BagError(RuntimeError):
    """A bag that cannot be written or resumed; the message says what to do."""


@dataclass
class _Topic:
    name: str
    msgtype: str
    offered_qos: list[Qos]
    latched: bool
    type_hash: str
    msgdef: str


def recover(bag_dir: Path, typestore: Typestore) -> list[FileInfo]:
    """Recover every unfinished segment of ``bag_dir`` and rewrite its metadata.yaml.

    Returns the recovered files (empty if there was nothing to recover).
    """
    bag_dir = Path(bag_dir)
    writing = bag_dir / WRITING
    partials = sorted(p for p in writing.iterdir() if p.is_dir()) if writing.is_dir() else []
    if not partials:
        return []
    if (bag_dir / bag_metadata.METADATA).exists():
        files, topics, storage = bag_metadata.load(bag_dir)
    else:
        files, topics, storage = [], [], None
    recovered = []
    for partial in partials:
        info = recover_segment(partial, bag_dir, typestore)
        if info is not None:
            recovered.append(info)
            storage = storage or ('sqlite3' if info.path.endswith('.db3') else 'mcap')
    if recovered or files:
        custom = bag_metadata.custom_data(bag_dir)
        earlier = [p for p in custom.get('flap.recovered', '').split(',') if p]
        listed = {f.path for f in files}
        data = bag_metadata.render(files + [f for f in recovered if f.path not in listed],
                                   storage or 'mcap',
                                   {**custom, 'flap.recovered': ','.join(
                                       earlier + [f.path for f in recovered if f.path not in earlier])},
                                   base_topics=topics)
        bag_metadata.write_atomic(bag_dir, data)
    shutil.rmtree(writing, ignore_errors=True)
    return recovered


def segment_files(bag_dir: Path, name: str, ext: str) -> dict[int, Path]:
    """The finished segment files ``<name>_<i><ext>`` in ``bag_dir``, by index."""
    out = {}
    for p in Path(bag_dir).glob(f'{name}_*{ext}'):
        stem = p.name[len(name) + 1:-len(ext)]
        if p.is_file() and stem.isdigit():
            out[int(stem)] = p
    return out


class SegmentedBag:
    """Writes raw CDR messages into a rolling series of segment files of one rosbag2 bag.

    Call ``register`` for every topic, ``open``, then ``write`` per message and ``tick``
    periodically (a few Hz) so flushes and rolls happen even when no message arrives;
    ``close`` at the end. Not thread-safe: call it from one thread.
    """

    def __init__(self, bag_dir: Path, typestore: Typestore, *, storage: str = 'mcap',
                 segment_max_s: float = 60.0, flush_period_s: float = 1.0,
                 roll_delay_s: float = 0.2, roll_timeout_s: float = 10.0,
                 sample_topic: str = FT_WRENCH, fsync: bool = True,
                 wingbeat_topic: str = MOTOR_WINGBEAT,
                 clock_ns: Callable[[], int] = time.time_ns, max_gap_periods: float = 5.0,
                 on_trial_closed: Optional[Callable[[TrialClosed], None]] = None,
                 custom_data: Optional[Mapping[str, str]] = None,
                 on_write_error: Optional[Callable[[OSError], None]] = None) -> None:
        if storage not in STORAGES:
            raise BagError(f'storage {storage!r} unknown: use one of {sorted(STORAGES)}')
        for name, value in (('segment_max_s', segment_max_s), ('flush_period_s', flush_period_s)):
            if not value > 0:
                raise BagError(f'{name} must be > 0 s, got {value}')
        self.bag_dir = Path(bag_dir)
        self.name = self.bag_dir.name
        self.typestore = typestore
        self.storage = storage
        self.segment_max_ns = int(segment_max_s * 1e9)
        self.flush_period_ns = int(flush_period_s * 1e9)
        self.roll_delay_ns = int(roll_delay_s * 1e9)
        self.roll_timeout_ns = int(max(roll_timeout_s, roll_delay_s) * 1e9)
        self.sample_topic = sample_topic
        self.wingbeat_topic = wingbeat_topic
        self.fsync = fsync
        self.clock_ns = clock_ns
        self.topics: dict[str, _Topic] = {}
        self.closed: list[FileInfo] = []
        self.base_topics: list[TopicCount] = []
        self.recovered: list[FileInfo] = []
        self.relisted: list[FileInfo] = []            # finished segments metadata.yaml had lost
        self.unreadable: list[str] = []               # segment files kept but not listed
        self._earlier_whole = ''                      # flap.whole_trials of earlier recorder runs
        self.failed: Optional[OSError] = None         # the write error that stopped the recording
        self.dropped = 0                              # messages not written after it
        self.on_write_error = on_write_error
        self._closed_bytes = 0                        # bytes of the segments closed by this recorder
        self.counts: dict[str, int] = {}
        self.flushed_counts: dict[str, int] = {}   # counts already on disk (a kill -9 keeps them)
        self._latched_cache: dict[str, bytes] = {}
        self._writer: Optional[Writer] = None
        self._conns: dict[str, object] = {}
        self._segment_index = 0
        self._segment_open_ns = 0
        self._segment_start = 2**63 - 1
        self._segment_end = 0
        self._last_ts = 0
        self._last_flush_ns = 0
        self._in_trial = False
        self._roll_at_ns: Optional[int] = None
        self._roll_after_stamp: Optional[int] = None
        self._samples_in = False                      # a sample past END + roll_delay arrived
        self._recent: deque[bytes] = deque(maxlen=20000)   # the latest samples (~2 s at 9 kHz)
        self._recent_beats: deque[int] = deque(maxlen=64)  # the latest wingbeat stamps (~6 s at 10 Hz)
        self.max_gap_periods = max_gap_periods
        self.on_trial_closed = on_trial_closed
        self.custom_data = dict(custom_data or {})    # e.g. flap.namespace, kept in metadata.yaml
        self.whole_trials: list[TrialClosed] = []     # confirmed since this recorder started
        self._watch: Optional[TrialWatch] = None      # the open window
        self._ended: list[TrialWatch] = []            # ended windows in the open segment
        self._sampling: list[TrialWatch] = []         # ended windows still waiting for samples

    # -- set-up ---------------------------------------------------------------------------
    def register(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = (),
                 latched: bool = False) -> None:
        """Declare a topic before writing it (its type must be in the typestore)."""
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f'{topic}: message type {msgtype} is not in the typestore')
        msgdef, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
        self.topics[topic] = _Topic(topic, msgtype, list(offered_qos), latched,
                                    self.typestore.hash_rihs01(msgtype), msgdef)
        self.counts.setdefault(topic, 0)

    def set_offered_qos(self, topic: str, offered_qos: Sequence[Qos]) -> None:
        """Record the publishers' offered QoS (takes effect from the next segment if one is open)."""
        self.topics[topic].offered_qos = list(offered_qos)

    def open(self) -> None:
        """Create the bag (or resume an existing one: recover it, then append segments)."""
        if self.bag_dir.exists():
            if not self.bag_dir.is_dir():
                raise BagError(f'{self.bag_dir} exists and is not a directory: choose another bag path')
            self.recovered = recover(self.bag_dir, self.typestore)
            on_disk = segment_files(self.bag_dir, self.name, EXTENSIONS[self.storage])
            if (self.bag_dir / bag_metadata.METADATA).exists():
                files, topics, storage = bag_metadata.load(self.bag_dir)
                if storage != self.storage:
                    raise BagError(f'{self.bag_dir} holds {storage} segments; record with '
                                   f'storage:={storage} or choose a new bag path')
                self.closed, self.base_topics = files, topics
                custom = bag_metadata.custom_data(self.bag_dir)
                self._earlier_whole = custom.pop('flap.whole_trials', '')
                self.custom_data = {**custom, **self.custom_data}
            elif on_disk:
                pass              # killed before the first metadata.yaml: its segments are listed below
            elif any(self.bag_dir.iterdir()):
                raise BagError(f'{self.bag_dir} exists, is not empty and is not a bag (no '
                               'metadata.yaml): choose a new bag path')
            self._relist(on_disk)
            self._segment_index = 1 + max(
                [self._index_of(f.path) for f in self.closed] + list(on_disk), default=-1)
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self._open_segment()

    def _relist(self, on_disk: dict[int, Path]) -> None:
        """List again the finished segment files metadata.yaml does not name (never overwrite them)."""
        listed = {f.path for f in self.closed}
        for index in sorted(on_disk):
            path = on_disk[index]
            if path.name in listed:
                continue
            try:
                info = segment_info(path, self.typestore)
            except Exception as exc:    # kept on disk, never reused; the next index is past it
                self.unreadable.append(f'{path.name} ({type(exc).__name__}: {exc})')
                continue
            if info is not None:
                self.relisted.append(info)
        if self.relisted:
            self.closed = sorted(self.closed + self.relisted, key=lambda f: self._index_of(f.path))
            self._write_metadata()

    def _index_of(self, path: str) -> int:
        stem = Path(path).stem
        try:
            return int(stem.rsplit('_', 1)[1])
        except (IndexError, ValueError):
            return -1

    # -- writing --------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, t_ns: Optional[int] = None) -> None:
        """Write one serialized message received at ``t_ns`` (default: now)."""
        if self.failed is not None:
            self.dropped += 1
            return
        if self._writer is None:
            raise BagError('bag is not open')
        try:
            self._write_one(topic, data, t_ns)
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """Stop recording after a write error; keep what is on disk as it is."""
        self.failed = exc
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()           # the open segment stays in .writing/ for recovery
            except Exception:
                pass
        if self.on_write_error is not None:
            self.on_write_error(exc)

    @property
    def bytes_written(self) -> int:
        """Bytes this recorder has put into segment files (closed ones and the open one)."""
        n = self._closed_bytes
        writer = self._writer
        if writer is not None:
            storage = getattr(writer, 'storage', None)
            bio = getattr(storage, 'bio', None)
            try:
                if bio is not None:
                    n += bio.tell()
                else:
                    n += (writer.path / f'{writer.path.name}.db3').stat().st_size
            except (OSError, ValueError):
                pass
        return n

    def _write_one(self, topic: str, data: bytes, t_ns: Optional[int]) -> None:
        t_ns = self.clock_ns() if t_ns is None else t_ns
        if topic == SWEEP_EVENTS and self._ended and self._is_start(data):
            # a window opens while ended ones still wait for their samples or wingbeats (a
            # recorder that fell behind; a sweep that gave up on them and redoes the trial):
            # close their segment now, as they stand. Left open, the START would cancel their
            # roll, and a recorder whose every trial is redone would never roll again.
            self.roll()
        self._write(topic, data, t_ns)
        info = self.topics[topic]
        if info.latched:
            self._latched_cache[topic] = bytes(data)
        if topic == SWEEP_EVENTS:
            self._on_trial_event(data, t_ns)
        elif topic == self.sample_topic:
            self._recent.append(data)          # a START received late still sees these
            if self._watch is not None or self._sampling or self._roll_after_stamp is not None:
                stamp = header_stamp_ns(data)  # (outside windows: no per-sample parsing)
                if self._watch is not None:
                    self._watch.sample(stamp)
                if self._sampling:
                    for watch in self._sampling:
                        watch.sample(stamp)
                    self._sampling = [w for w in self._sampling if not w.complete]
                if self._roll_after_stamp is not None and stamp >= self._roll_after_stamp:
                    self._samples_in = True    # the trial's samples are all in
                    self._roll_when_in(t_ns)
        elif topic == self.wingbeat_topic:
            stamp = header_stamp_ns(data)
            self._recent_beats.append(stamp)   # a START received late still sees these
            if self._watch is not None or self._ended:
                for watch in ([self._watch] if self._watch is not None else []) + self._ended:
                    watch.wingbeat(stamp)
                self._roll_when_in(t_ns)
        self._tick(t_ns)

    def _replay_recent(self, watch: TrialWatch) -> None:
        """Feed ``watch`` the samples that arrived before its START event did (an event can
        lag the samples it is stamped among), back to the last one stamped before START, and
        the wingbeats that did (those stamped inside the window count)."""
        back = []
        for cdr in reversed(self._recent):
            stamp = header_stamp_ns(cdr)
            back.append(stamp)
            if stamp < watch.start_ns:
                break
        for stamp in reversed(back):
            watch.sample(stamp)
        for stamp in self._recent_beats:      # the motor's first wingbeat can beat the sweep's START
            watch.wingbeat(stamp)

    def _roll_when_in(self, t_ns: int) -> None:
        """Roll now if the ended windows have their samples and their wingbeats."""
        if self._samples_in and all(w.wingbeats_in for w in self._ended):
            self._roll_at_ns = t_ns

    def _write(self, topic: str, data: bytes, t_ns: int) -> None:
        conn = self._conns.get(topic)
        if conn is None:
            info = self.topics.get(topic)
            if info is None:
                raise BagError(f'{topic} was not registered')
            conn = self._writer.add_connection(
                topic, info.msgtype, msgdef=info.msgdef, rihs01=info.type_hash,
                offered_qos_profiles=info.offered_qos)
            self._conns[topic] = conn
        t_ns = max(t_ns, self._last_ts)
        self._last_ts = t_ns
        self._writer.write(conn, t_ns, data)
        self.counts[topic] += 1
        if t_ns < self._segment_start:
            self._segment_start = t_ns
        self._segment_end = t_ns

    def _is_start(self, data: bytes) -> bool:
        msg = self.typestore.deserialize_cdr(bytes(data), 'flap_msgs/msg/TrialEvent')
        return msg.event == TRIAL_START

    def _on_trial_event(self, data: bytes, t_ns: int) -> None:
        msg = self.typestore.deserialize_cdr(bytes(data), 'flap_msgs/msg/TrialEvent')
        stamp = stamp_to_ns(msg.header.stamp)
        watch, self._watch = self._watch, None
        if msg.event == TRIAL_START:
            flapping = msg.spec.frequency_hz > 0 and msg.spec.n_wingbeats > 0
            needed = wingbeats_needed(msg.spec.n_wingbeats) if flapping and self.wingbeat_topic in self.topics else 0
            self._watch = TrialWatch(msg.sweep_id, msg.spec.trial_id, stamp, needed)
            self._replay_recent(self._watch)
        elif (msg.event == TRIAL_END and watch is not None and watch.trial_id == msg.spec.trial_id
              and watch.sweep_id == msg.sweep_id):
            watch.end_ns, watch.event = stamp, bytes(data)
            stopped = stopped_wingbeats(getattr(msg, 'end_reason', ''), getattr(msg, 'end_wingbeats', 0))
            if stopped and watch.wingbeats_needed:     # a stopped window holds its n whole wingbeats
                watch.wingbeats_needed = wingbeats_needed(stopped)
            self._ended.append(watch)
            self._sampling.append(watch)
        elif msg.event == TRIAL_ABORT:
            self._ended = [w for w in self._ended if not (w.trial_id == msg.spec.trial_id
                                                          and w.sweep_id == msg.sweep_id)]
            self._sampling = [w for w in self._sampling if w in self._ended]
        if msg.event in (TRIAL_END, TRIAL_ABORT):
            self._in_trial = False
            if self.sample_topic in self.topics:
                self._roll_after_stamp = stamp + self.roll_delay_ns
                self._roll_at_ns = t_ns + self.roll_timeout_ns
                self._samples_in = False
            else:
                self._roll_at_ns = t_ns + self.roll_delay_ns
        else:
            self._in_trial = True
            self._roll_at_ns = self._roll_after_stamp = None

    def tick(self, now_ns: Optional[int] = None) -> None:
        """Roll or flush the open segment when due (call a few times a second)."""
        if self._writer is None:
            return
        try:
            self._tick(now_ns)
        except OSError as exc:
            self._fail(exc)

    def _tick(self, now_ns: Optional[int] = None) -> None:
        if self._writer is None:
            return
        now_ns = self.clock_ns() if now_ns is None else now_ns
        if self._roll_at_ns is not None:
            if now_ns >= self._roll_at_ns:   # a trial just ended: close its segment
                self.roll()
            elif now_ns - self._last_flush_ns >= self.flush_period_ns:
                self.flush(now_ns)
        elif not self._in_trial and now_ns - self._segment_open_ns >= self.segment_max_ns:
            self.roll()
        elif now_ns - self._last_flush_ns >= self.flush_period_ns:
            self.flush(now_ns)

    def flush(self, now_ns: Optional[int] = None) -> None:
        """Put everything written so far into the segment file on disk."""
        self._last_flush_ns = self.clock_ns() if now_ns is None else now_ns
        if self._writer is None:
            return
        rosbags_adapter.flush_writer(self._writer, self.storage, self.fsync)
        self.flushed_counts = dict(self.counts)

    # -- segments -------------------------------------------------------------------------
    def _segment_name(self) -> str:
        return f'{self.name}_{self._segment_index}'

    def _open_segment(self) -> None:
        name = self._segment_name()
        path = self.bag_dir / WRITING / name
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = Writer(path, version=9, storage_plugin=STORAGES[self.storage])
        writer.open()
        if self.storage == 'mcap':
            if not rosbags_adapter.can_flush(writer, self.storage):
                writer.abort()
                raise BagError(f'this rosbags version has no MCAP chunk flush (tested with '
                               f'{rosbags_adapter.TESTED_VERSION}); use storage:=sqlite3 or '
                               f'rosbags=={rosbags_adapter.TESTED_VERSION}')
            chunkcrc.install(writer)
        self._writer, self._conns = writer, {}
        now = self.clock_ns()
        self._segment_open_ns = self._last_flush_ns = now
        self._segment_start, self._segment_end = 2**63 - 1, 0
        self._roll_at_ns = self._roll_after_stamp = None
        self._samples_in = False
        for topic, data in self._latched_cache.items():
            self._write(topic, data, now)

    def _close_segment(self) -> None:
        writer, self._writer = self._writer, None
        if writer is None:
            return
        name = writer.path.name
        ext = EXTENSIONS[self.storage]
        topics = [TopicCount(c.topic, c.msgtype, c.digest,
                             dump_qos_v9(list(c.ext.offered_qos_profiles)), writer.counts[c.id])
                  for c in writer.connections]
        count = sum(writer.counts.values())
        try:
            writer.close()
        except OSError:
            self._writer = writer      # _fail aborts it: the segment stays in .writing/
            raise
        src = writer.path / f'{name}{ext}'
        if count:
            dst = self.bag_dir / f'{name}{ext}'
            while dst.exists():       # never overwrite a finished segment (the index skips it)
                self._segment_index += 1
                dst = self.bag_dir / f'{self._segment_name()}{ext}'
            # durable before done: file, rename, directory, then metadata.yaml, then confirm
            replace_durably(src, dst, self.fsync)
            self._closed_bytes += dst.stat().st_size
            self.closed.append(FileInfo(dst.name, self._segment_start, self._segment_end,
                                        count, topics))
            whole = [TrialClosed(w.sweep_id, w.trial_id, w.start_ns, w.end_ns, dst.name, w.n, w.event)
                     for w in self._ended if w.whole(self.max_gap_periods)]
            self.whole_trials.extend(whole)
            self._write_metadata()
            self.flushed_counts = dict(self.counts)
            for trial in whole:
                if self.on_trial_closed is not None:
                    self.on_trial_closed(trial)
        self._ended, self._sampling = [], []
        shutil.rmtree(writer.path, ignore_errors=True)
        self._segment_index += 1

    def _write_metadata(self) -> None:
        data = bag_metadata.render(self.closed, self.storage,
                                   {**self.custom_data,
                                    'flap.recorder': 'flap_sweep recorder_node',
                                    'flap.whole_trials': ' '.join(
                                        ([self._earlier_whole] if self._earlier_whole else [])
                                        + [f'{t.sweep_id}/{t.trial_id}@{t.end_ns}'
                                           for t in self.whole_trials]),
                                    'flap.segments': 'split at trial END and at most every '
                                                     f'{self.segment_max_ns / 1e9:g} s outside trials'},
                                   base_topics=self.base_topics)
        bag_metadata.write_atomic(self.bag_dir, data, fsync=self.fsync)

    def roll(self) -> None:
        """Close the open segment (complete file, metadata.yaml updated) and start the next."""
        self._close_segment()
        self._open_segment()

    def close(self) -> None:
        """Close the open segment; the bag is then complete (after a write error: as it was)."""
        if self.failed is not None:
            return
        try:
            self._close_segment()
        except OSError as exc:
            self._fail(exc)
            return
        writing = self.bag_dir / WRITING
        if writing.is_dir() and not any(writing.iterdir()):
            writing.rmdir()

    @property
    def segment_count(self) -> int:
        return len(self.closed)


def _main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] != 'recover':
        print('usage: python -m flap_bag.segments recover BAG_DIR', file=sys.stderr)
        return 2
    from flap_bag.typestore import flap_typestore
    bag = Path(argv[1])
    if not bag.is_dir():
        print(f'error: {bag} is not a bag directory', file=sys.stderr)
        return 2
    got = recover(bag, flap_typestore())
    print(f'{bag}: recovered {len(got)} segment(s)'
          + ''.join(f'\n  {f.path}: {f.count} messages' for f in got))
    return 0


if __name__ == '__main__':
    sys.exit(_main(sys.argv[1:]))
