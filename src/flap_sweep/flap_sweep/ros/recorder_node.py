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

Each trial the bag holds whole (START, END, gap-free /ft/wrench samples and, flapping, its
n + 1 /motor/wingbeat stamps in one closed segment) is confirmed by republishing its END event on /recorder/trials (latched, depth 100):
the sweep completes a trial only once this confirmation arrives.

Parameters: bag_path, storage (mcap|sqlite3), topics, segment_max_s, flush_period_s,
roll_delay_s, roll_timeout_s, fsync. Logs ``recording <n> topics to <bag>`` once subscribed (the ready line).
"""
from __future__ import annotations

import time
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from flap_msgs.msg import TrialEvent

from flap_common import topics as T
from flap_common.ros import qos as flap_qos
from flap_common.ros.diagnostics import OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.ros.params import ParameterError, declare
from flap_common.ros.inbox import Inbox
from flap_sweep import recorded_topics as RT
from flap_sweep import recorder_input
from flap_bag.segments import BagError, SegmentedBag
from flap_bag.typestore import flap_typestore

SUBSCRIBE_QOS = {
    # qos.SENSOR with a 10 s reader history at 9 kHz: a recorder stalled by the disk or the
    # CPU for a few seconds catches up instead of losing samples
    RT.SENSOR: QoSProfile(history=flap_qos.SENSOR.history, depth=max(flap_qos.SENSOR.depth, 90000),
                          reliability=flap_qos.SENSOR.reliability,
                          durability=flap_qos.SENSOR.durability),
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
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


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
                         'topics to record (each must be one the recorder knows)')
        segment_max_s = declare(self, 'segment_max_s', 60.0,
                                'close the segment file after this long outside trials [s]',
                                range=(1.0, 86400.0))
        flush_period_s = declare(self, 'flush_period_s', 1.0,
                                 'write the open segment to disk this often: the most a '
                                 'kill -9 can lose [s]', range=(0.05, 10.0))
        roll_delay_s = declare(self, 'roll_delay_s', 0.5,
                               'close a trial\'s segment once /ft/wrench is this far past the '
                               'END stamp [s]', range=(0.0, 10.0))
        roll_timeout_s = declare(self, 'roll_timeout_s', 10.0,
                                 'close a trial\'s segment at the latest this long after its END '
                                 'arrived, even if /ft/wrench lags or stopped [s]',
                                 range=(0.0, 600.0))
        fsync = declare(self, 'fsync', False,
                        'fsync every flush (survives power loss, costs disk latency)')
        max_gap_periods = declare(self, 'max_gap_periods', 5.0,
                                  'a trial is confirmed whole only if no gap between its /ft/wrench '
                                  'samples exceeds this many sample periods', range=(1.0, 1e6))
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
                                    custom_data={'flap.namespace': self.get_namespace()})
            for topic in self._topics:
                self.bag.register(topic.name, topic.msgtype, latched=topic.latched)
            self.bag.open()
        except BagError as exc:
            raise ParameterError(f'recorder_node: bag_path {bag_path!r}: {exc}') from exc
        if self.bag.recovered:
            self.get_logger().warning(
                f'recovered {len(self.bag.recovered)} unfinished segment(s) of {bag_path}: '
                + ', '.join(f'{f.path} ({f.count} msgs)' for f in self.bag.recovered))
        self._qos_known: set[str] = set()
        self._subs = []
        self.inbox = Inbox(self)    # an undecodable message is dropped and reported, never fatal
        for topic in self._topics:
            msg_class = _import_msg(topic.msgtype)
            self._subs.append(self.inbox.subscribe(
                msg_class, T.relative(topic.name), self._callback_for(topic),
                SUBSCRIBE_QOS[topic.qos_kind], raw=True))
        self._timer = self.create_timer(0.2, self._on_timer)
        self._diag = DiagnosticsPublisher(self, hardware_id=f'recorder:{bag_path}')
        self._last_diag = time.monotonic()
        self._last_total = 0
        self._closed = False
        self.get_logger().info(
            f'recording {len(self._topics)} topics to {bag_path} ({storage}, segments '
            f'<= {segment_max_s:g} s outside trials, flush every {flush_period_s:g} s)')

    def _confirm_trial(self, trial) -> None:
        try:
            self._pub_trials.publish(trial.event)       # the END event's CDR, as received
        except Exception as exc:     # shutting down: the bag itself lists the trial
            self.get_logger().warning(f'could not confirm trial {trial.trial_id}: {exc}')
            return
        self.get_logger().info(f'trial {trial.trial_id} is whole in {trial.segment} '
                               f'({trial.n_samples} samples)')

    def _callback_for(self, topic):
        bag, name = self.bag, topic.name
        check = recorder_input.checker(self.bag.typestore, name, topic.msgtype)

        def on_message(data: bytes) -> None:
            if self._closed:
                return
            check(data)      # raises (the inbox drops and counts it) before anything is written
            if name not in self._qos_known:
                self._learn_qos(name)
            bag.write(name, data)
        return on_message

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
        if now - self._last_diag >= 1.0:
            total = sum(self.bag.counts.values())
            rate = (total - self._last_total) / (now - self._last_diag)
            self._last_diag, self._last_total = now, total
            self._diag.publish('bag', OK if total else WARN,
                               'recording' if total else 'no messages yet',
                               {'bag_path': str(self.bag.bag_dir), 'messages': total,
                                'rate_hz': f'{rate:.0f}', 'segments_closed': self.bag.segment_count,
                                'messages_on_disk': sum(self.bag.flushed_counts.values()),
                                **{f'count {k}': v for k, v in self.bag.counts.items()},
                                **{f'on_disk {k}': v for k, v in self.bag.flushed_counts.items()}})

    def safe_shutdown(self, executor) -> None:
        """Close the open segment so the bag is complete."""
        if self._closed:
            return
        # drain what DDS already holds for us (a backlog at 9 kHz), then close
        deadline, quiet_since = time.monotonic() + 3.0, time.monotonic()
        last = sum(self.bag.counts.values())
        while time.monotonic() < deadline and time.monotonic() - quiet_since < 0.3:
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


def _import_msg(msgtype: str):
    package, _, name = msgtype.split('/')
    module = __import__(f'{package}.msg', fromlist=[name])
    return getattr(module, name)


def main(args=None) -> int:
    return run(RecorderNode, args=args, events_executor=True)


if __name__ == '__main__':
    raise SystemExit(main())
