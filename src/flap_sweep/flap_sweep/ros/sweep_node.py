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

The sequencing lives in the pure flap_sweep.state_machine; flap_sweep.ros.rig_steps carries
out each step; flap_sweep.suspenders decides when to hold the sweep. A journal next to the bag
(journal_dir/<sweep_id>.journal.jsonl) lets a rerun with resume skip completed trials.
"""
from __future__ import annotations

import time
from typing import Optional

from flap_msgs.action import RunSweep
from flap_msgs.msg import (DaqStatus, DriftOffsets, RigDescription, StabilitySlope, SweepStatus, TrialEvent,
                           TrialSpec as TrialSpecMsg, TunnelState, WingState, Wingbeat, WrenchBlock)
from flap_msgs.srv import SetPitch, SetWindSpeed, SetWingbeat
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.rig import Rig
from flap_common.ros.inbox import Inbox
from flap_common.ros.lease_id import holder_id
from flap_common.ros import qos
from flap_common.ros.main import run
from flap_common.ros.params import declare
from flap_common.ros.threaded_publisher import ThreadedPublisher
from flap_common.ros.diagnostics import DiagnosticsPublisher
from flap_common.timeutil import ns_to_sec_nanosec, stamp_to_ns
from flap_sweep import state_machine as sm
from flap_sweep import sweep_health
from flap_sweep.journal import Journal, completed_ids, journal_path, read_journal
from flap_sweep.plan import PlanError, parse_plan_text
from flap_sweep.recorder_identity import ForgedConfirmation, RecorderIdentity
from flap_sweep.ros.rig_steps import StepError, run_step
from flap_sweep.suspenders import RigSnapshot, tripped
from flap_sweep.trials import TrialSpec, expand
from flap_sweep.window import SampleCounter, Window

SWEEP_PAUSE = topics.SWEEP_PAUSE
SWEEP_RESUME = topics.SWEEP_RESUME
SWEEP_CONFIRM_RIG = topics.SWEEP_CONFIRM_RIG_CHANGE
RECORDER_TRIALS = topics.RECORDER_TRIALS
# the sweep's lease on the actuators: motor_node (wings) and tunnel_node (fan) both watch it
HEARTBEAT_TOPICS = (topics.MOTOR_HEARTBEAT,)
WATCHED_NODES = ((topics.FT_STATUS, 'daq_node'), (topics.MOTOR_STATE, 'motor_node'),
                 (topics.TUNNEL_STATE, 'tunnel_node'))


def spec_to_msg(spec: Optional[TrialSpec]) -> TrialSpecMsg:
    if spec is None:
        return TrialSpecMsg()
    return TrialSpecMsg(trial_id=spec.trial_id, body_config=spec.body_config,
                        wings_attached=spec.wings_attached, wind_speed_mps=float(spec.wind_speed_mps),
                        frequency_hz=float(spec.frequency_hz), pitch_rad=float(spec.pitch_rad),
                        n_wingbeats=int(spec.n_wingbeats), duration_s=float(spec.duration_s))


class _Run:
    """One sweep in progress."""

    def __init__(self, sweep_id: str, plan, trials, machine: sm.SweepMachine, journal: Journal,
                 goal_handle) -> None:
        self.sweep_id = sweep_id
        self.plan = plan
        self.trials = trials
        self.machine = machine
        self.journal = journal
        self.goal_handle = goal_handle
        self.finished = Future()
        self.runner = None           # generator of the current step
        self.runner_seq = 0
        self.cancel_sent = False
        self.suspended = False
        self.started_windows: set[str] = set()
        self.last_state = ''


class SweepNode(Node):
    def __init__(self) -> None:
        super().__init__('sweep_node')
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        self.journal_dir = d('journal_dir', 'sweeps', 'directory of the sweep journals '
                             '(<sweep_id>.journal.jsonl); put it next to the bags')
        self.rig_mode = d('rig_mode', 'sim', 'rig changes (wings on/off, body config): sim = set the '
                          'daq_node sim.* parameters; operator = wait for /sweep/confirm_rig_change',
                          choices=('sim', 'operator'))
        self.daq_node = d('daq_node', 'daq_node', 'name of the DAQ node (its tare and parameter services), '
                          'in this node\'s namespace')
        self.service_timeout_s = d('service_timeout_s', 10.0, 'longest wait for a service to answer [s]',
                                   range=(0.1, 600.0))
        self.wind_timeout_s = d('wind_timeout_s', 120.0, 'longest wait for the tunnel to reach a '
                                'speed [s]', range=(1.0, 3600.0))
        self.motor_timeout_s = d('motor_timeout_s', 60.0, 'longest wait for the wingbeat or pitch to '
                                 'reach a setpoint [s]', range=(1.0, 3600.0))
        self.tare_timeout_s = d('tare_timeout_s', 30.0, 'longest wait for a tare [s]', range=(1.0, 600.0))
        self.startup_timeout_s = d('startup_timeout_s', 20.0, 'longest wait at the start of a sweep for '
                                   'the rig nodes (states and services) [s]', range=(0.5, 600.0))
        self.state_stale_s = d('state_stale_s', 3.0, 'motor/tunnel state older than this trips a '
                               'suspender [s]', range=(0.1, 60.0))
        self.make_safe_timeout_s = d('make_safe_timeout_s', 60.0, 'MAKE_SAFE re-sends the stop commands '
                                     'this long until every actuator confirms, then fails the sweep [s]',
                                     range=(1.0, 3600.0))
        self.make_safe_resend_s = d('make_safe_resend_s', 1.0, 'MAKE_SAFE re-sends an unanswered stop '
                                    'command this often [s]', range=(0.1, 60.0))
        self.tare_retries = d('tare_retries', 5, 'a refused tare (e.g. not enough settled samples) is '
                              'asked for this many times in all', range=(1, 100))
        self.tare_retry_s = d('tare_retry_s', 1.0, 'wait between tare attempts [s]', range=(0.0, 60.0))
        self.data_timeout_s = d('data_timeout_s', 5.0, 'after END, longest wait for a /ft/status '
                                'stamped after it [s]', range=(0.1, 600.0))
        self.min_sample_fraction = d('min_sample_fraction', 0.25, 'a window whose /ft/status counters '
                                     'grew by less than this fraction of the configured rate is '
                                     'incomplete (redone); the recorder checks every sample',
                                     range=(0.0, 1.0))
        self.recorder_confirm = d('recorder_confirm', 'auto', 'wait for the recorder to confirm each '
                                  'window is whole in the bag before completing the trial: auto = once '
                                  'a recorder has been seen; required; off', choices=('auto', 'required', 'off'))
        self.recorder_timeout_s = d('recorder_timeout_s', 15.0, 'longest wait for that confirmation '
                                    '(the recorder closes a segment up to roll_timeout_s after END) [s]',
                                    range=(0.1, 600.0))
        hb_rate = d('heartbeat_rate_hz', 10.0, f'{topics.MOTOR_HEARTBEAT} rate (the motor lease) [Hz]',
                    range=(5.0, 100.0))
        tick_rate = d('tick_rate_hz', 50.0, 'state machine poll rate [Hz]', range=(5.0, 500.0))

        self.pub_events = self.create_publisher(TrialEvent, topics.relative(topics.SWEEP_EVENTS), qos.EVENTS)
        self.pub_status = self.create_publisher(SweepStatus, topics.relative(topics.SWEEP_STATUS), qos.LATCHED)
        self.pub_rig = self.create_publisher(RigDescription, topics.relative(topics.RIG_DESCRIPTION), qos.LATCHED)
        self.pub_heartbeats = [self.create_publisher(Header, topics.relative(t), qos.STATE) for t in HEARTBEAT_TOPICS]
        self.lease_holder_id = holder_id(self)
        self.pub_drift = self.create_publisher(DriftOffsets, topics.relative(topics.SWEEP_DRIFT_OFFSETS), qos.EVENTS)

        self.motor_state: Optional[WingState] = None
        self.motor_time = 0.0
        self.tunnel_state: Optional[TunnelState] = None
        self.tunnel_time = 0.0
        self.ft_status: Optional[DaqStatus] = None
        self.ft_time = 0.0
        self.offsets: list[float] = [0.0] * 6
        self.offsets_time = 0.0
        self.offsets_stamp_ns: Optional[int] = None
        self.offset_captures: list = []      # wind-on offsets being taken (rig_steps.wind_on_offsets)
        self.block_topic = topics.FT_BLOCK
        self.last_wingbeat_time = 0.0
        self.window: Optional[Window] = None
        self._rig_change_request: Optional[str] = None
        self._rig_change_ok = False
        self.counter = SampleCounter()
        self.recorder_closed: set[tuple[str, str, int]] = set()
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

        self.create_service(Trigger, topics.relative(SWEEP_PAUSE), self._on_pause)
        self.create_service(Trigger, topics.relative(SWEEP_RESUME), self._on_resume)
        self.create_service(Trigger, topics.relative(SWEEP_CONFIRM_RIG), self._on_confirm_rig)
        self._action = ActionServer(self, RunSweep, topics.relative(topics.SWEEP_RUN), self._execute,
                                    goal_callback=self._on_goal, cancel_callback=self._on_cancel)
        self.run: Optional[_Run] = None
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

    # ------------------------------------------------------------------ helpers for rig_steps
    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def open_window(self, window: Window) -> None:
        self.window = window
        self.last_wingbeat_time = time.monotonic()
        if self.run is not None:
            self.run.started_windows.add(window.spec.trial_id)
        self._publish_event(TrialEvent.START, window.spec, window.start_ns)

    def close_window(self, window: Window) -> None:
        self._publish_event(TrialEvent.END, window.spec, window.end_ns)
        self.window = None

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
        self.motor_state, self.motor_time = msg, time.monotonic()

    def _on_tunnel(self, msg: TunnelState) -> None:
        self.tunnel_state, self.tunnel_time = msg, time.monotonic()

    def _on_ft_status(self, msg: DaqStatus) -> None:
        self.ft_status, self.ft_time = msg, time.monotonic()
        self.counter.add_status(stamp_to_ns(msg.header.stamp), msg.samples_total, msg.sample_rate_hz,
                                msg.effective_rate_hz)

    def _on_offsets(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        self.offsets = [f.x, f.y, f.z, t.x, t.y, t.z]
        self.offsets_time = time.monotonic()
        self.offsets_stamp_ns = stamp_to_ns(msg.header.stamp) or self.now_ns()

    def _on_block(self, msg: WrenchBlock) -> None:
        for capture in self.offset_captures:
            capture.add_block(stamp_to_ns(msg.header.stamp), msg.sample_rate_hz,
                              (msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz))

    def _on_wingbeat(self, msg: Wingbeat) -> None:
        if self.window is not None:
            self.last_wingbeat_time = time.monotonic()
            self.window.add_wingbeat(stamp_to_ns(msg.header.stamp))

    def _on_recorder_trial(self, msg: TrialEvent) -> None:
        # only the recorder identified on the graph confirms (a forged confirmation is refused)
        name = self.resolve_topic_name(topics.relative(RECORDER_TRIALS))
        writers = [(f'{i.node_namespace.rstrip("/")}/{i.node_name}', str(bytes(i.endpoint_gid).hex()))
                   for i in self.get_publishers_info_by_topic(topics.relative(RECORDER_TRIALS))]
        believed, why = self.recorder_identity.check(writers)
        if not believed:
            self.inbox.drop(name, 'rejected', ForgedConfirmation(why))
            return
        if why:
            self.get_logger().info(why)
        self.recorder_seen = True
        self.recorder_closed.add((msg.sweep_id, msg.spec.trial_id, stamp_to_ns(msg.header.stamp)))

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
        resp.message = 'paused' if self.run.machine.phase == 'PAUSED' else 'pausing at the next safe point (between trials)'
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
        try:
            journal = Journal(path)
        except OSError as exc:
            return self._refuse(goal_handle, f'cannot open the journal {path}: {exc}; set journal_dir')
        machine = sm.SweepMachine(plan, trials, done)
        journal.sweep_started(sweep_id, plan.name, plan.digest, len(trials), bool(goal.resume), len(done))
        self.run = r = _Run(sweep_id, plan, trials, machine, journal, goal_handle)
        self._diag_begin(r)
        self._publish_rig(plan.rig_or_default)
        self.get_logger().info(f'sweep {sweep_id}: {len(trials)} trials, {len(done)} already completed '
                               f'(journal {path})')
        self._feed(sm.Start())
        try:
            await r.finished
            if machine.phase == 'FAILED' and plan.wind_off_at_end:
                await self._wind_off_after_failure()
        finally:
            result = self._result(r)
            journal.sweep_finished(result.success, result.message, n_completed=result.n_completed,
                                   n_failed=result.n_failed, n_skipped=result.n_skipped)
            journal.close()
            self.run = None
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
            for name, t in (('/ft/status (daq_node)', self.ft_time), ('/motor/state (motor_node)', self.motor_time),
                            ('/tunnel/state (tunnel_node)', self.tunnel_time)):
                if t == 0.0:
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
            ts = self.tunnel_state
            if ts is not None and ts.wind_speed_setpoint_mps == 0.0 and time.monotonic() - self.tunnel_time < 1.0:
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
        return RunSweep.Result(success=res.success, message=res.message, n_trials=len(r.trials),
                               n_completed=c.completed, n_skipped=c.skipped + c.early_stopped,
                               n_failed=c.failed, journal_path=str(r.journal.path))

    # ------------------------------------------------------------------ the driver
    def _feed(self, event) -> None:
        r = self.run
        if r is None:
            return
        self._apply(r, r.machine.handle(event))

    def _apply(self, r: _Run, effects: list) -> None:
        new_step = False
        for e in effects:
            if isinstance(e, sm.Do):
                if r.runner is not None:
                    r.runner.close()
                r.runner, r.runner_seq = run_step(self, e.step), e.seq
                new_step = True
                self.get_logger().debug(f'step {e.seq}: {e.step}')
            elif isinstance(e, sm.TrialStarted):
                r.started_windows.discard(e.spec.trial_id)
                r.journal.trial_started(e.spec, e.attempt)
                self.get_logger().info(f'trial {r.machine.trial_index + 1}/{len(r.trials)} '
                                       f'(attempt {e.attempt}): {e.spec.describe()}')
            elif isinstance(e, sm.TrialCompleted):
                r.journal.trial_completed(e.spec, e.outcome)
                self._publish_drift(r, e)
            elif isinstance(e, sm.TrialAborted):
                r.journal.trial_aborted(e.spec, e.reason, e.final)
                self.get_logger().warn(f'trial {e.spec.trial_id} aborted: {e.reason}')
            elif isinstance(e, sm.TrialSkipped):
                r.journal.trial_skipped(e.spec, e.reason)
            elif isinstance(e, sm.AbortWindow):
                if self.window is not None and self.window.spec.trial_id == e.spec.trial_id:
                    self.window = None
                if e.spec.trial_id in r.started_windows:
                    r.started_windows.discard(e.spec.trial_id)
                    self._publish_event(TrialEvent.ABORT, e.spec, self.now_ns())
            elif isinstance(e, sm.Finished):
                if r.runner is not None:
                    r.runner.close()
                    r.runner = None
                if not r.finished.done():
                    r.finished.set_result(e)
                new_step = False
        self._status_if_changed(r)
        if new_step:
            self._poll_runner(r)          # start the step now, not at the next tick

    def _tick(self) -> None:
        r = self.run
        if r is None:
            return
        if r.goal_handle.is_cancel_requested and not r.cancel_sent:
            r.cancel_sent = True
            self._feed(sm.Cancel())
        self._check_suspenders(r)
        self._poll_runner(r)

    def _poll_runner(self, r: _Run) -> None:
        """Advance the current step's generator once; feed its completion to the machine."""
        if r.runner is None or r.machine.done:
            return
        runner, seq = r.runner, r.runner_seq
        try:
            next(runner)
        except StopIteration as stop:
            if r.runner is runner:
                r.runner = None
                self._feed(sm.StepDone(seq, stop.value))
        except StepError as exc:
            if r.runner is runner:
                r.runner = None
                self.get_logger().error(f'step failed: {exc}')
                self._feed(sm.StepFailed(seq, str(exc)))

    def _check_suspenders(self, r: _Run) -> None:
        m = r.machine
        if m.done or m.phase in ('IDLE', 'STOPPING', 'STOPPING_FAILED'):
            return
        now = time.monotonic()
        age = lambda t: None if t == 0.0 else now - t  # noqa: E731
        ft, ms, ts = self.ft_status, self.motor_state, self.tunnel_state
        gap, period = None, 0.0
        if self.window is not None and not self.window.spec.gliding and m.recording:
            gap, period = now - self.last_wingbeat_time, 1.0 / self.window.spec.frequency_hz
        snap = RigSnapshot(
            ft_status_age_s=age(self.ft_time), ft_ok=ft.ok if ft else True,
            ft_saturated=ft.saturated if ft else False, ft_message=ft.message if ft else '',
            tunnel_age_s=age(self.tunnel_time), wind_speed_mps=ts.wind_speed_mps if ts else 0.0,
            motor_age_s=age(self.motor_time), motor_mode=ms.mode if ms else 0,
            motor_fault=ms.fault if ms else '', wind_hold_mps=m.wind_hold_mps,
            wingbeat_gap_s=gap, wingbeat_period_s=period)
        reasons = tripped(snap, r.plan.suspenders, self.state_stale_s)
        if reasons and (not r.suspended or reasons != m.suspend_reasons):
            if not r.suspended:
                self.get_logger().error('SUSPENDED: ' + '; '.join(reasons))
            r.suspended = True
            self._feed(sm.Suspend(reasons))
        elif not reasons and r.suspended:
            r.suspended = False
            self.get_logger().info(f'suspenders clear: resuming after {r.plan.settle.resume_s:g} s')
            self._feed(sm.Clear())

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

    def _publish_event(self, kind: int, spec: TrialSpec, stamp_ns: int) -> None:
        msg = TrialEvent(event=kind, sweep_id=self.run.sweep_id if self.run else '', spec=spec_to_msg(spec))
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
        serial = self.ft_status.sensor_serial if self.ft_status and self.ft_status.sensor_serial else rig.sensor_serial
        self.pub_rig.publish(RigDescription(
            chord_m=rig.chord_m, span_m=rig.span_m, tip_radius_m=rig.tip_radius_m,
            amplitude_rad=rig.amplitude_rad, wing_area_m2=rig.wing_area_m2,
            le_offset_m=rig.le_offset_m, sensor_serial=serial,
            sensor_rpy_rad=[float(v) for v in rig.sensor_rpy_rad]))

    def _status_if_changed(self, r: _Run) -> None:
        if r.machine.state != r.last_state:
            r.last_state = r.machine.state
            self._publish_status(r)

    def _periodic(self) -> None:
        if self.count_publishers(topics.relative(RECORDER_TRIALS)) > 0:
            self.recorder_seen = True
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
                reason = f'{name} restarted: re-commanding the rig and re-taring'
                self.get_logger().error(f'SUSPENDED: {reason}')
                self.run.suspended = True          # the next suspender check clears it
                self._feed(sm.Suspend((reason,)))

    def _publish_status(self, r: Optional[_Run], final: Optional[_Run] = None) -> None:
        msg = SweepStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        src = r or final
        if src is None:
            msg.state = 'IDLE'
            self.pub_status.publish(msg)
            return
        m = src.machine
        spec = m.current or (m.queue[0] if m.queue else None)
        msg.sweep_id = src.sweep_id
        msg.state = m.state
        msg.trial_index = min(m.trial_index, max(len(src.trials) - 1, 0))
        msg.n_trials = len(src.trials)
        msg.n_completed = m.n_done
        msg.spec = spec_to_msg(spec)
        msg.eta_s = float(m.eta_s())
        msg.paused = m.pause_requested or m.phase == 'PAUSED'
        msg.suspend_reason = '; '.join(m.suspend_reasons)
        self.pub_status.publish(msg)
        if r is not None:
            fb = RunSweep.Feedback(trial_index=msg.trial_index, n_trials=msg.n_trials, spec=msg.spec,
                                   state=msg.state, eta_s=msg.eta_s)
            r.goal_handle.publish_feedback(fb)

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
        if self.window is not None:
            self._publish_event(TrialEvent.ABORT, self.window.spec, self.now_ns())
            self.window = None
        futures = []
        if self.cli_stop.service_is_ready():
            futures.append(self.cli_stop.call_async(Trigger.Request()))
        if r.plan.wind_off_at_end and self.cli_wind.service_is_ready():
            futures.append(self.cli_wind.call_async(SetWindSpeed.Request(wind_speed_mps=0.0)))
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not all(f.done() for f in futures):
            executor.spin_once(timeout_sec=0.05)
        if not futures or not all(f.done() for f in futures):
            log.error('shutdown: the stop was not confirmed; the motor watchdog stops the wings '
                      'when the heartbeat lapses. CHECK THE RIG')
        try:
            r.journal.sweep_finished(False, 'sweep_node shut down during the sweep')
            r.journal.close()
        except (OSError, ValueError):
            pass


def main(args=None) -> int:
    return run(SweepNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
