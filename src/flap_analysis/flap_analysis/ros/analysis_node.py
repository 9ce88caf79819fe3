"""analysis_node: live cycle averages and stability slopes while the sweep runs.

Subscribes the lossless /ft/wrench_block (reliable, 30 s of writer history: the live /ft/wrench is
best effort, a viewer stream, docs/qos.md), /motor/wingbeat, /tunnel/state, /sweep/events and
/rig/description; reduces every trial when its
END has arrived and its data is complete, with the offline analyzer's code (LiveAnalysis), and
publishes /analysis/trial_result per trial and /analysis/stability for every set that changed
(only those: nothing is re-sent periodically). The full table is latched on
/analysis/stability_table (StabilityTable), re-published when something changed and at most
every ``table_period_s``, so a monitor that joins late gets every set at once. A window whose
START carries a stopping rule (issue 27) is followed wingbeat by wingbeat: at the first whole
wingbeat where its answer is known the node publishes /analysis/window_stop (WindowStop), which
the sweep ends the window on. A node that fell
further behind than the block writer's history loses the oldest blocks: the jump in their device
index is logged with the exact count and counted on /diagnostics (``samples_lost``).
Spun by the EventsExecutor (the SingleThreadedExecutor cannot keep up with 9 kHz here).
"""
from __future__ import annotations

import math
import time

from flap_msgs.msg import (RigDescription, StabilitySlope, StabilityTable, TrialEvent, TrialResult, TunnelState,
                           WindowStop, Wingbeat, WrenchBlock)
from rclpy.node import Node
from rclpy.qos import QoSProfile

from flap_common import topics
from flap_common.rig import Rig
from flap_common.ros.inbox import Inbox
from flap_common.ros import qos
from flap_common.ros.main import run
from flap_common.ros.params import declare
from flap_common.ros.params import ParameterError
from flap_common.ros.diagnostics import DiagnosticsPublisher
from flap_common.timeutil import ns_to_sec_nanosec, stamp_to_ns

from flap_analysis.live_analysis import LiveAnalysis, set_key
from flap_analysis.live_stops import Stop
from flap_analysis.analysis_health import AnalysisLimits, AnalysisTracker, assess
from flap_analysis.records import SlopeRow, TrialRow
from flap_analysis.wrench_input import block_arrays

DEG = math.pi / 180.0


def trial_result_msg(row: TrialRow, window, stamp_ns: int) -> TrialResult:
    msg = TrialResult()
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(stamp_ns)
    msg.sweep_id = row.sweep_id
    s = window.spec
    msg.spec.trial_id, msg.spec.body_config, msg.spec.wings_attached = s.trial_id, s.body_config, bool(s.wings_attached)
    msg.spec.wind_speed_mps, msg.spec.frequency_hz, msg.spec.pitch_rad = s.wind_speed_mps, s.frequency_hz, s.pitch_rad
    msg.spec.n_wingbeats, msg.spec.duration_s = int(s.n_wingbeats), s.duration_s
    msg.strouhal = row.strouhal
    msg.n_wingbeats_used = max(int(row.n_wingbeats_used), 0)
    msg.cl, msg.cd, msg.cm_le = row.cl, row.cd, row.cm_le
    msg.cl_std, msg.cd_std, msg.cm_le_std = row.cl_std, row.cd_std, row.cm_le_std
    msg.body_subtracted, msg.valid, msg.message = bool(row.body_subtracted), bool(row.valid), row.message
    return msg


def stability_msg(row: SlopeRow, stamp_ns: int) -> StabilitySlope:
    msg = StabilitySlope()
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(stamp_ns)
    msg.body_config = row.body_config
    msg.wind_speed_mps, msg.frequency_hz, msg.strouhal = row.wind_speed_mps, row.frequency_hz, row.strouhal
    msg.n_angles = int(row.n_angles)
    msg.slope_per_rad, msg.slope_se_per_rad, msg.intercept = row.slope_per_rad, row.slope_se_per_rad, row.intercept
    msg.qsbe_full_per_rad, msg.qsbe_reduced_per_rad = row.qsbe_full_per_rad, row.qsbe_reduced_per_rad
    msg.x_ac_chord, msg.deviation_se = row.x_ac_chord, row.deviation_se
    msg.body_subtracted, msg.se_target_met = bool(row.body_subtracted), bool(row.se_target_met)
    return msg


def window_stop_msg(stop: Stop) -> WindowStop:
    msg = WindowStop(sweep_id=stop.sweep_id, trial_id=stop.trial_id, n_wingbeats=int(stop.n_wingbeats),
                     mean=float(stop.mean), se=float(stop.se), se_target=float(stop.se_target),
                     unit=stop.unit, reason=stop.reason)
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(stop.stamp_ns)
    return msg


def block_qos(seconds: float) -> QoSProfile:
    """qos.blocks with a reader history of ``seconds`` of blocks at up to 20 blocks/s (the reader's
    own depth: a KEEP_LAST reader that falls further behind than its depth drops the oldest)."""
    return qos.blocks(20.0, seconds)


class AnalysisNode(Node):
    def __init__(self) -> None:
        super().__init__('analysis_node')
        se_deg = declare(self, 'se_target_per_deg', 0.0,
                         'early-stop advice: a set whose slope SE [1/deg] is at or below this gets '
                         'se_target_met on /analysis/stability; 0 = off', range=(0.0, 1.0))
        source = declare(self, 'input', 'block', 'F/T input: /ft/wrench_block (lossless, the only one); '
                         "'wrench' is refused: /ft/wrench is best effort, for viewers",
                         choices=('block', 'wrench'))
        if source == 'wrench':
            raise ParameterError(
                "analysis_node: input 'wrench' is no longer offered: /ft/wrench is published best "
                'effort (a viewer stream that may drop samples), and a live result must not come '
                "from a lossy stream; use input:=block (the default), the lossless /ft/wrench_block")
        prebuffer = declare(self, 'prebuffer_s', 5.0, 'seconds of samples kept before a START arrives '
                            '(cross-topic delivery skew)', range=(0.0, 3600.0))
        grace = declare(self, 'grace_s', 15.0, 'a window whose END arrived is closed at the latest when '
                        'any stream is this far past END (longer than the worst /ft/wrench backlog)',
                        range=(0.0, 3600.0))
        backlog = declare(self, 'wrench_queue_s', 2 * qos.BLOCK_HISTORY_S,
                          'reader-side /ft/wrench_block history in seconds (at up to 20 blocks/s): with '
                          'the writer\'s own 30 s, how far the node may fall behind (CPU starvation, '
                          'a SIGSTOP) without losing samples', range=(1.0, 600.0))
        settle = declare(self, 'settle_s', 2.0, 'wall seconds to wait after END for /tunnel/state to '
                         'pass END before reducing anyway', range=(0.0, 60.0))
        batch = declare(self, 'batch', 2048, 'raw /ft/wrench records decoded per batch', range=(1, 100000))
        period = declare(self, 'poll_period_s', 0.05, 'how often complete trials are looked for [s]',
                         range=(0.005, 5.0))
        self.table_period = declare(self, 'table_period_s', 1.0, 'at most this often the full table '
                                    'is re-published on the latched /analysis/stability_table, and only '
                                    'when a set changed [s]', range=(0.0, 600.0))
        self.live = LiveAnalysis(rig=Rig(), se_target_per_rad=(se_deg / DEG) if se_deg > 0 else None,
                                 prebuffer_s=prebuffer, grace_s=grace, settle_s=settle, batch=batch)
        self.pub_trial = self.create_publisher(TrialResult, topics.relative(topics.ANALYSIS_TRIAL_RESULT), qos.EVENTS)
        self.pub_slope = self.create_publisher(StabilitySlope, topics.relative(topics.ANALYSIS_STABILITY), qos.EVENTS)
        self.pub_table = self.create_publisher(StabilityTable, topics.relative(topics.ANALYSIS_STABILITY_TABLE), qos.LATCHED)
        self.pub_stop = self.create_publisher(WindowStop, topics.relative(topics.ANALYSIS_WINDOW_STOP), qos.EVENTS)
        self._stamp_of: dict = {}            # set key -> stamp of its last /analysis/stability message
        self._table_dirty = False
        self._table_sent = -math.inf
        self._next_index = None          # device index the next block should start at
        self.samples_lost = 0
        self.sample_gaps = 0
        self.inbox = Inbox(self)    # an undecodable or unusable message is dropped and reported
        self.inbox.subscribe(WrenchBlock, topics.relative(topics.FT_BLOCK), self._on_block,
                             block_qos(backlog))
        self.inbox.subscribe(Wingbeat, topics.relative(topics.MOTOR_WINGBEAT), self._on_wingbeat, qos.EVENTS)
        # deep history (EVENTS depth), not STATE's 10: a busy node must not lose tunnel states,
        # the window's U is their mean (reader-side depth; matches the STATE publisher)
        self.inbox.subscribe(TunnelState, topics.relative(topics.TUNNEL_STATE), self._on_tunnel, qos.EVENTS)
        self.inbox.subscribe(TrialEvent, topics.relative(topics.SWEEP_EVENTS), self._on_event, qos.EVENTS)
        self.inbox.subscribe(RigDescription, topics.relative(topics.RIG_DESCRIPTION), self._on_rig, qos.LATCHED)
        self.create_timer(period, self._poll)
        self._declare_diagnostics()
        self.get_logger().info(f'analysis_node: input {source}, se_target_per_deg {se_deg or "off"}')

    # ----- inputs -------------------------------------------------------------------------
    def _on_block(self, msg: WrenchBlock) -> None:
        if len(msg.fx) == 0 or msg.sample_rate_hz <= 0:
            return
        first = int(msg.first_index)
        if self._next_index is not None and first > self._next_index:
            n = first - self._next_index
            self.samples_lost += n
            self.sample_gaps += 1
            self.get_logger().error(
                f'lost {n} samples (device indices {self._next_index}..{first - 1}) before the block '
                f'stamped {stamp_to_ns(msg.header.stamp)} ns: the node fell further behind '
                f'/ft/wrench_block than its writer holds; {self.samples_lost} lost so far')
        self._next_index = first + len(msg.fx)
        self.live.add_wrench(*block_arrays(msg))

    def _on_wingbeat(self, msg: Wingbeat) -> None:
        self.live.add_wingbeat(stamp_to_ns(msg.header.stamp), int(msg.index))

    def _on_tunnel(self, msg: TunnelState) -> None:
        self.live.add_tunnel(stamp_to_ns(msg.header.stamp), msg.wind_speed_mps, msg.air_density_kgpm3,
                             getattr(msg, 'wind_speed_source', ''))

    def _on_event(self, msg: TrialEvent) -> None:
        try:
            self.live.add_event(stamp_to_ns(msg.header.stamp), int(msg.event), msg.sweep_id, msg.spec,
                                time.monotonic(), msg.end_reason, int(msg.end_wingbeats))
            self.health.on_event(int(msg.event), msg.sweep_id, msg.spec.trial_id, stamp_to_ns(msg.header.stamp))
        except ValueError as exc:
            self.get_logger().error(f'/sweep/events: {exc}; event ignored')

    def _on_rig(self, msg: RigDescription) -> None:
        try:
            self.live.set_rig(Rig.from_msg(msg))
        except ValueError as exc:
            self.get_logger().error(f'/rig/description refused ({exc}); keeping the previous rig')

    # ----- outputs ------------------------------------------------------------------------
    def _poll(self) -> None:
        update = self.live.poll(time.monotonic())
        for stop in update.stops:
            self.pub_stop.publish(window_stop_msg(stop))
            self.get_logger().info(f'trial {stop.trial_id}: answer known after {stop.n_wingbeats} wingbeats '
                                   f'({stop.reason}: se {stop.se:.3g} {stop.unit}, target {stop.se_target:.3g})')
        now = self.get_clock().now().nanoseconds
        for row, window in update.trials:
            self.pub_trial.publish(trial_result_msg(row, window, window.end_ns))
            self.health.on_result(window.sweep_id, window.spec.trial_id, window.end_ns, bool(row.valid), row.message)
            if row.valid:
                self.get_logger().info(f'trial {row.trial_id}: cm_le {row.cm_le:.5f} cl {row.cl:.4f} '
                                       f'St {row.strouhal:.3f} ({row.n_wingbeats_used} wingbeats, '
                                       f'{window.t_ns.size} samples, U {window.wind_speed_mps!r} from '
                                       f'{window.n_tunnel_states} tunnel states)')
            else:
                self.get_logger().warn(f'trial {row.trial_id}: INVALID: {row.message}')
        for slope in update.slopes:
            self._stamp_of[set_key(slope)] = now
            self.pub_slope.publish(stability_msg(slope, now))
        for key in update.removed:
            self._stamp_of.pop(key, None)
        self._table_dirty |= bool(update.slopes or update.removed)
        wall = time.monotonic()
        if self._table_dirty and wall - self._table_sent >= self.table_period:
            self._publish_table(now)
            self._table_sent, self._table_dirty = wall, False
        for note in self.live.notes:
            self.get_logger().warn(note)
        self.live.notes.clear()

    def _publish_table(self, now: int) -> None:
        msg = StabilityTable()
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(now)
        msg.slopes = [stability_msg(s, self._stamp_of.get(set_key(s), now)) for s in self.live.slopes()]
        self.pub_table.publish(msg)

    # ----- /diagnostics -------------------------------------------------------------------
    def _declare_diagnostics(self) -> None:
        """The diag_* thresholds (read-only: fixed at start) and the /diagnostics timer."""
        d = lambda *a, **k: declare(self, *a, read_only=True, **k)  # noqa: E731
        self.diag_limits = AnalysisLimits(
            lag_warn_trials=d('diag_lag_warn_trials', 2, '/diagnostics WARN when this many ended trials '
                              'are not analysed yet (0 = off)', range=(0, 100000)),
            lag_error_trials=d('diag_lag_error_trials', 10, '/diagnostics ERROR when this many ended '
                               'trials are not analysed yet (0 = off)', range=(0, 100000)),
            lag_warn_s=d('diag_lag_warn_s', 60.0, '/diagnostics WARN when the oldest trial not analysed '
                         'yet ended this long (stamps) before the newest END [s] (0 = off)', range=(0.0, 86400.0)),
            lag_error_s=d('diag_lag_error_s', 300.0, '/diagnostics ERROR at this lag [s] (0 = off)',
                          range=(0.0, 86400.0)),
            late_warn=d('diag_late_warn', 3, '/diagnostics WARN when this many trials of the sweep were '
                        'reduced only after the next trial had ended (0 = off)', range=(0, 100000)),
            invalid_warn=d('diag_invalid_warn', 1, '/diagnostics WARN when this many trials of the sweep '
                           'are invalid (0 = off)', range=(0, 100000)),
            invalid_error=d('diag_invalid_error', 0, '/diagnostics ERROR when this many trials of the '
                            'sweep are invalid (0 = off)', range=(0, 100000)))
        try:
            self.diag_limits.check()
        except ValueError as exc:
            raise ParameterError(f'{self.get_name()}: {exc}') from exc
        diag_period = d('diag_period_s', 1.0, '/diagnostics period [s]', range=(0.1, 60.0))
        self.health = AnalysisTracker()
        self.diag = DiagnosticsPublisher(self, hardware_id='live analysis')
        self.create_timer(diag_period, self._publish_diag)

    def _publish_diag(self) -> None:
        h = assess(self.health.stats, self.diag_limits)
        h.values.update(corrupt_records=self.live.corrupt_records, samples_in=self.live.samples_in,
                        buffered_samples=self.live.buffered_samples(), samples_lost=self.samples_lost,
                        sample_gaps=self.sample_gaps)
        if self.samples_lost:
            h.level = max(h.level, 1)
            h.message += (f'; {self.samples_lost} samples lost in {self.sample_gaps} gap(s): the node fell '
                          'behind /ft/wrench_block')
        self.diag.publish('live analysis', h.level, h.message, h.values)


def main(args=None) -> int:
    return run(AnalysisNode, args=args, events_executor=True)


if __name__ == '__main__':
    raise SystemExit(main())
