"""recorder_node: record the flap graph into a crash-safe rosbag2 bag with rosbags.

On a full ROS 2 install ``ros2 bag record`` works too; here there is no rosbag2, so this
node subscribes to every recorded topic with ``raw=True`` (CDR bytes straight into the
writer, nothing deserialised) on an EventsExecutor, and writes with rosbags.

Bag layout (details in ``flap_bag.segments``)::

    BAG/metadata.yaml      rosbag2 v9, lists the closed segments (rewritten atomically)
    BAG/BAG_<i>.mcap       closed segments, each a complete indexed MCAP (or .db3) file;
                           a segment closes after each trial END/ABORT (once /ft/wrench
                           is roll_delay_s past the END stamp and a flapping window's
                           wingbeats are in, roll_timeout_s at most) and,
                           outside trials, every segment_max_s; latched topics
                           (/rig/description, /ft/tare_offsets, /sweep/status) are
                           re-recorded at the start of every segment
    BAG/.writing/BAG_<n>/  the open segment; its chunk is flushed every flush_period_s

Messages carry the message definitions (ros2msg) and RIHS01 hashes of the flap_msgs and
standard types, and each topic the QoS its publishers offer, so ``ros2 bag``, Foxglove and
PlotJuggler read the files. After a kill -9: restart the recorder on the same bag_path
(it recovers the open segment and appends), or run
``python -m flap_bag.segments recover BAG``; at most flush_period_s is lost.

In a namespace (``__ns:=/rig1``) the recorder subscribes to the rig's topics
(/rig1/ft/wrench ...) but stores them under the contract names (/ft/wrench ...), so
flap-analyze reads any rig's bag unchanged; metadata.yaml custom_data ``flap.namespace``
keeps the namespace ('/' at the root). /diagnostics is global: every rig's statuses.

/ft/wrench in the bag is every sample of the lossless /ft/wrench_block (reliable, 30 s of
writer history), each written as its own geometry_msgs/WrenchStamped with its own stamp
(flap_sweep.block_samples): the live /ft/wrench is best effort, for viewers, and never feeds the
bag (docs/qos.md). A recorder stalled longer than the writer's history loses the oldest blocks;
the jump in their device index says exactly how many samples, logged and on /diagnostics
(``samples_lost``), and the trial hit is not confirmed (the sweep redoes it). A block stream
that stops reaching the recorder while the DAQ's /ft/status shows it publishing on
(flap_sweep.block_watch) is an ERROR on /diagnostics and the block subscription is made afresh
(``block_resubscribes``).

Each trial the bag holds whole (START, END, gap-free /ft/wrench samples and, flapping, its
n + 1 /motor/wingbeat stamps in one closed segment) is confirmed by republishing its END event on /recorder/trials (latched, depth 100):
the sweep completes a trial only once this confirmation arrives.

Durable before done: with ``fsync`` (the default) a trial is confirmed only once its segment,
its rename and metadata.yaml are on disk. Free space (statvfs of the bag's filesystem) is
checked at start and every second: WARN on /diagnostics when less than ``min_free_hours`` of
recording is left; a write that fails for want of space (ENOSPC) stops the recording cleanly
(closed segments and metadata intact, the open one left for recovery) and is reported as
ERROR on /diagnostics and on /recorder/disk (latched DiagnosticStatus, values from
flap_sweep.disk_space), which the sweep reads to refuse a plan too big for the disk and to stop.

/robot_description and /tf_static are always recorded (on the PyPI install, without tf2_msgs,
/tf_static is derived from /robot_description and /tf from /joint_states:
flap_sweep.ros.recorder_extras); /joint_states and /tf by default. ``extra_topics`` adds topics of any installed type, their definitions in the bag.

The recorder outlives the rig on a stop signal (SIGINT, SIGTERM, SIGHUP; ``ros2 launch``
signals every node at once): it records on until /motor/state and /tunnel/state say at rest
(or fall silent) and the sweep has sent its last events, ``shutdown_drain_s`` at most, then
closes the bag; a second signal closes it at once (flap_sweep.recorder_drain).

Parameters: bag_path, storage (mcap|sqlite3), topics, extra_topics, segment_max_s, flush_period_s,
roll_delay_s, roll_timeout_s, fsync, min_free_hours, assumed_rate_mb_per_h, max_gap_periods,
shutdown_drain_s. Logs ``recording <n> topics to <bag>`` once subscribed (the ready line).
"""
from __future__ import annotations

import errno
import signal
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from flap_msgs.msg import DaqStatus, SweepStatus, TrialEvent, TunnelState, WingState, WrenchBlock
from rclpy.serialization import deserialize_message

from flap_common import topics as T
from flap_common.ros import qos as flap_qos
from flap_common.priority import raise_priority
from flap_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.timeutil import ns_to_sec_nanosec, stamp_to_ns
from flap_common.ros.params import ParameterError, declare
from flap_common.ros.inbox import Inbox
from flap_sweep import recorded_topics as RT
from flap_sweep import recorder_drain as drain
from flap_sweep import recorder_input
from flap_sweep.block_samples import BlockSamples
from flap_sweep.block_watch import BlockWatch
from flap_sweep.ros import recorder_extras as extras
from flap_sweep.disk_space import DiskWatch
from flap_bag.segments import BagError, SegmentedBag
from flap_bag.typestore import flap_typestore

# /ft/wrench_block, the recorder's sample source: reliable; a reader history of twice the
# writer's (in blocks at up to 20 Hz), so what the writer still holds for a recorder that was
# stalled (disk, CPU, SIGSTOP) fits in the recorder's own queue while it catches up
DERIVED = (T.TF_STATIC, T.TF)    # without tf2_msgs: from /robot_description and /joint_states
BLOCK_QOS = flap_qos.blocks(20.0, 2 * flap_qos.BLOCK_HISTORY_S)

SUBSCRIBE_QOS = {
    RT.SENSOR: BLOCK_QOS,
    RT.STATE: QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE),
    RT.EVENTS: flap_qos.EVENTS,
    RT.LATCHED: QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL),
    RT.DIAGNOSTICS: QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE),
}


def _qos_time(duration) -> QosTime:
    ns = int(duration.nanoseconds)
    return QosTime(*ns_to_sec_nanosec(ns))


def to_bag_qos(profile: QoSProfile) -> Qos:
    """rclpy QoSProfile -> the rosbags Qos stored as 'offered_qos_profiles'."""
    def enum(cls, value, unknown):
        try:
            return cls(int(value))
        except ValueError:
            return unknown
    return Qos(
        history=enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        durability=enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness=enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class RecorderNode(Node):
    """Subscribes raw to the recorded topics and feeds a SegmentedBag."""

    def __init__(self) -> None:
        super().__init__('recorder_node')
        bag_path = declare(self, 'bag_path', '',
                           'bag directory to create, or to resume after a crash; '
                           "'' = bags/flap-<UTC time> under the working directory")
        storage = declare(self, 'storage', 'mcap', 'rosbag2 storage plugin',
                          choices=('mcap', 'sqlite3'))
        topics = declare(self, 'topics', list(RT.DEFAULT_TOPICS),
                         'topics to record (each must be one the recorder knows); '
                         f'{", ".join(RT.ALWAYS)} are always recorded')
        extra_topics = declare(self, 'extra_topics', [],
                               "more topics of any installed type: '/topic:pkg/msg/Name', or '/topic' "
                               'when it has a publisher at start (its definition goes into the bag)')
        segment_max_s = declare(self, 'segment_max_s', 60.0,
                                'close the segment file after this long outside trials [s]',
                                range=(1.0, 86400.0))
        flush_period_s = declare(self, 'flush_period_s', 1.0,
                                 'write the open segment to disk this often: the most a '
                                 'kill -9 can lose [s]', range=(0.05, 10.0))
        # 0.2 s: the lossless blocks arrive in order, so one sample past END means all before it
        # are in; the margin keeps a tunnel state (20 Hz) past END in the trial's own segment,
        # and every trial's confirmation waits for it (a night of 15,000 trials: 0.3 s each is 1 h)
        roll_delay_s = declare(self, 'roll_delay_s', 0.2,
                               'close a trial\'s segment once /ft/wrench is this far past the '
                               'END stamp [s]', range=(0.0, 10.0))
        roll_timeout_s = declare(self, 'roll_timeout_s', 10.0,
                                 'close a trial\'s segment at the latest this long after its END '
                                 'arrived, even if /ft/wrench lags or stopped [s]',
                                 range=(0.0, 600.0))
        fsync = declare(self, 'fsync', True,
                        'fsync every flush and every closed segment before its trials are confirmed '
                        '(a confirmed trial survives a power cut); false only for a scratch disk')
        min_free_hours = declare(self, 'min_free_hours', 1.0,
                                 '/diagnostics WARN when the free space of the bag\'s disk holds less '
                                 'than this much recording at the measured rate [h]', range=(0.0, 1000.0))
        assumed_rate = declare(self, 'assumed_rate_mb_per_h', 4000.0,
                               'the write rate assumed until one is measured (about 4000 MB/h at '
                               '9 kHz) [MB/h]', range=(0.0, 1e7))
        max_gap_periods = declare(self, 'max_gap_periods', 5.0,
                                  'a trial is confirmed whole only if no gap between its /ft/wrench '
                                  'samples exceeds this many sample periods', range=(1.0, 1e6))
        drain_s = declare(self, 'shutdown_drain_s', 30.0,
                          'on a stop signal, record on until the wings and the fan are at rest (or '
                          'their nodes gone) and the sweep has sent its last events, at most this '
                          'long, then close the bag; a second signal closes it at once [s]',
                          range=(0.0, 600.0))
        cpu_nice = declare(self, 'cpu_nice', -3,
                           'Nice value asked for every thread at start: the recorder is the second '
                           'lossless reader after the DAQ (-5), ahead of viewers (0) on a busy host '
                           '(needs CAP_SYS_NICE or limits.conf "nice"; refused: a warning)',
                           range=(-20, 0))
        self.priority = raise_priority(cpu_nice)
        if not self.priority.ok:
            self.get_logger().warning(self.priority.error)
        self._drain = drain.ShutdownDrain(drain_s)
        # the latest raw message of each source the drain watches, decoded only when it is asked
        self._drain_latest: dict[str, tuple[float, bytes]] = {}
        self._pub_trials = self.create_publisher(
            TrialEvent, T.relative(T.RECORDER_TRIALS),
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        try:
            self._topics = RT.resolve(topics)
        except ValueError as exc:
            raise ParameterError(f'recorder_node: parameter topics: {exc}') from exc
        if not bag_path:
            bag_path = str(Path('bags') / time.strftime('flap-%Y%m%d-%H%M%S', time.gmtime()))
        try:
            self.bag = SegmentedBag(Path(bag_path), flap_typestore(), storage=storage,
                                    segment_max_s=segment_max_s, flush_period_s=flush_period_s,
                                    roll_delay_s=roll_delay_s, roll_timeout_s=roll_timeout_s,
                                    fsync=fsync, max_gap_periods=max_gap_periods,
                                    on_trial_closed=self._confirm_trial,
                                    custom_data={'flap.namespace': self.get_namespace()},
                                    on_write_error=self._on_write_error)
            for topic in self._topics:
                self.bag.register(topic.name, topic.msgtype, latched=topic.latched)
            if not extras.HAVE_TF2:      # derived (recorder_extras): offered as the originals would be
                self.bag.set_offered_qos(T.TF_STATIC, [to_bag_qos(flap_qos.LATCHED)])
                if T.TF in self.bag.topics:
                    self.bag.set_offered_qos(T.TF, [to_bag_qos(flap_qos.STATE)])
            self._extra = [RT.RecordedTopic(n, t, RT.STATE) for n, t in
                           extras.resolve_extra(self, extra_topics, RT.parse_extra)]
            extras.register_extra(self, self.bag, [(t.name, t.msgtype) for t in self._extra])
            self.bag.open()
        except BagError as exc:
            raise ParameterError(f'recorder_node: bag_path {bag_path!r}: {exc}') from exc
        if self.bag.relisted:
            self.get_logger().warning(
                f'{bag_path}: re-listed {len(self.bag.relisted)} finished segment(s) metadata.yaml '
                'had not listed yet: ' + ', '.join(f'{f.path} ({f.count} msgs)' for f in self.bag.relisted))
        for bad in self.bag.unreadable:
            self.get_logger().error(f'{bag_path}: segment file {bad} cannot be read: kept as it is, '
                                    'not listed; new segments are numbered past it')
        if self.bag.recovered:
            self.get_logger().warning(
                f'recovered {len(self.bag.recovered)} unfinished segment(s) of {bag_path}: '
                + ', '.join(f'{f.path} ({f.count} msgs)' for f in self.bag.recovered))
        self._qos_known: set[str] = set()
        self._subs = []
        names = {t.name for t in self._topics}
        self._expand = BlockSamples() if T.FT_WRENCH in names else None
        self._block_raw = T.FT_BLOCK in names
        self._bad_blocks = 0
        self._lost_logged = 0
        self.inbox = Inbox(self)    # an undecodable message is dropped and reported, never fatal
        derived = extras.DerivedFrames(self, self.bag)    # used only without tf2_msgs
        for topic in self._topics:
            if topic.name in (T.FT_WRENCH, T.FT_BLOCK) or (topic.name in DERIVED and not extras.HAVE_TF2):
                continue
            msg_class = _import_msg(topic.msgtype)
            callback = self._callback_for(topic)
            if topic.name == T.ROBOT_DESCRIPTION and not extras.HAVE_TF2:
                callback = derived.description(callback)
            elif topic.name == T.JOINT_STATES and not extras.HAVE_TF2:
                callback = derived.joint_states(callback, record_tf=T.TF in names)
            self._subs.append(self.inbox.subscribe(
                msg_class, T.relative(topic.name), callback,
                SUBSCRIBE_QOS[topic.qos_kind], raw=True))
        self._subs += extras.subscribe_extra(
            self, self.inbox, [(t.name, t.msgtype) for t in self._extra],
            lambda name, msgtype: self._callback_for(RT.RecordedTopic(name, msgtype, RT.STATE)), _import_msg)
        block_topic = next((t for t in self._topics if t.name == T.FT_BLOCK), None)
        self._write_block = self._callback_for(block_topic) if block_topic is not None else None
        self._block_sub = None
        self._block_watch = BlockWatch()
        if self._expand is not None or self._block_raw:
            # one subscription feeds both: the samples as /ft/wrench, the blocks if recorded too
            self._block_sub = self.inbox.subscribe(
                WrenchBlock, T.relative(T.FT_BLOCK), self._on_block, BLOCK_QOS, raw=True)
            self._subs.append(self._block_sub)
        self._timer = self.create_timer(0.2, self._on_timer)
        self._diag = DiagnosticsPublisher(self, hardware_id=f'recorder:{bag_path}')
        self._disk = DiskWatch(self.bag.bag_dir, min_free_hours, assumed_rate * 1e6 / 3600)
        self._written_through_ns = 0     # stamp of the newest /ft/wrench sample written
        self._pub_disk = self.create_publisher(
            DiagnosticStatus, T.relative(T.RECORDER_DISK),
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._disk_level = OK
        self._check_disk()
        self._last_diag = time.monotonic()
        self._last_total = 0
        self._closed = False
        self.get_logger().info(
            f'recording {len(self._topics) + len(self._extra)} topics to {bag_path} ({storage}, segments '
            f'<= {segment_max_s:g} s outside trials, flush every {flush_period_s:g} s)')

    def _confirm_trial(self, trial) -> None:
        try:
            self._pub_trials.publish(trial.event)       # the END event's CDR, as received
        except Exception as exc:     # shutting down: the bag itself lists the trial
            self.get_logger().warning(f'could not confirm trial {trial.trial_id}: {exc}')
            return
        self.get_logger().info(f'trial {trial.trial_id} is whole in {trial.segment} '
                               f'({trial.n_samples} samples)')

    def _on_write_error(self, exc: OSError) -> None:
        """The bag could not be written (the SegmentedBag has stopped): say so, loudly."""
        full = exc.errno in (errno.ENOSPC, errno.EDQUOT)
        self._disk.full_error = (f'{"no space left" if full else "write error"} writing '
                                 f'{exc.filename or self.bag.bag_dir}: {exc.strerror or exc}')
        self._check_disk()

    def _check_disk(self) -> None:
        """statvfs of the bag's disk: /diagnostics 'disk' and the latched /recorder/disk."""
        try:
            report = self._disk.report(self.bag.bytes_written)
        except OSError as exc:
            self.get_logger().error(f'cannot read the free space of {self.bag.bag_dir}: {exc}')
            return
        report.written_through_ns = self._written_through_ns   # the sweep waits while it advances
        level = {0: OK, 1: WARN, 2: ERROR}[report.level]
        if level != self._disk_level or not hasattr(self, '_disk_said'):
            self._disk_said = True       # (rclpy: one severity per logging call site)
            if level == ERROR:
                self.get_logger().error(report.message)
            elif level == WARN:
                self.get_logger().warning(report.message)
            else:
                self.get_logger().info(report.message)
        self._disk_level = level
        values = report.to_values()
        self._pub_disk.publish(DiagnosticStatus(
            level=level,
            name='recorder: disk', message=report.message, hardware_id=f'recorder:{report.bag_path}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        self._diag.publish('disk', level, report.message, values)

    def _callback_for(self, topic):
        bag, name = self.bag, topic.name
        check = recorder_input.checker(self.bag.typestore, name, topic.msgtype)

        watched = DRAIN_SOURCES.get(name)
        latest = self._drain_latest

        status = name == T.FT_STATUS

        def on_message(data: bytes) -> None:
            if self._closed:
                return
            check(data)      # raises (the inbox drops and counts it) before anything is written
            if name not in self._qos_known:
                self._learn_qos(name)
            bag.write(name, data)
            if watched is not None:
                latest[name] = (time.monotonic(), data)
            if status:
                msg = deserialize_message(bytes(data), DaqStatus)
                self._block_watch.status(stamp_to_ns(msg.header.stamp), msg.samples_total)
        return on_message

    def _on_block(self, data: bytes) -> None:
        """A /ft/wrench_block: recorded as is (if listed) and every sample as /ft/wrench."""
        if self._closed:
            return
        if self._block_raw:
            self._write_block(data)
        if self._expand is None:
            return
        try:
            msg = deserialize_message(bytes(data), WrenchBlock)
            cols = [msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz]
            if len({len(c) for c in cols}) != 1:
                raise ValueError(f'axes of unequal length {[len(c) for c in cols]}')
            wrench = np.column_stack([np.frombuffer(c, dtype=np.float64) if len(c) else
                                      np.empty(0) for c in cols])
            t0 = stamp_to_ns(msg.header.stamp)
            records, stamps, gap = self._expand.expand(t0, msg.sample_rate_hz, msg.first_index,
                                                  msg.header.frame_id, wrench)
        except Exception as exc:     # a bad block must not stop the recording
            self.inbox.drop(self.resolve_topic_name(T.relative(T.FT_BLOCK)), 'undecodable', exc)
            self._bad_blocks += 1
            if self._bad_blocks <= 5 or self._bad_blocks % 100 == 0:
                self.get_logger().error(f'/ft/wrench_block message {self._bad_blocks} not recorded: {exc}')
            return
        if gap is not None:
            self.get_logger().error(
                f'lost {gap.n} samples (device indices {gap.first_index}..{gap.first_index + gap.n - 1}, '
                f'{(gap.before_ns - gap.after_ns) / 1e9:.3f} s): the recorder fell further behind '
                f'/ft/wrench_block than its writer holds ({flap_qos.BLOCK_HISTORY_S:g} s); '
                f'{self._expand.lost} samples lost in {self._expand.n_gaps} gap(s) so far')
        if T.FT_WRENCH not in self._qos_known:
            # the live topic's QoS (best effort), what `ros2 bag play` should offer again;
            # SENSOR_DATA if nothing publishes /ft/wrench (publish_samples false)
            self._learn_qos(T.FT_WRENCH)
            if not self.get_publishers_info_by_topic(T.relative(T.FT_WRENCH)):
                self.bag.set_offered_qos(T.FT_WRENCH, [to_bag_qos(flap_qos.SENSOR_DATA)])
        if len(records):
            self._block_watch.block(int(stamps[-1]))
        now = self.bag.clock_ns()
        write = self.bag.write
        for rec in records:
            write(T.FT_WRENCH, rec, now)
        if len(records) and self.bag.failed is None:
            self._written_through_ns = max(self._written_through_ns, int(stamps[-1]))

    def _learn_qos(self, name: str) -> None:
        self._qos_known.add(name)
        infos = self.get_publishers_info_by_topic(T.relative(name))
        offered = [to_bag_qos(i.qos_profile) for i in infos]
        if offered:
            self.bag.set_offered_qos(name, offered)

    def _on_timer(self) -> None:
        if self._closed:
            return
        self.bag.tick()
        now = time.monotonic()
        self._watch_blocks(now)
        if now - self._last_diag >= 1.0:
            self._check_disk()
            total = sum(self.bag.counts.values())
            rate = (total - self._last_total) / (now - self._last_diag)
            self._last_diag, self._last_total = now, total
            failed = self.bag.failed is not None
            lost = self._expand.lost if self._expand is not None else 0
            text = 'recording' if total else 'no messages yet'
            if lost:
                text += (f'; {lost} /ft/wrench samples lost in {self._expand.n_gaps} gap(s): the '
                         'recorder fell behind /ft/wrench_block (see its log)')
            if failed:
                text = f'recording stopped: {self._disk.full_error}'
            self._diag.publish('bag', ERROR if failed else OK if total and not lost else WARN, text,
                               {'bag_path': str(self.bag.bag_dir), 'messages': total,
                                'rate_hz': f'{rate:.0f}', 'segments_closed': self.bag.segment_count,
                                'cpu_nice': self.priority.nice,
                                **({} if self.priority.ok else {'cpu_priority': self.priority.error}),
                                'messages_on_disk': sum(self.bag.flushed_counts.values()),
                                **self._sample_books(),
                                **{f'count {k}': v for k, v in self.bag.counts.items()},
                                **{f'on_disk {k}': v for k, v in self.bag.flushed_counts.items()}})

    def _watch_blocks(self, now: float) -> None:
        """A block stream that stopped reaching us while the DAQ publishes: subscribe afresh."""
        why = self._block_watch.check(now) if self._block_sub is not None else None
        if why is None:
            return
        self.get_logger().error(f'{why}: the block subscription stopped delivering; subscribing '
                                f'afresh (resubscription {self._block_watch.resubscribes}); the '
                                'samples that never arrive are counted as lost')
        self._diag.publish('blocks', ERROR, f'{why}; resubscribed',
                           {'resubscribes': self._block_watch.resubscribes,
                            'lag_s': f'{self._block_watch.lag_s():.1f}'})
        old = self._block_sub
        self._subs.remove(old)
        self.destroy_subscription(old)
        self._block_sub = self.inbox.subscribe(
            WrenchBlock, T.relative(T.FT_BLOCK), self._on_block, BLOCK_QOS, raw=True)
        self._subs.append(self._block_sub)

    def _sample_books(self) -> dict:
        e = self._expand
        if e is None:
            return {}
        return {'samples_from_blocks': e.samples, 'samples_lost': e.lost, 'sample_gaps': e.n_gaps,
                'daq_restarts': e.restarts, 'bad_blocks': self._bad_blocks,
                'block_resubscribes': self._block_watch.resubscribes}

    def on_stop_signal(self, signum: int) -> None:
        """flap_common.ros.main.run: every stop signal, also those during safe_shutdown."""
        self._drain.signal(time.monotonic(), signal.Signals(signum).name)

    def _drain_view(self, now: float) -> tuple[dict, dict]:
        """The drain's inputs: the latest message of each source, and which have no publisher."""
        latest: dict[str, drain.Latest] = {}
        for topic, (source, msg_class) in DRAIN_SOURCES.items():
            got = self._drain_latest.get(topic)
            if got is None:
                continue
            received, data = got
            try:
                msg = deserialize_message(bytes(data), msg_class)
            except Exception:    # checked when recorded; never let the drain stop the close
                continue
            seen = _judge(source, received, msg)
            mine = latest.get(source)
            if mine is None or seen.received_s > mine.received_s:   # the sweep: status or event
                latest[source] = seen
        gone = {}
        for topic, (source, _cls) in DRAIN_SOURCES.items():
            if source in latest:
                n = self.count_publishers(T.relative(topic))
                gone[source] = gone.get(source, True) and n == 0
        return latest, gone

    def _wait_for_rig(self, executor) -> None:
        """Record on until the rig is at rest or silent and the sweep's last events are in,
        shutdown_drain_s at most (flap_sweep.recorder_drain)."""
        log = self.get_logger()
        now = time.monotonic()
        self._drain.start(now)
        verdict = self._drain.verdict(now, *self._drain_view(now))
        if not verdict.close:
            log.warning(f'shutdown ({self._drain.first_signal or "no signal"}): recording on until the '
                        f'rig is at rest, at most {self._drain.bound_s:g} s (a second signal closes the '
                        f'bag at once); waiting for {verdict.reason}')
        asked = now
        while not verdict.close:
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception as exc:   # context already shut down: nothing more will come
                verdict = drain.Verdict(True, f'the ROS context ended ({exc}); still waiting for '
                                              f'{verdict.reason}')
                break
            now = time.monotonic()
            if now - asked >= 0.05:     # spin_once returns per message: ask 20 times a second
                asked = now
                verdict = self._drain.verdict(now, *self._drain_view(now))
        log.info(f'shutdown: closing the bag: {verdict.reason}')

    def safe_shutdown(self, executor) -> None:
        """Record on until the rig is at rest (_wait_for_rig), then close the open segment so
        the bag is complete."""
        if self._closed:
            return
        if self.bag.failed is None:
            self._wait_for_rig(executor)
        # drain what DDS already holds for us (a backlog at 9 kHz), then close; not after a
        # second signal (the operator wants the bag closed now)
        deadline, quiet_since = time.monotonic() + 3.0, time.monotonic()
        last = sum(self.bag.counts.values())
        while (time.monotonic() < deadline and time.monotonic() - quiet_since < 0.3
               and self._drain.hurry is None):
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:   # context already shut down: nothing more will come
                break
            total = sum(self.bag.counts.values())
            if total != last:
                last, quiet_since = total, time.monotonic()
        self._closed = True
        self.bag.close()
        counts = ', '.join(f'{k}={v}' for k, v in self.bag.counts.items() if v)
        self.get_logger().info(f'bag {self.bag.bag_dir} closed: {self.bag.segment_count} '
                               f'segment(s); {counts}')


# topic -> (the drain's source, message class); the sweep counts as gone once neither topic has a publisher
DRAIN_SOURCES = {T.MOTOR_STATE: (drain.MOTOR, WingState), T.TUNNEL_STATE: (drain.TUNNEL, TunnelState),
                 T.SWEEP_STATUS: (drain.SWEEP, SweepStatus), T.SWEEP_EVENTS: (drain.SWEEP, TrialEvent)}
_MODES = {WingState.IDLE: 'IDLE', WingState.RAMPING: 'RAMPING', WingState.RUNNING: 'RUNNING',
          WingState.FAULT: 'FAULT', WingState.ESTOP: 'ESTOP'}
_EVENTS = {TrialEvent.START: 'START', TrialEvent.END: 'END', TrialEvent.ABORT: 'ABORT'}


def _judge(source: str, received: float, msg) -> drain.Latest:
    """One decoded message as the drain sees it."""
    if source == drain.MOTOR:
        return drain.Latest(received, drain.wings_at_rest(msg.frequency_hz, msg.mode),
                            f'{_MODES.get(msg.mode, msg.mode)} at {msg.frequency_hz:.2f} Hz')
    if source == drain.TUNNEL:
        return drain.Latest(received, drain.fan_at_rest(msg.wind_speed_mps, msg.wind_speed_setpoint_mps),
                            f'{msg.wind_speed_mps:.2f} m/s, setpoint {msg.wind_speed_setpoint_mps:g} m/s')
    if isinstance(msg, SweepStatus):
        return drain.Latest(received, drain.sweep_at_rest(msg.state), f'status {msg.state}')
    # an event: the sweep is still sending (an ABORT is its last word of a trial)
    return drain.Latest(received, False, f'{_EVENTS.get(msg.event, msg.event)} of {msg.spec.trial_id}')


def _import_msg(msgtype: str):
    package, _, name = msgtype.split('/')
    module = __import__(f'{package}.msg', fromlist=[name])
    return getattr(module, name)


def main(args=None) -> int:
    return run(RecorderNode, args=args, events_executor=True)


if __name__ == '__main__':
    raise SystemExit(main())
