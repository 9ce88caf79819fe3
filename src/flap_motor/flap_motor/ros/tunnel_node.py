"""tunnel_node: the wind tunnel fan (backend sim | manual | abb) and the measured wind speed.

/tunnel/set_wind_speed (flap_msgs/SetWindSpeed) accepts or refuses at once; /tunnel/state
(flap_msgs/TunnelState, QoS STATE) at state_rate_hz, with ``wind_speed_source`` saying what the
speed is (pitot | operator | sim | setpoint) and ``fault`` why it is NaN; /tunnel/confirm
(std_srvs/Trigger) and /tunnel/confirm_wind_speed (flap_msgs/SetWindSpeed: the speed the
tunnel's display reads) for the operator; /tunnel/reset (std_srvs/Trigger) clears a drive fault.
Subscribes /tunnel/dynamic_pressure, /tunnel/static_pressure (sensor_msgs/FluidPressure, Pa),
/tunnel/temperature (sensor_msgs/Temperature, degC) and /motor/heartbeat (the fan's lease, the
same std_msgs/Header the sweep sends the motor). /diagnostics for the drive's health.

A managed (lifecycle) node (flap_common.ros.managed): configure loads the fan calibration and
connects the drive (ABB: the start-up writes and the comm-loss supervision read back),
activate accepts wind speeds, deactivate ramps the fan to 0 (the sim on its spin-down, the
ABB drive on its decel ramp; /tunnel/state keeps reporting it), cleanup disconnects once the
fan is down, shutdown ramps it down and leaves through safe_shutdown. ``autostart`` (default
true) configures and activates at start.
"""
from __future__ import annotations

import time

from flap_msgs.msg import TunnelState
from flap_msgs.srv import SetWindSpeed
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode
from rclpy.qos import qos_profile_sensor_data
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import FluidPressure, Temperature
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.limits import MAX_WIND_SPEED_MPS
from flap_common.ros.inbox import Inbox
from flap_motor.narrowing import TUNNEL_LIMITS, widening
from flap_motor.ros.lease_guard import LeaseGuard
from flap_common.ros import qos
from flap_common.ros.time_rules import refuse_sim_time
from flap_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.ros.managed import (ManagedDevice, TransitionRefused, autostart, declare_autostart,
                                     inactive_refusal, state_label)
from flap_common.ros.params import ParameterError, declare
from flap_common.ros.threaded_publisher import ThreadedPublisher
from flap_common.timeutil import ns_to_sec_nanosec
from flap_common.wind_unsteadiness import WindUnsteadiness
from flap_motor.air import AirState
from flap_motor.backends.abb_fan import AbbConfig, AbbFan, FanError
from flap_motor.fan_calibration import CalibrationError, FanCalibration
from flap_motor.limits import LimitError, TunnelLimits
from flap_motor.measured_speed import MeasuredSpeed
from flap_motor.pitot import PitotWind
from flap_motor.tunnel import ManualTunnel, SimTunnel
from flap_motor.tunnel_controller import TunnelController
from flap_motor.watchdog import Watchdog


class TunnelNode(ManagedDevice, LifecycleNode):
    def __init__(self) -> None:
        super().__init__('tunnel_node')
        refuse_sim_time(self)          # device time (flap_common.ros.time_rules)
        self.ctl: TunnelController | None = None    # None while unconfigured
        self.active = False                          # wind speeds accepted
        self.exit_requested = False                  # lifecycle shutdown: leave via safe_shutdown
        self.lifecycle_error = ''
        # Every parameter but max_wind_speed_mps is read-only: a run-time set is refused by
        # rclpy (never answered success while the node keeps the old value).
        d = lambda *a, **k: declare(self, *a, read_only=True, **k)  # noqa: E731
        self.backend_name = d('backend', 'sim', 'tunnel fan: sim (first-order spin-up) | manual '
                              '(operator sets the fan, confirms via /tunnel/confirm) | abb (the '
                              "lab's ABB drive, Modbus TCP)", choices=('sim', 'manual', 'abb'))
        source = d('wind_source', '', 'what the reported wind speed is: pitot (/tunnel/dynamic_pressure)'
                   f' | speed (the tunnel program\'s measured speed on {topics.TUNNEL_MEASURED_SPEED}, '
                   'geometry_msgs/Vector3Stamped, vector.x [m/s]) | operator (confirmed value) | '
                   'setpoint (NOT measured) | sim; default sim for backend sim, required otherwise',
                   choices=('', 'sim', 'pitot', 'speed', 'operator', 'setpoint'))
        self.sim_speed = d('sim.publish_measured_speed', False, 'backend sim only: publish the sim '
                           f'fan\'s speed on {topics.TUNNEL_MEASURED_SPEED} as a tunnel program\'s bridge '
                           'would (for wind_source speed on the sim)')
        max_u = declare(self, 'max_wind_speed_mps', MAX_WIND_SPEED_MPS, 'highest freestream speed accepted [m/s] '
                        '(applied at once; refused while the setpoint is above it)', range=(0.1, MAX_WIND_SPEED_MPS),
                        read_only=False)
        tau = d('sim.tau_s', 2.0, 'sim fan spin-up time constant [s]', range=(0.01, 120.0))
        wander = d('sim.wind_wander_fraction', 0.0015, 'sim: rms of the slow wander of the mean '
                   'speed about the steady one (minutes; flap_common.wind_unsteadiness)', range=(0.0, 0.05))
        noise = d('sim.wind_noise_fraction', 0.001, 'sim: rms of the relative noise of each speed '
                  'reading', range=(0.0, 0.05))
        sim_seed = d('sim.seed', 0, 'sim: seed of the wander and the reading noise', range=(0, 2**31 - 1))
        band = d('at_setpoint_band_mps', 0.05, 'measured speed within this of the setpoint counts '
                 'as at_setpoint [m/s]', range=(0.001, 1.0))
        temperature_k = d('temperature_k', 293.15, 'air temperature when /tunnel/temperature is '
                          'not published [K]', range=(200.0, 350.0))
        pressure_pa = d('pressure_pa', 101325.0, 'static pressure when /tunnel/static_pressure '
                        'is not published [Pa]', range=(50000.0, 120000.0))
        air_timeout = d('air_timeout_s', 10.0, 'a temperature/static pressure reading older than '
                        'this is not used (the parameter stands in) [s]', range=(0.1, 3600.0))
        wind_timeout = d('wind_timeout_s', 2.0, 'no /tunnel/dynamic_pressure (or measured speed) for this long: the '
                         'wind speed is unknown (fault, NaN) [s]', range=(0.05, 60.0))
        neg_q = d('pitot.negative_limit_pa', 20.0, 'dynamic pressure below minus this is a fault '
                  '(swapped tubes, bad zero); above it, q < 0 reads as 0 m/s [Pa]', range=(0.0, 1000.0))
        wd = d('watchdog_timeout_s', 2.0, f'fan lease: while the fan is commanded above 0, a '
               f'std_msgs/Header on {topics.MOTOR_HEARTBEAT} must arrive this often or the fan is '
               'ramped down; 0 disables (bench work only) [s]', range=(0.0, 60.0))
        self.shutdown_s = d('shutdown_timeout_s', 5.0, 'longest wait on shutdown for the sim fan '
                            'to spin down or the drive to confirm the ramp stop [s]', range=(0.0, 60.0))
        rate = d('state_rate_hz', 20.0, f'{topics.TUNNEL_STATE} publish rate [Hz]', range=(1.0, 200.0))
        abb = {k: d(f'abb.{k}', v, text, **kw) for k, v, text, kw in (
            ('host', '192.168.1.1', 'ABB drive address (the lab network)', {}),
            ('port', 502, 'Modbus TCP port', {'range': (1, 65535)}),
            ('unit_id', 1, 'Modbus unit id', {'range': (0, 255)}),
            ('ref1_per_rpm', 16.8, 'REF1 counts per fan rpm (20000 / parameter 1105 REF1 MAX)',
             {'range': (0.01, 1000.0)}),
            ('accel_time_s', 20.0, 'drive accel time 1 (parameter 2202), written at connect [s]',
             {'range': (0.0, 1800.0)}),
            ('decel_time_s', 20.0, 'drive decel time 1 (parameter 2203), written at connect [s]',
             {'range': (0.0, 1800.0)}),
            ('max_rpm', 500.0, 'highest fan speed commanded [rpm] (the lab confirms above 500)',
             {'range': (1.0, 20000.0)}),
            ('calibration_file', '', 'YAML `points: [[wind_speed_mps, fan_rpm], ...]` (required '
             'for backend abb)', {}),
            ('timeout_s', 0.5, 'Modbus request timeout [s]', {'range': (0.05, 10.0)}),
            ('start_timeout_s', 5.0, 'start sequence must reach OPERATION ENABLED within [s]',
             {'range': (0.5, 60.0)}),
            ('step_s', 0.3, 'pause between the start sequence steps [s]', {'range': (0.1, 5.0)}),
            ('comm_fault_time_s', 3.0, "> 0: written to the drive at connect (parameters 3018 = "
             "FAULT, 3019 = this) and read back, so the drive trips and the fan coasts down when "
             "this node stops talking to it (killed, host crash); 0 leaves the drive's setting "
             "(a WARN) [s]",
             {'range': (0.0, 60.0)}))}

        if not source:
            if self.backend_name != 'sim':
                raise ParameterError(f'tunnel_node: backend {self.backend_name} needs wind_source: '
                                     'pitot (a pitot-static probe on /tunnel/dynamic_pressure), '
                                     f'speed (the tunnel program\'s speed on {topics.TUNNEL_MEASURED_SPEED}), '
                                     'operator (the operator confirms the speed) or setpoint '
                                     '(no measurement: trials are marked "wind speed not measured")')
            source = 'sim'
        self.autostart = declare_autostart(self)
        self._cfg = dict(source=source, max_u=max_u, tau=tau, wander=wander, noise=noise, sim_seed=sim_seed,
                         band=band, temperature_k=temperature_k,
                         pressure_pa=pressure_pa, air_timeout=air_timeout, wind_timeout=wind_timeout,
                         neg_q=neg_q, wd=wd, abb=abb)
        if self.sim_speed and self.backend_name != 'sim':
            raise ParameterError('tunnel_node: sim.publish_measured_speed needs backend sim: a '
                                 'simulated speed is never published beside a real fan')
        self._startup_limits = {'max_wind_speed_mps': max_u}
        self.add_on_set_parameters_callback(self._on_params)

        self.pub = self.create_publisher(TunnelState, topics.relative(topics.TUNNEL_STATE), qos.STATE)
        hw = f'abb-{abb["host"]}:{abb["port"]}' if self.backend_name == 'abb' else self.backend_name
        self.diag = DiagnosticsPublisher(self, hardware_id=f'tunnel-{hw}')
        self.create_service(SetWindSpeed, topics.relative(topics.TUNNEL_SET_WIND), self._on_set)
        self.create_service(Trigger, topics.relative(topics.TUNNEL_CONFIRM), self._on_confirm)
        self.create_service(SetWindSpeed, topics.relative(topics.TUNNEL_CONFIRM_WIND_SPEED), self._on_confirm_speed)
        self.create_service(Trigger, topics.relative(topics.TUNNEL_RESET), self._on_reset)
        self.inbox = Inbox(self)    # an undecodable or unusable message is dropped and reported
        # one lease holder: only its /motor/heartbeat renews the watchdog (a stranger's is refused)
        self.lease_guard = LeaseGuard(self, self.inbox, self._renew_lease, self._now_ns, wd)
        sensor = qos_profile_sensor_data   # best effort: matches reliable and best-effort sensors
        self.inbox.subscribe(FluidPressure, topics.relative(topics.TUNNEL_DYNAMIC_PRESSURE), self._on_q, sensor)
        self.inbox.subscribe(Vector3Stamped, topics.relative(topics.TUNNEL_MEASURED_SPEED), self._on_speed, sensor)
        self.pub_speed = (self.create_publisher(Vector3Stamped, topics.relative(topics.TUNNEL_MEASURED_SPEED),
                                                qos.STATE) if self.sim_speed else None)
        self.inbox.subscribe(FluidPressure, topics.relative(topics.TUNNEL_STATIC_PRESSURE), self._on_p, sensor)
        self.inbox.subscribe(Temperature, topics.relative(topics.TUNNEL_TEMPERATURE), self._on_t, sensor)
        self._tick_now = None
        # from a thread of its own: a dead or stalled reader never holds up the tick (fan lease)
        self.pub = ThreadedPublisher(self, self.pub, capacity=max(10, int(rate)))
        self.create_timer(1.0 / rate, self._tick)
        self.create_timer(1.0, self._diagnostics)
        log = self.get_logger()
        if wd == 0:
            log.warn('FAN WATCHDOG DISABLED (watchdog_timeout_s = 0): the fan keeps running when '
                     'the client that set it dies. Bench work only')
        else:
            log.info(f'fan lease: while the fan runs, publish std_msgs/Header on '
                     f'{topics.MOTOR_HEARTBEAT} at least every {wd} s')
        if source == 'setpoint':
            log.warn('wind_source setpoint: the wind speed is NOT MEASURED; /tunnel/state reports '
                     'the commanded speed and at_setpoint stays false')
        if self.autostart:
            autostart(self)

    # -- lifecycle ----------------------------------------------------------------------------
    # ManagedDevice's transitions: configure = _connect, then these
    def _activate(self) -> None:
        self._accept_wind()

    def _deactivate(self) -> None:
        self._fan_to_zero('deactivate')

    def _cleanup(self) -> None:
        self._disconnect()

    def _connect(self) -> None:
        """Load the fan calibration, connect and configure the drive (configure)."""
        c = self._cfg
        source, abb, wd = c['source'], c['abb'], c['wd']
        now = self._now_ns()
        try:
            limits = TunnelLimits(max_wind_speed_mps=self.get_parameter('max_wind_speed_mps').value)
            air = AirState(c['temperature_k'], c['pressure_pa'], c['air_timeout'])
            pitot = PitotWind(c['wind_timeout'], c['neg_q'], topics.TUNNEL_DYNAMIC_PRESSURE) \
                if source == 'pitot' else MeasuredSpeed(c['wind_timeout']) if source == 'speed' else None
            calibration = None
            if self.backend_name == 'sim':
                fan = SimTunnel(now, c['tau'], c['band'], WindUnsteadiness(c['wander'], c['sim_seed']),
                                c['noise'], c['sim_seed'])
            elif self.backend_name == 'manual':
                fan = ManualTunnel()
            else:
                if not abb['calibration_file']:
                    raise ParameterError('tunnel_node: backend abb needs abb.calibration_file (YAML '
                                         '`points: [[wind_speed_mps, fan_rpm], ...]`, measured on the rig)')
                calibration = FanCalibration.load(abb['calibration_file'])
                fan = AbbFan(AbbConfig(**{k: abb[k] for k in (
                    'host', 'port', 'unit_id', 'ref1_per_rpm', 'accel_time_s', 'decel_time_s',
                    'max_rpm', 'timeout_s', 'start_timeout_s', 'step_s', 'comm_fault_time_s')}))
            ctl = TunnelController(self.backend_name, source, fan, limits, air, Watchdog(wd),
                                   c['band'], pitot, calibration)
        except (LimitError, ValueError, CalibrationError) as exc:
            raise ParameterError(f'tunnel_node: {exc}') from exc
        if self.backend_name == 'abb':
            try:
                self._emit(fan.connect(now))
            except FanError as exc:
                fan.close()
                raise TransitionRefused(f'tunnel_node: cannot connect the {fan.where}: {exc}; check '
                                        'abb.host/abb.port and the drive') from exc
        self.ctl = ctl
        a = air.read(now)
        self.get_logger().info(
            f'tunnel_node configured: backend {self.backend_name}, wind_source {source}, rho = '
            f'{a.density_kgpm3:.4f} kg/m^3 from {a.source} (T = {a.temperature_k} K, '
            f'p = {a.pressure_pa} Pa)'
            + (f', calibration {calibration.source} ({calibration.range_text})' if calibration else ''))
        self._last = ctl.tick(now)
        self._emit(self._last.logs)

    def _accept_wind(self) -> None:
        self.active = True
        self.get_logger().info(f'tunnel_node ready (active): backend {self.backend_name}, '
                               f'wind_source {self.ctl.source}')

    def _fan_to_zero(self, why: str) -> None:
        """Refuse wind speeds from now on and ramp the fan to 0 (the tick reports the ramp)."""
        self.active = False
        if self.ctl is None:
            return
        if self.backend_name == 'manual':
            if self.ctl.setpoint > 0:
                self.get_logger().warn(f'{why}: OPERATOR, switch the tunnel fan off')
        ok, text = self.ctl.stop(self._now_ns(), why)
        self._emit([('info' if ok else 'error', text + ('' if ok else '. CHECK THE FAN'))])

    def _fan_down(self) -> bool:
        """The fan is at rest or, ABB, the drive confirms its ramp stop (it decelerates alone)."""
        ctl = self.ctl
        if self.backend_name == 'sim':
            return ctl.setpoint == 0 and ctl.fan.speed(self._now_ns()) <= self._cfg['band']
        if self.backend_name == 'abb':
            st = ctl.drive_status
            return not ctl.fan.connected or (st is not None and not st.status.ready_ref)
        return ctl.setpoint == 0

    def _disconnect(self) -> None:
        if self.ctl is not None and not self._fan_down():
            raise TransitionRefused('the fan is still running down: wait until /tunnel/state '
                                    'reports it at 0 m/s')
        self.release()

    def release(self) -> None:
        """Close the drive (cleanup, a failed autostart)."""
        ctl, self.ctl, self.active = self.ctl, None, False
        if ctl is not None and self.backend_name == 'abb':
            ctl.fan.close()

    def _leave(self) -> None:
        self._fan_to_zero('lifecycle shutdown')
        self.exit_requested = True        # run() leaves through safe_shutdown (waits for the ramp)

    def _renew_lease(self, now_ns: int) -> None:
        if self.ctl is not None:
            self.ctl.heartbeat(now_ns)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _emit(self, logs) -> None:
        log = self.get_logger()   # one call site per severity (rclpy insists)
        for level, text in logs:
            if level == 'error':
                log.error(text)
            elif level == 'warn':
                log.warn(text)
            else:
                log.info(text)

    # -- parameters ---------------------------------------------------------------------------
    def _on_params(self, params) -> SetParametersResult:
        wider = widening(self._startup_limits, {p.name: p.value for p in params}, TUNNEL_LIMITS)
        if wider:     # narrow only: a stranger must not raise the wind limit at run time
            self.get_logger().warn(f'parameter change refused: {wider}')
            return SetParametersResult(successful=False, reason=wider)
        for p in params:
            if p.name == 'max_wind_speed_mps' and self.ctl is not None:   # else: at configure
                ok, why = self.ctl.set_max_wind_speed(float(p.value))
                if not ok:
                    return SetParametersResult(successful=False, reason=why)
                self.get_logger().info(f'max_wind_speed_mps is now {p.value} m/s')
        return SetParametersResult(successful=True)

    # -- services and subscriptions -----------------------------------------------------------
    def _on_set(self, req, resp):
        if not self.active and (self.ctl is None or req.wind_speed_mps != 0.0):
            resp.success, resp.message = False, inactive_refusal(self)
            self.get_logger().warn(f'set_wind_speed {req.wind_speed_mps} refused: {resp.message}')
            return resp
        resp.success, resp.message = self.ctl.set_wind_speed(self._now_ns(), req.wind_speed_mps)
        log = self.get_logger()
        if resp.success:
            log.info(f'set_wind_speed {req.wind_speed_mps}: {resp.message}')
        else:
            log.warn(f'set_wind_speed {req.wind_speed_mps} refused: {resp.message}')
        self._emit(self.ctl.drain_logs())
        return resp

    def _on_confirm(self, _req, resp):
        if self.ctl is None:
            resp.success, resp.message = False, inactive_refusal(self)
            return resp
        resp.success, resp.message = self.ctl.confirm(self._now_ns())
        self.get_logger().info(f'confirm: {resp.message}')
        return resp

    def _on_confirm_speed(self, req, resp):
        if self.ctl is None:
            resp.success, resp.message = False, inactive_refusal(self)
            return resp
        resp.success, resp.message = self.ctl.confirm(self._now_ns(), float(req.wind_speed_mps))
        self.get_logger().info(f'confirm_wind_speed {req.wind_speed_mps}: {resp.message}')
        return resp

    def _on_reset(self, _req, resp):
        if self.ctl is None:
            resp.success, resp.message = False, inactive_refusal(self)
            return resp
        resp.success, resp.message = self.ctl.reset(self._now_ns())
        self.get_logger().info(f'reset: {resp.message}')
        return resp

    def _on_speed(self, msg: Vector3Stamped) -> None:
        if self.ctl is not None and isinstance(self.ctl.pitot, MeasuredSpeed):
            self.ctl.pitot.on_speed(self._now_ns(), msg.vector.x)

    def _on_q(self, msg: FluidPressure) -> None:
        if self.ctl is not None and isinstance(self.ctl.pitot, PitotWind):
            self.ctl.pitot.on_dynamic_pressure(self._now_ns(), msg.fluid_pressure)

    def _complain(self, text) -> None:
        if text:
            self.get_logger().warn(text, throttle_duration_sec=10.0)

    def _on_p(self, msg: FluidPressure) -> None:
        if self.ctl is not None:
            self._complain(self.ctl.air.on_pressure_pa(self._now_ns(), msg.fluid_pressure))

    def _on_t(self, msg: Temperature) -> None:
        if self.ctl is not None:
            self._complain(self.ctl.air.on_temperature_celsius(self._now_ns(), msg.temperature))

    # -- periodic -----------------------------------------------------------------------------
    def _tick(self) -> None:
        if self.ctl is None:
            return
        t = self._now_ns()
        if self.pub_speed is not None:     # the sim stands in for a tunnel program's bridge
            m = Vector3Stamped()
            m.header.stamp.sec, m.header.stamp.nanosec = ns_to_sec_nanosec(t)
            m.header.frame_id = 'tunnel'
            m.vector.x = float(self.ctl.fan.read(t).wind_speed_mps)   # a measurement: noisy
            self.pub_speed.publish(m)
        r = self.ctl.tick(t)
        self._emit(r.logs)
        a = r.air
        msg = TunnelState(wind_speed_mps=float(r.wind_speed_mps), air_density_kgpm3=a.density_kgpm3,
                          wind_speed_setpoint_mps=r.setpoint_mps, temperature_k=a.temperature_k,
                          pressure_pa=a.pressure_pa, at_setpoint=bool(r.at_setpoint),
                          wind_speed_source=r.source, air_density_source=a.source, fault=r.fault)
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(t)
        msg.header.frame_id = 'tunnel'
        self.pub.publish(msg)
        self._last = r

    def _diagnostics(self) -> None:
        r, ctl, state = getattr(self, '_last', None), self.ctl, state_label(self)
        if ctl is None or r is None:
            text = f'{state}: not connected' + (f' ({self.lifecycle_error})' if self.lifecycle_error else '')
            self.diag.publish('tunnel fan', ERROR if self.lifecycle_error else WARN, text,
                              {'backend': self.backend_name, 'lifecycle_state': state})
            return
        if r.fault:
            level, text = ERROR, r.fault
        elif r.waiting_for_operator:
            level, text = WARN, 'waiting for the operator: ' + ctl.prompt()
        elif r.warnings:
            level, text = WARN, '; '.join(r.warnings)
        elif self.backend_name == 'abb' and not ctl.fan.comm_supervised:
            level, text = WARN, f'{ctl.fan.comm_supervision}: a dead tunnel_node leaves the fan running'
        elif ctl.watchdog.timeout_ns == 0:
            level, text = WARN, 'fan watchdog disabled (watchdog_timeout_s = 0)'
        elif ctl.watchdog_stops:
            level, text = WARN, f'the watchdog ramped the fan down {ctl.watchdog_stops} time(s)'
        else:
            level, text = OK, 'at setpoint' if r.at_setpoint else 'changing speed'
        if not self.active:
            text = f'{state} (wind speeds refused): {text}'
        values = {'lifecycle_state': state, 'backend': self.backend_name, 'wind_source': r.source,
                  'wind_speed_mps': f'{r.wind_speed_mps:.3f}', 'setpoint_mps': f'{r.setpoint_mps:.3f}',
                  'air_density_kgpm3': f'{r.air.density_kgpm3:.4f}', 'air_density_source': r.air.source,
                  'watchdog_armed': ctl.watchdog.armed,
                  'heartbeat_age_s': f'{ctl.watchdog.age_s(self._now_ns()):.3f}'}
        if isinstance(ctl.pitot, MeasuredSpeed):
            values['measured_speed_age_s'] = f'{ctl.pitot.age_s(self._now_ns()):.2f}'
        if isinstance(ctl.pitot, PitotWind):
            values['dynamic_pressure_pa'] = f'{ctl.pitot.q_pa:.2f}'
            values['dynamic_pressure_age_s'] = f'{ctl.pitot.age_s(self._now_ns()):.2f}'
        values.update({f'fan.{k}': v for k, v in r.fan.items()})
        if self.backend_name == 'abb':
            values['fan.comm_loss'] = ctl.fan.comm_supervision
        self.diag.publish('tunnel fan', level, text, values)

    # -- shutdown -----------------------------------------------------------------------------
    def safe_shutdown(self, executor) -> None:
        """Fan to 0: the sim ramps down (state keeps publishing), the ABB drive gets a ramp stop
        (0x047E) confirmed by its status word, a manual tunnel asks the operator."""
        log = self.get_logger()
        ctl, self.active = self.ctl, False
        if ctl is None:            # unconfigured: nothing connected, nothing runs
            self.pub.close(drain_s=1.0)
            return
        if self.backend_name == 'manual':
            if ctl.setpoint > 0:
                log.warn('shutdown: OPERATOR, switch the tunnel fan off')
            self.pub.close(drain_s=1.0)
            return
        ok, text = ctl.stop(self._now_ns(), 'shutdown')
        if ok:
            log.info(f'{text}; ramping the fan down')
        else:
            log.error(f'{text}. CHECK THE FAN')
        deadline = time.monotonic() + self.shutdown_s
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            # a tick after the stop (setpoint 0): the one before it may still say at_setpoint
            if self.backend_name == 'sim' and self._last.setpoint_mps == 0 and self._last.at_setpoint:
                break
            if self.backend_name == 'abb':
                st = ctl.drive_status
                if not ctl.fan.connected or (st is not None and not st.status.ready_ref):
                    break
        if self.backend_name == 'sim':
            log.info(f'shutdown: fan at {ctl.fan.speed(self._now_ns()):.3f} m/s')
        elif ctl.fan.connected and ctl.drive_status is not None and not ctl.drive_status.status.ready_ref:
            log.info(f'shutdown: the drive confirms the ramp stop ({ctl.drive_status.status.describe()}, '
                     f'{ctl.drive_status.actuals.speed_rpm:.0f} rpm, decelerating on its own ramp)')
        else:
            log.error('shutdown: the drive did not confirm the ramp stop. CHECK THE FAN')
        self.release()
        self.pub.close(drain_s=1.0)


def main(args=None) -> int:
    return run(TunnelNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
