"""sweep_node: runs a sweep plan on the rig (action /sweep/run, flap_msgs/RunSweep).

Goal = a plan's YAML text (never a path: the client reads the file); feedback = trial i of N,
spec, state, ETA; result = a summary; cancel = safe stop (wings to zero, wind off, idle).
Services /sweep/pause and /sweep/resume (std_srvs/Trigger: at the next safe point), /sweep/confirm_rig_change (Trigger:
the operator confirms wings on/off or a body swap, rig_mode operator). Publishes
/sweep/events (TrialEvent START/END around each averaging window, ABORT), /sweep/status
(SweepStatus, latched), /rig/description (latched), /motor/heartbeat (the motor lease, and
the fan lease: tunnel_node listens to it too) and /sweep/drift_offsets (DriftOffsets: the offsets
before and after each completed trial).

Crash safety: a trial is journaled completed only once its window is whole: the /ft/status
counters around it show the DAQ streamed throughout (no restart, no stall, at least
min_sample_fraction of the samples), and
(once a recorder is seen, or recorder_confirm required) the recorder confirmed on
/recorder/trials that a closed bag segment holds it; otherwise the trial is redone. A rig node
that comes back with a new publisher (restarted) suspends the sweep once, so the rig is made
safe, re-commanded and re-tared. MAKE_SAFE re-sends the stops until each actuator confirms.

The sequencing lives in the pure flap_sweep.state_machine; flap_sweep.rig_steps carries out each
step and flap_sweep.suspenders decides when to hold the sweep, both reading the rig through
``self.view`` (flap_sweep.rig_view.RigView: the latest messages and their ages) that the
subscriptions here fill; this node is the ROS port of the steps (``cfg``, ``clients``,
``requests``, the window and operator calls). A journal next to the bag
(journal_dir/<sweep_id>.journal.jsonl) lets a rerun with resume skip completed trials.
"""
from __future__ import annotations

import dataclasses
import time
from types import SimpleNamespace
from typing import Optional

from flap_msgs.action import RunSweep
from flap_msgs.msg import (DaqStatus, DriftOffsets, RigDescription, StabilitySlope, SweepStatus, TrialEvent,
                           TrialSpec as TrialSpecMsg, TunnelState, WindowStop, WingState, Wingbeat, WrenchBlock)
from flap_msgs.srv import SetPitch, SetWindSpeed, SetWingbeat
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.rig import Rig
from flap_common.rig_model import effective_rig
from flap_common.ros.rig_model import declare_mounting
from flap_common.ros.inbox import Inbox
from flap_common.ros.lease_id import holder_id
from flap_common.ros import qos
from flap_common.ros.main import run
from flap_common.ros.params import declare
from flap_common.ros.threaded_publisher import ThreadedPublisher
from flap_common.ros.diagnostics import DiagnosticsPublisher
from flap_common.timeutil import ns_to_sec_nanosec, stamp_to_ns
from flap_sweep import phases, rig_view, suspenders, sweep_health
from flap_sweep import state_machine as sm
from flap_sweep import disk_space
from flap_sweep.driver import Driver, SweepRun
from flap_sweep.journal import Journal, completed_ids, journal_path, read_journal
from flap_sweep.phases import Phase
from flap_sweep.plan import PlanError, parse_plan_text
from flap_sweep.recorder_identity import ForgedConfirmation, RecorderIdentity
from flap_sweep.rig_view import RigView
from flap_sweep.window import Window, WindowRule
from flap_sweep.ros.rig_steps import RosRequests, StepConfig
from flap_sweep.trials import TrialSpec, expand

SWEEP_PAUSE = topics.SWEEP_PAUSE
SWEEP_RESUME = topics.SWEEP_RESUME
SWEEP_CONFIRM_RIG = topics.SWEEP_CONFIRM_RIG_CHANGE
RECORDER_TRIALS = topics.RECORDER_TRIALS
# the sweep's lease on the actuators: motor_node (wings) and tunnel_node (fan) both watch it
HEARTBEAT_TOPICS = (topics.MOTOR_HEARTBEAT,)
EVENT_KINDS = {'START': TrialEvent.START, 'END': TrialEvent.END, 'ABORT': TrialEvent.ABORT}
WATCHED_NODES = ((topics.FT_STATUS, 'daq_node'), (topics.MOTOR_STATE, 'motor_node'),
                 (topics.TUNNEL_STATE, 'tunnel_node'))


def spec_to_msg(spec: Optional[TrialSpec], rule: Optional[WindowRule] = None) -> TrialSpecMsg:
    if spec is None:
        return TrialSpecMsg()
    msg = TrialSpecMsg(trial_id=spec.trial_id, body_config=spec.body_config,
                       wings_attached=spec.wings_attached, wind_speed_mps=float(spec.wind_speed_mps),
                       frequency_hz=float(spec.frequency_hz), pitch_rad=float(spec.pitch_rad),
                       n_wingbeats=int(spec.n_wingbeats), duration_s=float(spec.duration_s))
    if rule is not None:
        msg.stop_se_cm, msg.stop_se_moment_nm = float(rule.se_cm), float(rule.se_moment_nm)
        msg.stop_min_wingbeats, msg.stop_max_wingbeats = int(rule.min_wingbeats), int(rule.max_wingbeats)
    return msg


class _Run(SweepRun):
    """One sweep in progress, with its goal and the future its end sets."""

    def __init__(self, sweep_id: str, plan, trials, machine: sm.SweepMachine, journal: Journal,
                 goal_handle) -> None:
        super().__init__(sweep_id, plan, trials, machine, journal)
        self.goal_handle = goal_handle
        self.finished = Future()
        self.stop_reason = ''         # the recorder's disk is full, or the journal cannot be written


class _Log:
    """The node's logger with the driver's method names."""

    def __init__(self, logger) -> None:
        self.debug, self.info, self.warn, self.error = logger.debug, logger.info, logger.warning, logger.error


class _Port:
    """What the step runners see of this node (flap_sweep.rig_steps.StepPort): the rig view, the
    step parameters, the service clients, the ROS requests and the driver's calls."""

    def __init__(self, node: 'SweepNode', clients: SimpleNamespace) -> None:
        self.view, self.cfg, self.clients, self.requests = node.view, node.cfg, clients, RosRequests()
        self.open_window, self.close_window = node.driver.open_window, node.driver.close_window
        self.recorder_expected, self.current_sweep_id = node.recorder_expected, node.current_sweep_id
        self.request_rig_change, self.rig_change_confirmed = node.request_rig_change, node.rig_change_confirmed
        self.warn = node.get_logger().warning
        self._node = node

    def stop_rule(self, spec: TrialSpec) -> Optional[WindowRule]:
        r = self._node.run
        return WindowRule.for_spec(r.plan.stop_rule_for(spec), spec) if r is not None else None


class SweepNode(Node):
    def __init__(self) -> None:
        super().__init__('sweep_node')
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        self.journal_dir = d('journal_dir', 'sweeps', 'directory of the sweep journals '
                             '(<sweep_id>.journal.jsonl); put it next to the bags')
        rig_mode = d('rig_mode', 'sim', 'rig changes (wings on/off, body config): sim = set the '
                     'daq_node sim.* parameters; operator = wait for /sweep/confirm_rig_change',
                     choices=('sim', 'operator'))
        self.daq_node = d('daq_node', 'daq_node', 'name of the DAQ node (its tare and parameter services), '
                          'in this node\'s namespace')
        service_timeout_s = d('service_timeout_s', 10.0, 'longest wait for a service to answer [s]',
                              range=(0.1, 600.0))
        wind_timeout_s = d('wind_timeout_s', 120.0, 'longest wait for the tunnel to reach a '
                           'speed [s]', range=(1.0, 3600.0))
        motor_timeout_s = d('motor_timeout_s', 60.0, 'longest wait for the wingbeat or pitch to '
                            'reach a setpoint [s]', range=(1.0, 3600.0))
        tare_timeout_s = d('tare_timeout_s', 30.0, 'longest wait for a tare [s]', range=(1.0, 600.0))
        self.startup_timeout_s = d('startup_timeout_s', 20.0, 'longest wait at the start of a sweep for '
                                   'the rig nodes (states and services) [s]', range=(0.5, 600.0))
        self.state_stale_s = d('state_stale_s', 3.0, 'motor/tunnel state older than this trips a '
                               'suspender [s]', range=(0.1, 60.0))
        make_safe_timeout_s = d('make_safe_timeout_s', 60.0, 'MAKE_SAFE re-sends the stop commands '
                                'this long until every actuator confirms, then fails the sweep [s]',
                                range=(1.0, 3600.0))
        make_safe_resend_s = d('make_safe_resend_s', 1.0, 'MAKE_SAFE re-sends an unanswered stop '
                               'command this often [s]', range=(0.1, 60.0))
        tare_retries = d('tare_retries', 5, 'a refused tare (e.g. not enough settled samples) is '
                         'asked for this many times in all', range=(1, 100))
        tare_retry_s = d('tare_retry_s', 1.0, 'wait between tare attempts [s]', range=(0.0, 60.0))
        data_timeout_s = d('data_timeout_s', 5.0, 'after END, longest wait for a /ft/status '
                           'stamped after it [s]', range=(0.1, 600.0))
        min_sample_fraction = d('min_sample_fraction', 0.25, 'a window whose /ft/status counters '
                                'grew by less than this fraction of the configured rate is '
                                'incomplete (redone); the recorder checks every sample',
                                range=(0.0, 1.0))
        self.recorder_confirm = d('recorder_confirm', 'auto', 'wait for the recorder to confirm each '
                                  'window is whole in the bag before completing the trial: auto = once '
                                  'a recorder has been seen; required; off', choices=('auto', 'required', 'off'))
        recorder_timeout_s = d('recorder_timeout_s', 15.0, 'longest wait for that confirmation '
                               '(the recorder closes a segment up to roll_timeout_s after END) [s]',
                               range=(0.1, 600.0))
        recorder_catchup_s = d('recorder_catchup_s', 2 * qos.BLOCK_HISTORY_S, 'more wait for it while '
                               'the recorder is behind END and still writing (/recorder/disk '
                               'written_through_ns): it confirms late but loses nothing while its '
                               'backlog fits the block history; 0 = never wait longer [s]',
                               range=(0.0, 600.0))
        hb_rate = d('heartbeat_rate_hz', 10.0, f'{topics.MOTOR_HEARTBEAT} rate (the motor lease) [Hz]',
                    range=(5.0, 100.0))
        tick_rate = d('tick_rate_hz', 50.0, 'state machine poll rate [Hz]', range=(5.0, 500.0))
        self.mounting = declare_mounting(self)     # the rig's configuration, not the plan's
        self.rig_mode = rig_mode
        self.cfg = StepConfig(
            service_timeout_s=service_timeout_s, wind_timeout_s=wind_timeout_s, motor_timeout_s=motor_timeout_s,
            tare_timeout_s=tare_timeout_s, make_safe_timeout_s=make_safe_timeout_s,
            make_safe_resend_s=make_safe_resend_s, tare_retries=tare_retries, tare_retry_s=tare_retry_s,
            data_timeout_s=data_timeout_s, min_sample_fraction=min_sample_fraction,
            recorder_timeout_s=recorder_timeout_s, recorder_catchup_s=recorder_catchup_s,
            rig_mode=rig_mode, block_topic=topics.FT_BLOCK)

        self.pub_events = self.create_publisher(TrialEvent, topics.relative(topics.SWEEP_EVENTS), qos.EVENTS)
        self.pub_status = self.create_publisher(SweepStatus, topics.relative(topics.SWEEP_STATUS), qos.LATCHED)
        self.pub_rig = self.create_publisher(RigDescription, topics.relative(topics.RIG_DESCRIPTION), qos.LATCHED)
        self.pub_heartbeats = [self.create_publisher(Header, topics.relative(t), qos.STATE) for t in HEARTBEAT_TOPICS]
        self.lease_holder_id = holder_id(self)
        self.pub_drift = self.create_publisher(DriftOffsets, topics.relative(topics.SWEEP_DRIFT_OFFSETS), qos.EVENTS)

        # the rig as the sweep sees it: every subscription puts its message here; the steps and
        # the suspenders read it (steady clock for ages, the ROS clock for window stamps)
        self.view = RigView(time.monotonic, self.now_ns)
        self._rig_change_request: Optional[str] = None
        self._rig_change_ok = False
        self.recorder_identity = RecorderIdentity(
            self.resolve_topic_name(declare(self, 'recorder_node', 'recorder_node', 'the recorder whose '
                                            '/recorder/trials confirmations are believed (relative: in '
                                            'this namespace)', read_only=True)))
        self.recorder_seen = False
        self._publisher_gids: dict[str, set[bytes]] = {}

        self.inbox = Inbox(self)    # an undecodable or unusable message is dropped and reported
        self.inbox.subscribe(WingState, topics.relative(topics.MOTOR_STATE), self._on_motor, qos.STATE)
        self.inbox.subscribe(TunnelState, topics.relative(topics.TUNNEL_STATE), self._on_tunnel, qos.STATE)
        self.inbox.subscribe(DaqStatus, topics.relative(topics.FT_STATUS), self._on_ft_status, qos.STATE)
        self.inbox.subscribe(WrenchStamped, topics.relative(topics.FT_TARE_OFFSETS), self._on_offsets, qos.LATCHED)
        self.inbox.subscribe(Wingbeat, topics.relative(topics.MOTOR_WINGBEAT), self._on_wingbeat, qos.EVENTS)
        self.inbox.subscribe(WrenchBlock, topics.relative(topics.FT_BLOCK), self._on_block, qos.blocks(10.0))
        self.inbox.subscribe(StabilitySlope, topics.relative(topics.ANALYSIS_STABILITY), self._on_stability, qos.EVENTS)
        self.inbox.subscribe(WindowStop, topics.relative(topics.ANALYSIS_WINDOW_STOP), self._on_window_stop,
                             qos.EVENTS)
        self.recorder_disk = None       # disk_space.DiskReport from the recorder
        self._disk_progress_refused = False
        self.inbox.subscribe(DiagnosticStatus, topics.relative(topics.RECORDER_DISK), self._on_recorder_disk,
                             QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                        reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.inbox.subscribe(TrialEvent, topics.relative(RECORDER_TRIALS), self._on_recorder_trial,
                             QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                        reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))

        self.cli_wind = self.create_client(SetWindSpeed, topics.relative(topics.TUNNEL_SET_WIND))
        self.cli_pitch = self.create_client(SetPitch, topics.relative(topics.MOTOR_SET_PITCH))
        self.cli_wingbeat = self.create_client(SetWingbeat, topics.relative(topics.MOTOR_SET_WINGBEAT))
        self.cli_stop = self.create_client(Trigger, topics.relative(topics.MOTOR_STOP))
        self.cli_tare = self.create_client(Trigger, f'{self.daq_node}/tare')
        self.cli_daq_params = self.create_client(SetParameters, f'{self.daq_node}/set_parameters')
        self.driver = Driver(None, self, self.state_stale_s)
        self.driver.port = _Port(self, SimpleNamespace(
            wind=self.cli_wind, pitch=self.cli_pitch, wingbeat=self.cli_wingbeat, stop=self.cli_stop,
            tare=self.cli_tare, daq_params=self.cli_daq_params))
        self.log = _Log(self.get_logger())

        self.create_service(Trigger, topics.relative(SWEEP_PAUSE), self._on_pause)
        self.create_service(Trigger, topics.relative(SWEEP_RESUME), self._on_resume)
        self.create_service(Trigger, topics.relative(SWEEP_CONFIRM_RIG), self._on_confirm_rig)
        self._action = ActionServer(self, RunSweep, topics.relative(topics.SWEEP_RUN), self._execute,
                                    goal_callback=self._on_goal, cancel_callback=self._on_cancel)
        self._busy = False
        # events, status, heartbeats and drift offsets are published from threads of their own: a
        # dead or stalled reader (recorder, monitor, a killed motor) never freezes the state
        # machine or the lease. Events are kept (10000 queued, far more than a stall lasts); a
        # lost one would cost its trial only (the recorder confirms every window it holds whole).
        self.pub_events = ThreadedPublisher(self, self.pub_events, capacity=10000)
        self.pub_status = ThreadedPublisher(self, self.pub_status, capacity=100)
        self.pub_heartbeats = [ThreadedPublisher(self, pub, capacity=10) for pub in self.pub_heartbeats]
        self.pub_drift = ThreadedPublisher(self, self.pub_drift, capacity=10000)
        self.create_timer(1.0 / hb_rate, self._heartbeat)
        self.create_timer(1.0 / tick_rate, self._tick)
        self.create_timer(1.0, self._periodic)
        self._publish_status(None)
        self._init_diagnostics()
        self.get_logger().info(f'sweep_node ready: rig_mode {self.rig_mode}, journals in {self.journal_dir}')

    # ------------------------------------------------------------------ what the steps call back (_Port)
    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    @property
    def run(self) -> Optional[_Run]:
        """The sweep in progress (flap_sweep.driver), None when idle."""
        return self.driver.run

    def current_sweep_id(self) -> str:
        return self.run.sweep_id if self.run is not None else ''

    def recorder_expected(self) -> bool:
        """Whether a window must be confirmed by the recorder before its trial completes."""
        if self.recorder_confirm == 'auto':
            return self.recorder_seen
        return self.recorder_confirm == 'required'

    def request_rig_change(self, what: str) -> None:
        self._rig_change_request, self._rig_change_ok = what, False
        self.get_logger().warn(f'OPERATOR: set the rig to {what}, then call {SWEEP_CONFIRM_RIG}')

    def rig_change_confirmed(self) -> bool:
        if self._rig_change_ok:
            self._rig_change_ok = False
            return True
        return False

    # ------------------------------------------------------------------ subscriptions
    def _on_motor(self, msg: WingState) -> None:
        self.view.put(rig_view.MOTOR, msg)

    def _on_tunnel(self, msg: TunnelState) -> None:
        self.view.put(rig_view.TUNNEL, msg)

    def _on_ft_status(self, msg: DaqStatus) -> None:
        self.view.put(rig_view.FT_STATUS, msg)
        self.view.counter.add_status(stamp_to_ns(msg.header.stamp), msg.samples_total, msg.sample_rate_hz,
                                msg.effective_rate_hz)

    def _on_offsets(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        self.view.put(rig_view.TARE_OFFSETS, rig_view.TareOffsets(
            (f.x, f.y, f.z, t.x, t.y, t.z), stamp_to_ns(msg.header.stamp) or self.now_ns()))

    def _on_block(self, msg: WrenchBlock) -> None:
        for capture in self.view.offset_captures:
            capture.add_block(stamp_to_ns(msg.header.stamp), msg.sample_rate_hz,
                              (msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz))

    def _on_wingbeat(self, msg: Wingbeat) -> None:
        window = self.driver.window
        if window is not None:
            self.view.put(rig_view.WINGBEAT, msg)
            window.add_wingbeat(stamp_to_ns(msg.header.stamp))

    def _on_window_stop(self, msg: WindowStop) -> None:
        """The live analysis knows the answer of a window: the RECORD step ends it there."""
        window = self.driver.window
        if window is None or window.spec.trial_id != msg.trial_id or msg.sweep_id != self.current_sweep_id():
            return
        self.view.window_stops[(msg.sweep_id, msg.trial_id)] = rig_view.WindowStop(
            msg.sweep_id, msg.trial_id, stamp_to_ns(msg.header.stamp), int(msg.n_wingbeats), msg.reason,
            float(msg.se), float(msg.se_target), msg.unit)

    def _on_recorder_trial(self, msg: TrialEvent) -> None:
        # only the recorder identified on the graph confirms (a forged confirmation is refused)
        name = self.resolve_topic_name(topics.relative(RECORDER_TRIALS))
        writers = self._recorder_writers()
        key = (msg.sweep_id, msg.spec.trial_id, stamp_to_ns(msg.header.stamp))
        believed, why = self.recorder_identity.check(writers)
        if not believed and self.recorder_identity.restart_in_progress(writers):
            if not self.view.recorder_held:
                self.get_logger().warn(
                    f'{why}; the identified recorder restarted and DDS still lists its dead writer: '
                    f'confirmations are held until the graph shows the new writer alone')
            self.view.recorder_held.add(key)
            return
        if not believed:
            self.inbox.drop(name, 'rejected', ForgedConfirmation(why))
            return
        if why:
            self.get_logger().info(why)
        self.recorder_seen = True
        self.view.recorder_closed.add(key)

    def _recorder_writers(self, topic: str = RECORDER_TRIALS) -> list[tuple[str, str]]:
        """(node's full name, writer gid) of every publisher on ``topic`` (/recorder/trials)."""
        return [(f'{i.node_namespace.rstrip("/")}/{i.node_name}', str(bytes(i.endpoint_gid).hex()))
                for i in self.get_publishers_info_by_topic(topics.relative(topic))]

    def _settle_held_confirmations(self) -> None:
        """Believe or refuse the confirmations held while a restarted recorder's dead writer
        was still on the graph (recorder_identity)."""
        if not self.view.recorder_held:
            return
        writers = self._recorder_writers()
        verdict = self.recorder_identity.settle(writers)
        if verdict is None:
            return
        held, self.view.recorder_held = self.view.recorder_held, set()
        if verdict:
            self.get_logger().info(f'recorder restarted (new writer): identified again; '
                                   f'{len(held)} held confirmation(s) believed')
            self.recorder_seen = True
            self.view.recorder_closed |= held
        else:
            name = self.resolve_topic_name(topics.relative(RECORDER_TRIALS))
            self.recorder_identity.refused += len(held)
            self.inbox.drop(name, 'rejected', ForgedConfirmation(
                f'{len(held)} confirmation(s) held during a presumed recorder restart refused: the '
                'graph settled without a new recorder writer alone'))

    def _on_recorder_disk(self, msg: DiagnosticStatus) -> None:
        self.recorder_disk = disk_space.report_from_msg(msg)
        # progress stretches a window's wait: taken only while the recorder alone publishes it
        # (a stop for a full disk is taken from anyone: stopping is the safe side)
        nodes = {node for node, _ in self._recorder_writers(topics.RECORDER_DISK)}
        if nodes == {self.recorder_identity.expected_node}:
            self.view.recorder_progress.update(self.view.now(), self.recorder_disk.written_through_ns)
        elif not self._disk_progress_refused:
            self._disk_progress_refused = True
            self.get_logger().warn(f'{topics.RECORDER_DISK} has publishers {sorted(nodes)}, not only '
                                   f'{self.recorder_identity.expected_node}: its write progress is not '
                                   'used to wait for a recorder catching up')
        if self.recorder_disk.disk_full and self.run is not None:
            self._stop_for(self.run, self.recorder_disk.message)

    def _stop_for(self, r: _Run, reason: str) -> None:
        """Stop the sweep now (the trial aborted, the rig made safe), ending FAILED with ``reason``."""
        if r.stop_reason or r.machine.done:
            return
        r.stop_reason = reason
        self.get_logger().error(f'STOPPING the sweep: {reason}')
        self._feed(sm.Cancel())

    def _on_stability(self, msg: StabilitySlope) -> None:
        if self.run is not None and self.run.plan.early_stop and msg.se_target_met:
            self._feed(sm.EarlyStop(msg.body_config, msg.wind_speed_mps, msg.frequency_hz))

    # ------------------------------------------------------------------ services
    def _on_pause(self, _req, resp):
        if self.run is None:
            resp.success, resp.message = False, 'no sweep is running'
            return resp
        self._feed(sm.Pause())
        resp.success = True
        resp.message = 'paused' if self.run.machine.phase == Phase.PAUSED else 'pausing at the next safe point (between trials)'
        return resp

    def _on_resume(self, _req, resp):
        if self.run is None:
            resp.success, resp.message = False, 'no sweep is running'
            return resp
        self._feed(sm.Resume())
        resp.success, resp.message = True, 'resumed'
        return resp

    def _on_confirm_rig(self, _req, resp):
        if self._rig_change_request is None:
            resp.success, resp.message = False, 'no rig change is pending'
        else:
            self._rig_change_ok = True
            resp.success, resp.message = True, f'rig change confirmed: {self._rig_change_request}'
            self._rig_change_request = None      # a second confirmation has nothing to confirm
        return resp

    # ------------------------------------------------------------------ action
    def _on_goal(self, _goal) -> GoalResponse:
        if self._busy:
            self.get_logger().warn('goal refused: a sweep is already running (cancel it first)')
            return GoalResponse.REJECT
        self._busy = True
        return GoalResponse.ACCEPT

    def _on_cancel(self, _goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT

    def _refuse(self, goal_handle, message: str, journal: str = '') -> RunSweep.Result:
        self.get_logger().error(message)
        self._busy = False
        goal_handle.abort()
        return RunSweep.Result(success=False, message=message, journal_path=journal)

    async def _execute(self, goal_handle) -> RunSweep.Result:
        try:
            return await self._execute_goal(goal_handle)
        finally:
            self._busy = False

    async def _execute_goal(self, goal_handle) -> RunSweep.Result:
        goal = goal_handle.request
        try:
            if not goal.plan_yaml.strip():
                return self._refuse(goal_handle, 'the goal carries no plan: put the plan\'s YAML text in '
                                                 'plan_yaml (flap-sweep PLAN.yaml reads the file and sends it)')
            plan = parse_plan_text(goal.plan_yaml, 'goal.plan_yaml')
            trials = expand(plan)
        except PlanError as exc:
            return self._refuse(goal_handle, str(exc))
        rig, mounting_warning = effective_rig(plan.rig, plan.rig_sets_mounting, self.mounting)
        if mounting_warning:
            self.get_logger().warning(mounting_warning)
        plan = dataclasses.replace(plan, rig=rig)
        sweep_id = goal.sweep_id or plan.name
        if not all(ch.isalnum() or ch in '-_.' for ch in sweep_id):
            return self._refuse(goal_handle, f'sweep_id {sweep_id!r}: use letters, digits, - _ . only')
        path = journal_path(self.journal_dir, sweep_id)
        missing = await self._wait_for_rig(goal_handle)
        if plan.tare.drift_offsets == 'wind_on' and self.count_publishers(topics.relative(topics.FT_BLOCK)) == 0:
            missing.append(f'no {topics.FT_BLOCK} publisher: tare.drift_offsets wind_on averages it '
                           '(daq_node publishes it)')
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
            return RunSweep.Result(success=False, message='cancelled before the first trial; nothing was moved',
                                   journal_path=str(path))
        if missing:
            return self._refuse(goal_handle, 'the rig is not ready, nothing was moved: ' + '; '.join(missing),
                                str(path))
        done: set[str] = set()
        if goal.resume:
            records, warnings = read_journal(path)
            for w in warnings:
                self.get_logger().warn(w)
            done = completed_ids(records, trials)
        why = disk_space.refusal(self.recorder_disk, sm.SweepMachine(plan, trials, done).eta_s())
        if why:
            return self._refuse(goal_handle, why, str(path))
        try:
            journal = Journal(path)
        except OSError as exc:
            return self._refuse(goal_handle, f'cannot open the journal {path}: {exc}; set journal_dir')
        machine = sm.SweepMachine(plan, trials, done)
        journal.sweep_started(sweep_id, plan.name, plan.digest, len(trials), bool(goal.resume), len(done))
        self.driver.run = r = _Run(sweep_id, plan, trials, machine, journal, goal_handle)
        self._diag_begin(r)
        self._publish_rig(plan.rig_or_default)
        self.get_logger().info(f'sweep {sweep_id}: {len(trials)} trials, {len(done)} already completed '
                               f'(journal {path})')
        self._feed(sm.Start())
        try:
            await r.finished
            if machine.phase == Phase.FAILED and plan.wind_off_at_end:
                await self._wind_off_after_failure()
        finally:
            result = self._result(r)
            journal.sweep_finished(result.success, result.message, n_completed=result.n_completed,
                                   n_failed=result.n_failed, n_skipped=result.n_skipped)
            journal.close()
            self.driver.run = None
            self._busy = False
            self._publish_status(None, final=r)
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        self.get_logger().info(f'sweep {sweep_id}: {result.message}')
        return result

    async def _wait_for_rig(self, goal_handle) -> list[str]:
        """Wait (a bounded time) for the states and services a sweep needs; list what is missing."""
        deadline = time.monotonic() + self.startup_timeout_s
        while not goal_handle.is_cancel_requested:
            missing = []
            if self.count_publishers(topics.relative(RECORDER_TRIALS)) > 0:
                self.recorder_seen = True
            for name, topic in (('/ft/status (daq_node)', rig_view.FT_STATUS),
                                ('/motor/state (motor_node)', rig_view.MOTOR),
                                ('/tunnel/state (tunnel_node)', rig_view.TUNNEL)):
                if self.view.age(topic) is None:
                    missing.append(f'no {name}')
            clients = [self.cli_wind, self.cli_pitch, self.cli_wingbeat, self.cli_stop, self.cli_tare]
            if self.rig_mode == 'sim':
                clients.append(self.cli_daq_params)
            missing += [f'service {c.srv_name} missing' for c in clients if not c.service_is_ready()]
            for topic in (topics.FT_STATUS, topics.MOTOR_STATE, topics.TUNNEL_STATE):
                n = self.count_publishers(topics.relative(topic))
                if n > 1:
                    missing.append(f'{n} publishers on {topic}: two rigs on one ROS domain? '
                                   '(give each rig its own namespace, __ns:=/rig1, or ROS_DOMAIN_ID)')
            if not missing or time.monotonic() > deadline:
                return missing
            await self._sleep(0.1)
        return []

    async def _wind_off_after_failure(self, timeout_s: float = 15.0) -> None:
        """A failed sweep (e.g. a MAKE_SAFE the motor never confirmed) still turns the fan off."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ts = self.view.tunnel
            if ts is not None and ts.wind_speed_setpoint_mps == 0.0 and self.view.age(rig_view.TUNNEL) < 1.0:
                return
            if self.cli_wind.service_is_ready():
                self.cli_wind.call_async(SetWindSpeed.Request(wind_speed_mps=0.0))
            await self._sleep(1.0)
        self._diag_fan_unconfirmed = True
        self.get_logger().error('the sweep failed and the tunnel did not confirm 0 m/s: CHECK THE FAN '
                                '(its lease stops it once the sweep heartbeat lapses)')

    async def _sleep(self, seconds: float) -> None:
        future = Future()
        timer = None

        def fire():
            timer.cancel()
            if not future.done():
                future.set_result(True)
        timer = self.create_timer(seconds, fire)
        await future
        self.destroy_timer(timer)

    def _result(self, r: _Run) -> RunSweep.Result:
        m, c = r.machine, r.machine.counts
        res = m.result or sm.Finished(False, 'the sweep ended without a result')
        if r.stop_reason:
            res = sm.Finished(False, f'STOPPED: {r.stop_reason}; {res.message}')
        return RunSweep.Result(success=res.success, message=res.message, n_trials=len(r.trials),
                               n_completed=c.completed, n_skipped=c.skipped + c.early_stopped,
                               n_failed=c.failed, journal_path=str(r.journal.path))

    # ------------------------------------------------------------------ the driver's shell (flap_sweep.driver.Shell)
    def _feed(self, event) -> None:
        self.driver.feed(event)

    def _tick(self) -> None:
        r = self.run
        if r is not None:
            if r.journal.error:
                self._stop_for(r, r.journal.error)
            self.driver.tick(r.goal_handle.is_cancel_requested)

    def publish_event(self, kind: str, spec: TrialSpec, stamp_ns: int, window: Optional[Window] = None) -> None:
        self._publish_event(EVENT_KINDS[kind], spec, stamp_ns, window)

    def publish_drift(self, r: _Run, e: sm.TrialCompleted) -> None:
        self._publish_drift(r, e)

    def publish_status(self, r: _Run) -> None:
        self._publish_status(r)

    def finished(self, r: _Run, result: sm.Finished) -> None:
        if not r.finished.done():
            r.finished.set_result(result)

    # ------------------------------------------------------------------ publishing
    def _heartbeat(self) -> None:
        """The motor lease, held only while a sweep runs: an idle sweep node must never keep
        the wings of another client alive (the watchdog stops them when that client dies)."""
        if self.run is None:
            return
        msg = Header(frame_id=self.lease_holder_id)    # the motor and the fan follow one holder
        msg.stamp = self.get_clock().now().to_msg()
        for pub in self.pub_heartbeats:
            pub.publish(msg)
        self._diag_gap.beat(time.monotonic())

    def _publish_event(self, kind: int, spec: TrialSpec, stamp_ns: int, window: Optional[Window] = None) -> None:
        rule = window.rule if window is not None else None
        msg = TrialEvent(event=kind, sweep_id=self.run.sweep_id if self.run else '', spec=spec_to_msg(spec, rule))
        if kind == TrialEvent.END and window is not None and window.end_reason:
            msg.end_reason, msg.end_wingbeats = window.end_reason, int(window.end_wingbeats)
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(stamp_ns)
        msg.header.frame_id = topics.FT_FRAME
        self.pub_events.publish(msg)

    def _publish_drift(self, r: _Run, e: sm.TrialCompleted) -> None:
        """The offsets that bracketed the trial, for the bag (flap_analysis.drift_correction)."""
        b = e.outcome.get('offsets')
        if not b:
            return
        msg = DriftOffsets(sweep_id=r.sweep_id, trial_id=e.spec.trial_id, method=b['method'],
                           correct=b['correct'], accepted=bool(e.outcome.get('accepted', True)),
                           before_ns=int(b['before_ns'] or 0), before=[float(x) for x in b['before']],
                           after_ns=int(b['after_ns'] or 0), after=[float(x) for x in b['after']])
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = topics.FT_FRAME
        self.pub_drift.publish(msg)

    def _publish_rig(self, rig: Rig) -> None:
        ft = self.view.ft_status
        serial = ft.sensor_serial if ft and ft.sensor_serial else rig.sensor_serial
        self.pub_rig.publish(RigDescription(
            chord_m=rig.chord_m, span_m=rig.span_m, tip_radius_m=rig.tip_radius_m,
            amplitude_rad=rig.amplitude_rad, wing_area_m2=rig.wing_area_m2,
            le_offset_m=rig.le_offset_m, sensor_serial=serial,
            sensor_rpy_rad=[float(v) for v in rig.sensor_rpy_rad]))

    def _periodic(self) -> None:
        if self.count_publishers(topics.relative(RECORDER_TRIALS)) > 0:
            self.recorder_seen = True
        self._settle_held_confirmations()
        self._watch_restarts()
        if self.run is not None:
            self._publish_status(self.run)

    def _watch_restarts(self) -> None:
        """A rig node that comes back with a new publisher lost its state (the DAQ its tare, the
        motor its pitch): suspend once, so the rig is made safe, re-commanded and re-tared."""
        for topic, name in WATCHED_NODES:
            gids = {bytes(i.endpoint_gid) for i in self.get_publishers_info_by_topic(topics.relative(topic))}
            known = self._publisher_gids.setdefault(topic, set())
            new = gids - known
            known |= gids
            if new and len(known) > len(new) and self.run is not None and not self.run.machine.done:
                reason = suspenders.restarted(name)
                self.get_logger().error(f'SUSPENDED: {reason}')
                self.driver.suspend(reason)        # the next suspender check clears it

    def _publish_status(self, r: Optional[_Run], final: Optional[_Run] = None) -> None:
        msg = self._status_msg(r or final)
        self.pub_status.publish(msg)
        if r is not None:
            fb = RunSweep.Feedback(trial_index=msg.trial_index, n_trials=msg.n_trials, spec=msg.spec,
                                   state=msg.state, eta_s=msg.eta_s)
            r.goal_handle.publish_feedback(fb)

    def _status_msg(self, src: Optional[_Run]) -> SweepStatus:
        msg = SweepStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        if src is None:
            msg.state = str(phases.STATUS[Phase.IDLE])
            return msg
        m = src.machine
        spec = m.current or (m.queue[0] if m.queue else None)
        msg.sweep_id = src.sweep_id
        msg.state = m.state
        msg.trial_index = min(m.trial_index, max(len(src.trials) - 1, 0))
        msg.n_trials = len(src.trials)
        msg.n_completed = m.n_done
        msg.spec = spec_to_msg(spec)
        msg.eta_s = float(m.eta_s())
        msg.paused = m.pause_requested or m.phase == Phase.PAUSED
        msg.suspend_reason = '; '.join(m.suspend_reasons)
        return msg

    # ------------------------------------------------------------------ /diagnostics
    def _init_diagnostics(self) -> None:
        """/diagnostics 'sweep': state, trial i/N, redone and failed trials, lease, ETA
        (levels from the pure flap_sweep.sweep_health)."""
        d = lambda *a, **k: declare(self, *a, read_only=True, **k)  # noqa: E731
        self._diag_limits = sweep_health.SweepLimits(heartbeat_gap_warn_s=d(
            'diag_heartbeat_gap_warn_s', 0.5, '/diagnostics WARN when the lease heartbeats of a running '
            'sweep are this far apart (the node is starved; the motor watchdog stops the wings at its '
            'watchdog_timeout_s) [s]', range=(0.05, 60.0)))
        period = d('diag_period_s', 1.0, '/diagnostics period [s]', range=(0.1, 60.0))
        self._diag_gap = sweep_health.GapMeter()
        self._diag_last: Optional[_Run] = None       # the current sweep, else the last one
        self._diag_fan_unconfirmed = False
        self.diag = DiagnosticsPublisher(self, hardware_id='sweep')
        self.create_timer(period, self._publish_diag)

    def _diag_begin(self, r: _Run) -> None:
        self._diag_last, self._diag_fan_unconfirmed = r, False
        self._diag_gap.reset()

    def _publish_diag(self) -> None:
        last = self.run or self._diag_last
        running = self.run is not None
        gap = self._diag_gap.take(time.monotonic()) if running else None
        snap = sweep_health.snapshot(
            last.machine if last else None, last.sweep_id if last else '', running,
            rig_change_pending=self._rig_change_request if running else None, heartbeat_gap_s=gap,
            heartbeat_subscribers=sum(p.get_subscription_count() for p in self.pub_heartbeats),
            fan_unconfirmed=self._diag_fan_unconfirmed)
        h = sweep_health.assess(snap, self._diag_limits)
        self.diag.publish('sweep', h.level, h.message, h.values)

    # ------------------------------------------------------------------ shutdown
    def safe_shutdown(self, executor) -> None:
        """Stop the wings (and the wind, if the plan says so) before the process exits."""
        try:
            self._safe_shutdown(executor)
        finally:
            for pub in (self.pub_events, self.pub_drift, self.pub_status, *self.pub_heartbeats):
                pub.close(drain_s=1.0)

    def _safe_shutdown(self, executor) -> None:
        r = self.run
        if r is None:
            return
        log = self.get_logger()
        log.warn('shutdown during a sweep: stopping the wings')
        self.driver.abort_open_window()
        futures = []
        if self.cli_stop.service_is_ready():
            futures.append(self.cli_stop.call_async(Trigger.Request()))
        if r.plan.wind_off_at_end and self.cli_wind.service_is_ready():
            futures.append(self.cli_wind.call_async(SetWindSpeed.Request(wind_speed_mps=0.0)))
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not all(f.done() for f in futures):
            executor.spin_once(timeout_sec=0.05)
        stopped = bool(futures) and all(f.done() and f.result().success for f in futures)
        if not stopped:
            log.error('shutdown: the stop was not confirmed; the motor watchdog stops the wings '
                      'when the heartbeat lapses. CHECK THE RIG')
        try:
            r.journal.sweep_finished(False, 'sweep_node shut down during the sweep')
            r.journal.close()
        except (OSError, ValueError):
            pass
        # the last word on the latched status: a monitor (and the recorder's drain) must not be
        # left with the RECORD of a sweep that no longer runs
        msg = self._status_msg(r)
        msg.state = str(phases.STATUS[Phase.CANCELLED])
        msg.paused = False
        msg.suspend_reason = (f'sweep_node shut down during the sweep after {msg.n_completed} of '
                              f'{msg.n_trials} trials: '
                              + ('the wings were stopped' if stopped else
                                 'the stop was not confirmed, CHECK THE RIG')
                              + '; run the plan again with resume to complete it')
        self.pub_status.publish(msg)


def main(args=None) -> int:
    return run(SweepNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
