"""motor_node: wingbeat motor and pitch arm (backend sim | galil).

Services: /motor/set_wingbeat, /motor/set_pitch (accept or refuse at once), /motor/stop,
/motor/estop (latches ESTOP), /motor/reset (clears FAULT/ESTOP once the wings stand still).
Topics: /motor/wingbeat (one per wingbeat, stamp = top-of-stroke instant), /motor/state
(WingState at state_rate_hz), /diagnostics. Subscribes /motor/heartbeat (std_msgs/Header,
QoS STATE): the lease a commanding client must renew while the wings flap.
"""
from __future__ import annotations

import math
import time

from flap_msgs.msg import WingState, Wingbeat
from flap_msgs.srv import SetPitch, SetWingbeat
from rclpy.node import Node
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.rig import Rig
from flap_common.ros import qos
from flap_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.ros.params import ParameterError, declare
from flap_common.timeutil import ns_to_sec_nanosec
from flap_motor.backends.sim_motor import SimMotor
from flap_motor.backends.sim_pitch import SimPitchArm
from flap_motor.controller import MotorController
from flap_common.kinematics import KINEMATICS, theta_of_phase
from flap_motor.limits import LimitError, MotorLimits
from flap_motor.state_machine import Mode
from flap_motor.watchdog import Watchdog

class MotorNode(Node):
    def __init__(self) -> None:
        super().__init__('motor_node')
        p = self._declare_parameters()
        now = self._now_ns()
        try:
            limits = MotorLimits(
                max_frequency_hz=p['max_frequency_hz'], acceleration_hzps=p['acceleration_hzps'],
                estop_deceleration_hzps=p['estop_deceleration_hzps'],
                pitch_min_rad=math.radians(p['pitch_min_deg']),
                pitch_max_rad=math.radians(p['pitch_max_deg']),
                pitch_margin_rad=math.radians(p['pitch_margin_deg']),
                pitch_rate_radps=math.radians(p['pitch_rate_degps']))
        except LimitError as exc:
            raise ParameterError(f'motor_node: {exc}') from exc
        self.amplitude = p['amplitude_rad']
        pitch = SimPitchArm(now, limits.pitch_rate_radps, p['pitch_settle_s'])
        if p['backend'] == 'sim':
            backend = SimMotor(now, p['kinematics'], pitch)
        else:
            backend = self._galil_backend(now, p['kinematics'], pitch, limits, p['pitch_settle_s'])
        self.backend_name = p['backend']
        self.ctl = MotorController(backend, limits, Watchdog(p['watchdog_timeout_s']))
        if p['watchdog_timeout_s'] == 0:
            for _ in range(3):
                self.get_logger().warn('WATCHDOG DISABLED (watchdog_timeout_s = 0): the wings keep '
                                       'flapping if the commanding client dies. Bench work only!')
        else:
            self.get_logger().info(f'watchdog: while flapping, publish std_msgs/Header on '
                                   f'{topics.MOTOR_HEARTBEAT} at least every '
                                   f'{p["watchdog_timeout_s"]} s')

        self.pub_state = self.create_publisher(WingState, topics.MOTOR_STATE, qos.STATE)
        self.pub_beat = self.create_publisher(Wingbeat, topics.MOTOR_WINGBEAT, qos.EVENTS)
        self.diag = DiagnosticsPublisher(self, hardware_id=f'wingbeat-motor-{self.backend_name}')
        self.create_subscription(Header, topics.MOTOR_HEARTBEAT, self._on_heartbeat, qos.STATE)
        self.create_service(SetWingbeat, topics.MOTOR_SET_WINGBEAT, self._on_set_wingbeat)
        self.create_service(SetPitch, topics.MOTOR_SET_PITCH, self._on_set_pitch)
        self.create_service(Trigger, topics.MOTOR_STOP, self._on_stop)
        self.create_service(Trigger, topics.MOTOR_ESTOP, self._on_estop)
        self.create_service(Trigger, topics.MOTOR_RESET, self._on_reset)
        self._last_tick = None
        self._index = 0
        self.create_timer(1.0 / p['state_rate_hz'], self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'motor_node ready: backend {self.backend_name}, kinematics '
                               f'{backend.kinematics}, max {limits.max_frequency_hz} Hz')

    # -- parameters ---------------------------------------------------------------------------
    def _declare_parameters(self) -> dict:
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        return {
            'backend': d('backend', 'sim', 'wingbeat motor device: sim | galil', choices=('sim', 'galil')),
            'kinematics': d('kinematics', 'fourbar', 'wing angle vs phase: sinusoid | fourbar '
                            '(the robot linkage)', choices=KINEMATICS),
            'amplitude_rad': d('amplitude_rad', Rig().amplitude_rad, 'stroke amplitude theta_m [rad]',
                               range=(0.01, 1.5)),
            'max_frequency_hz': d('max_frequency_hz', 5.0, 'highest wingbeat frequency accepted [Hz]',
                                  range=(0.1, 5.0)),
            'acceleration_hzps': d('acceleration_hzps', 2.0, 'wingbeat ramp rate for moves and '
                                   'stops [Hz/s]', range=(0.05, 20.0)),
            'estop_deceleration_hzps': d('estop_deceleration_hzps', 10.0, 'e-stop deceleration, the '
                                         'fastest safe stop [Hz/s]', range=(0.1, 50.0)),
            'pitch_min_deg': d('pitch_min_deg', -16.0, 'lowest body pitch of the sweep [deg]',
                               range=(-45.0, 45.0)),
            'pitch_max_deg': d('pitch_max_deg', 16.0, 'highest body pitch of the sweep [deg]',
                               range=(-45.0, 45.0)),
            'pitch_margin_deg': d('pitch_margin_deg', 1.0, 'accepted beyond the pitch range [deg]',
                                  range=(0.0, 5.0)),
            'pitch_rate_degps': d('pitch_rate_degps', 5.0, 'pitch arm slew rate [deg/s]',
                                  range=(0.1, 60.0)),
            'pitch_settle_s': d('pitch_settle_s', 0.5, 'settle time after a pitch move [s]',
                                range=(0.0, 10.0)),
            'watchdog_timeout_s': d('watchdog_timeout_s', 2.0, 'heartbeat lease while flapping: no '
                                    f'{topics.MOTOR_HEARTBEAT} for this long stops the wings; 0 '
                                    'disables (bench work only) [s]', range=(0.0, 60.0)),
            'state_rate_hz': d('state_rate_hz', 125.0, f'{topics.MOTOR_STATE} publish rate [Hz]',
                               range=(100.0, 1000.0)),
            'shutdown_timeout_s': d('shutdown_timeout_s', 10.0, 'longest wait for the wings to '
                                    'stop on shutdown, beyond the ramp time [s]', range=(1.0, 120.0)),
        }

    def _galil_backend(self, now: int, kin: str, pitch: SimPitchArm, limits: MotorLimits,
                       settle_s: float):
        from flap_motor.backends.galil import GalilMotor, GalilPitchAxis
        from flap_motor.backends.galil_client import GalilClient, GalilError
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        host = d('galil.host', '192.168.1.10', 'Galil DMC-41x3 IP address')
        port = d('galil.port', 23, 'Galil TCP port', range=(1, 65535))
        timeout = d('galil.timeout_s', 1.0, 'reply timeout per command [s]', range=(0.05, 10.0))
        axis = d('galil.axis', 'A', 'wingbeat motor axis', choices=tuple('ABCDEFGH'))
        counts = d('galil.counts_per_rev', 3200.0, 'stepper counts per motor revolution '
                   '(steps x microsteps)', range=(1.0, 1e7))
        gear = d('galil.gear_ratio', 1.0, 'motor revolutions per wingbeat (gearbox ratio)',
                 range=(0.01, 1000.0))
        top = d('galil.top_counts', 0.0, 'position [counts] at the top of the stroke (calibration)',
                range=(-1e12, 1e12))
        park = d('galil.park_speed_hz', 0.25, 'speed of the move onto midstroke after a stop [Hz]',
                 range=(0.01, 2.0))
        pitch_axis = d('galil.pitch_axis', '', 'Galil axis of the pitch arm; empty = simulated '
                       'pitch arm', choices=('',) + tuple('ABCDEFGH'))
        pitch_cpr = d('galil.pitch_counts_per_rad', 10000.0, 'pitch axis counts per radian of '
                      'body pitch (sign = direction)', range=(-1e9, 1e9))
        pitch_zero = d('galil.pitch_zero_counts', 0.0, 'pitch axis position [counts] at alpha = 0',
                       range=(-1e12, 1e12))
        if pitch_axis == axis:
            raise ParameterError(f'motor_node: galil.pitch_axis {pitch_axis!r} is the wingbeat '
                                 'axis galil.axis; use another axis or leave it empty (sim pitch)')
        try:
            client = GalilClient(host, port, timeout)
            if pitch_axis:
                pitch = GalilPitchAxis(client, pitch_axis, pitch_cpr, pitch_zero,
                                       limits.pitch_rate_radps, settle_s, now)
            return GalilMotor(client, axis=axis, counts_per_wingbeat=counts * gear,
                              top_counts=top, kinematics=kin, pitch=pitch, t_ns=now,
                              park_speed_hz=park)
        except (OSError, GalilError, ValueError) as exc:
            raise ParameterError(f'motor_node: cannot start the Galil backend at {host}:{port}: '
                                 f'{exc}; check galil.host/galil.port and the controller') from exc

    # -- callbacks ----------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _log(self, logs) -> None:
        # one call site per severity: rclpy refuses a call site that changes severity
        for level, text in logs:
            if level == 'error':
                self.get_logger().error(text)
            elif level == 'warn':
                self.get_logger().warn(text)
            else:
                self.get_logger().info(text)

    def _on_heartbeat(self, _msg: Header) -> None:
        self.ctl.heartbeat(self._now_ns())

    def _on_set_wingbeat(self, req, resp):
        resp.success, resp.message = self.ctl.set_wingbeat(self._now_ns(), req.frequency_hz)
        self._log([('info' if resp.success else 'warn',
                    f'set_wingbeat {req.frequency_hz}: {resp.message}')])
        return resp

    def _on_set_pitch(self, req, resp):
        resp.success, resp.message = self.ctl.set_pitch(self._now_ns(), req.pitch_rad)
        self._log([('info' if resp.success else 'warn', f'set_pitch {req.pitch_rad}: {resp.message}')])
        return resp

    def _on_stop(self, _req, resp):
        resp.success, resp.message = self.ctl.stop(self._now_ns())
        self.get_logger().info(f'stop: {resp.message}')
        return resp

    def _on_estop(self, _req, resp):
        resp.success, resp.message = self.ctl.estop(self._now_ns())
        return resp

    def _on_reset(self, _req, resp):
        resp.success, resp.message = self.ctl.reset(self._now_ns())
        self.get_logger().info(f'reset: {resp.message}')
        return resp

    def _tick(self) -> None:
        tick = self.ctl.tick(self._now_ns())
        self._log(tick.logs)
        self._last_tick = tick
        r = tick.reading
        for c in r.crossings:
            beat = Wingbeat(index=c.index, period_s=c.period_s)
            beat.header.stamp.sec, beat.header.stamp.nanosec = ns_to_sec_nanosec(c.t_ns)
            beat.header.frame_id = 'wingbeat_motor'
            self.pub_beat.publish(beat)
        s = WingState()
        s.header.stamp.sec, s.header.stamp.nanosec = ns_to_sec_nanosec(r.t_ns)
        s.header.frame_id = 'wingbeat_motor'
        s.phase_rad = r.phase_rad
        s.theta_rad = float(theta_of_phase(r.phase_rad, self.amplitude, self.ctl.backend.kinematics))
        s.frequency_hz = r.frequency_hz
        s.frequency_setpoint_hz = r.frequency_setpoint_hz
        s.frequency_rate_hzps = r.frequency_rate_hzps
        s.amplitude_rad = self.amplitude
        s.kinematics = self.ctl.backend.kinematics
        s.pitch_rad = r.pitch_rad
        s.pitch_setpoint_rad = r.pitch_setpoint_rad
        if r.crossings:
            self._index = r.crossings[-1].index
        s.wingbeat_index = self._index
        s.mode = int(tick.mode)
        s.at_setpoint = r.frequency_settled and r.pitch_settled
        s.fault = tick.reason
        self.pub_state.publish(s)

    def _publish_diagnostics(self) -> None:
        tick = self._last_tick
        if tick is None:
            return
        r, wd = tick.reading, self.ctl.watchdog
        if tick.mode in (Mode.FAULT, Mode.ESTOP):
            level, text = ERROR, f'{tick.mode.name}: {tick.reason}'
        elif not wd.enabled:
            level, text = WARN, 'watchdog disabled (watchdog_timeout_s = 0)'
        elif self.ctl.watchdog_stops:
            level, text = WARN, f'{tick.mode.name}; the watchdog stopped the wings {self.ctl.watchdog_stops} time(s)'
        else:
            level, text = OK, tick.mode.name
        self.diag.publish('wingbeat motor', level, text, {
            'backend': self.backend_name, 'mode': tick.mode.name,
            'frequency_hz': f'{r.frequency_hz:.4f}', 'setpoint_hz': f'{r.frequency_setpoint_hz:.4f}',
            'pitch_rad': f'{r.pitch_rad:.4f}', 'watchdog_armed': wd.armed,
            'heartbeat_age_s': f'{wd.age_s(self._now_ns()):.3f}'})

    # -- shutdown -----------------------------------------------------------------------------
    def safe_shutdown(self, executor) -> None:
        """Ramp the wings to zero (keep publishing state) before the process exits."""
        log = self.get_logger()
        ok, msg = self.ctl.stop(self._now_ns(), 'node shutdown')
        log.warn(f'shutdown: {msg}')
        ramp_s = (self._last_tick.reading.frequency_hz / self.ctl.limits.acceleration_hzps
                  if self._last_tick else 0.0)
        deadline = time.monotonic() + ramp_s + 2.0 + self.get_parameter('shutdown_timeout_s').value
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
            tick = self._last_tick
            if tick is not None and not tick.reading.moving:
                log.info('shutdown: wings stopped')
                break
        else:
            log.error('shutdown: the wings did not report stopped in time; CHECK THE MOTOR')
        try:
            self.ctl.backend.close()
        except Exception as exc:
            log.error(f'shutdown: closing the backend failed: {exc}')


def main(args=None) -> int:
    return run(MotorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
