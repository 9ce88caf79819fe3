"""motor_node: wingbeat motor (backend sim | galil) and pitch arm (pitch_backend sim | akd |
galil | manual).

Services: /motor/set_wingbeat, /motor/set_pitch (accept or refuse at once), /motor/stop,
/motor/estop (latches ESTOP), /motor/reset (clears FAULT/ESTOP once the wings stand still and
no fault condition holds), /motor/confirm_pitch (manual pitch arm: the operator has moved it).
Topics: /motor/wingbeat (one per wingbeat, stamp = top-of-stroke instant), /motor/state
(WingState at state_rate_hz; pitch_rad is always the measured angle), /diagnostics,
/joint_states (the measured pitch and wing angle, flap_common.ros.rig_model), /robot_description
(latched URDF with the mounting rig.sensor_rpy_rad / rig.sensor_xyz_m), /tf_static and /tf where
tf2_msgs is importable.
Subscribes /motor/heartbeat (std_msgs/Header, QoS STATE): the lease a commanding client must
renew while the wings flap.

Parameters: the limits (DYNAMIC_LIMITS) may change at run time and take effect at once (a
change the current motion violates is refused), but only to narrow them: never past their
start-up values (flap_motor.narrowing); every other parameter is read-only.

A managed (lifecycle) node (flap_common.ros.managed): configure connects the controller(s) and
reads the drives (the Galil set-up, the AKD position), activate allows motion, deactivate
stops the wings on their ramp (and refuses motion; /motor/state keeps reporting the ramp),
cleanup disconnects once the wings are at rest, shutdown stops them and leaves the process
through safe_shutdown. ``autostart`` (default true) configures and activates at start.
"""
from __future__ import annotations

import math
import time

from flap_msgs.msg import TrialEvent, WingState, Wingbeat
from flap_msgs.srv import SetPitch, SetWingbeat
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.limits import MAX_ABS_PITCH_DEG, MAX_FREQUENCY_HZ
from flap_common.rig import Rig
from flap_common.ros.inbox import Inbox
from flap_motor.narrowing import MOTOR_LIMITS, widening
from flap_motor.ros.lease_guard import LeaseGuard
from flap_common.ros import qos
from flap_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.ros.managed import (ManagedDevice, TransitionRefused, autostart, declare_autostart,
                                     inactive_refusal, state_label)
from flap_common.ros.params import ParameterError, declare
from flap_common.ros.rig_model import RigModelPublisher
from flap_common.ros.time_rules import refuse_sim_time
from flap_motor.device_id import galil_hardware_id
from flap_common.ros.threaded_publisher import ThreadedPublisher
from flap_common.timeutil import ns_to_sec_nanosec
from flap_motor.backends.sim_motor import SimMotor
from flap_motor.backends.sim_pitch import SimPitchArm
from flap_motor.controller import MotorController
from flap_common.kinematics import KINEMATICS, theta_of_phase
from flap_motor.limits import LimitError, MotorLimits
from flap_motor.state_machine import Mode
from flap_motor.watchdog import Watchdog

MOTOR_CONFIRM_PITCH = '/motor/confirm_pitch'
PITCH_BACKENDS = ('sim', 'akd', 'galil', 'manual')
SIM_PITCH_WARNING = 'SIMULATED PITCH ARM'
# parameter -> (MotorLimits field, to SI)
DYNAMIC_LIMITS = {
    'max_frequency_hz': ('max_frequency_hz', float),
    'acceleration_hzps': ('acceleration_hzps', float),
    'estop_deceleration_hzps': ('estop_deceleration_hzps', float),
    'pitch_min_deg': ('pitch_min_rad', math.radians),
    'pitch_max_deg': ('pitch_max_rad', math.radians),
    'pitch_margin_deg': ('pitch_margin_rad', math.radians),
}


def _limits(values: dict, pitch_rate_degps: float) -> MotorLimits:
    return MotorLimits(pitch_rate_radps=math.radians(pitch_rate_degps),
                       **{field: conv(values[name]) for name, (field, conv) in DYNAMIC_LIMITS.items()})


class MotorNode(ManagedDevice, LifecycleNode):
    def __init__(self) -> None:
        super().__init__('motor_node')
        refuse_sim_time(self)          # device time (flap_common.ros.time_rules)
        self.ctl: MotorController | None = None     # None while unconfigured
        self.active = False                          # motion allowed
        self.exit_requested = False                  # lifecycle shutdown: leave via safe_shutdown
        self.lifecycle_error = ''
        p = self._p = self._declare_parameters()
        self.autostart = declare_autostart(self)
        try:
            _limits(p, p['pitch_rate_degps'])
        except LimitError as exc:
            raise ParameterError(f'motor_node: {exc}') from exc
        self.amplitude = p['amplitude_rad']
        self.backend_name = p['backend']
        self.pitch_backend = self._pitch_backend_name(p)
        self.sim_pitch_beside_hardware = self.pitch_backend == 'sim' and p['backend'] != 'sim'
        if p['watchdog_timeout_s'] == 0:
            for _ in range(3):
                self.get_logger().warn('WATCHDOG DISABLED (watchdog_timeout_s = 0): the wings keep '
                                       'flapping if the commanding client dies. Bench work only!')
        else:
            self.get_logger().info(f'watchdog: while flapping, publish std_msgs/Header on '
                                   f'{topics.MOTOR_HEARTBEAT} at least every '
                                   f'{p["watchdog_timeout_s"]} s')
        if self.sim_pitch_beside_hardware:
            for _ in range(3):
                self.get_logger().warn(f'{SIM_PITCH_WARNING}: the wingbeat motor is real '
                                       f'(backend {self.backend_name}) but the pitch arm is '
                                       'simulated (allow_sim_pitch:=true); pitch_rad is NOT the '
                                       "model's pitch. Bench work only!")

        self.pub_state = self.create_publisher(WingState, topics.relative(topics.MOTOR_STATE), qos.STATE)
        self.pub_beat = self.create_publisher(Wingbeat, topics.relative(topics.MOTOR_WINGBEAT), qos.EVENTS)
        # diagnostic_updater's hardware_id: the controller's serial and address once configured
        self.diag = DiagnosticsPublisher(self, hardware_id=f'wingbeat-motor-{self.backend_name}')
        # /robot_description, /tf_static and /joint_states (measured pitch and wing angle)
        self.rig_model = RigModelPublisher(self, Rig(amplitude_rad=self.amplitude),
                                           capacity=max(10, int(p['state_rate_hz'])))
        self.inbox = Inbox(self)    # an undecodable or unusable message is dropped and reported
        # one lease holder: only its /motor/heartbeat renews the watchdog (a stranger's is refused)
        self.lease_guard = LeaseGuard(self, self.inbox, self._renew_lease, self._now_ns, p['watchdog_timeout_s'])
        self.create_service(SetWingbeat, topics.relative(topics.MOTOR_SET_WINGBEAT), self._on_set_wingbeat)
        self.create_service(SetPitch, topics.relative(topics.MOTOR_SET_PITCH), self._on_set_pitch)
        self.create_service(Trigger, topics.relative(topics.MOTOR_STOP), self._on_stop)
        self.create_service(Trigger, topics.relative(topics.MOTOR_ESTOP), self._on_estop)
        self.create_service(Trigger, topics.relative(topics.MOTOR_RESET), self._on_reset)
        self.create_service(Trigger, topics.relative(MOTOR_CONFIRM_PITCH), self._on_confirm_pitch)
        self.trigger_output = 0
        if p['backend'] == 'galil':
            self.trigger_output = self._ro(
                'galil.trigger_output', 1, 'digital output set (SB) while a trial\'s averaging '
                f'window is open ({topics.SWEEP_EVENTS} START .. END/ABORT) and cleared (CB) at its '
                'end, for the DAQ to record on an analog input (the lab: output 1 to AI6); 0 = off',
                range=(0, 96))
        if self.trigger_output:
            self.inbox.subscribe(TrialEvent, topics.relative(topics.SWEEP_EVENTS),
                                 self._on_trial_event, qos.EVENTS)
        self._startup_limits = {name: self.get_parameter(name).value for name in DYNAMIC_LIMITS}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._last_tick = None
        self._index = 0
        # published from threads of their own: a dead or stalled reader never holds up the tick
        # (the watchdog, the ramps); state keeps the newest second, wingbeats ~10 min of them
        self.pub_state = ThreadedPublisher(self, self.pub_state, capacity=max(10, int(p['state_rate_hz'])))
        self.pub_beat = ThreadedPublisher(self, self.pub_beat, capacity=10000)
        self.create_timer(1.0 / p['state_rate_hz'], self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        if self.autostart:
            autostart(self)

    # -- lifecycle ----------------------------------------------------------------------------
    # ManagedDevice's transitions: configure = _connect, then these
    def _activate(self) -> None:
        self._allow_motion()

    def _deactivate(self) -> None:
        self._stop_motion('deactivate')

    def _cleanup(self) -> None:
        self._disconnect()

    def _connect(self) -> None:
        """Connect the wingbeat motor and the pitch arm and read them (configure)."""
        p, now = self._p, self._now_ns()
        limits = _limits({name: self.get_parameter(name).value for name in DYNAMIC_LIMITS},
                         p['pitch_rate_degps'])
        client = pitch = None
        try:
            if p['backend'] == 'galil':
                client = self._galil_client()
            pitch = self._pitch_arm(now, p, limits, client)
            if p['backend'] == 'sim':
                backend = SimMotor(now, p['kinematics'], pitch)
            else:
                backend = self._galil_backend(now, p['kinematics'], pitch, client)
        except BaseException:
            for part in (pitch, client):      # a failed configure leaves nothing connected
                if part is not None:
                    try:
                        part.close()
                    except Exception:
                        pass
            raise
        self.ctl = MotorController(backend, limits, Watchdog(p['watchdog_timeout_s']))
        if client is not None:
            self.diag.hardware_id = galil_hardware_id(client)   # the Galil's serial (MG _BN) and address
        self._last_tick = None
        if self.trigger_output:
            self._trigger(False, 'connect')
        self.get_logger().info(f'motor_node configured: backend {self.backend_name}, pitch_backend '
                               f'{self.pitch_backend}, kinematics {backend.kinematics}, max '
                               f'{limits.max_frequency_hz} Hz')

    def _allow_motion(self) -> None:
        self.active = True
        self.get_logger().info(f'motor_node ready (active): backend {self.backend_name}, '
                               f'pitch_backend {self.pitch_backend}')

    def _stop_motion(self, why: str) -> None:
        """Refuse motion from now on and ramp the wings to rest (the tick carries the ramp)."""
        self.active = False
        if self.ctl is None:
            return
        ok, msg = self.ctl.stop(self._now_ns(), why)
        self._log([('warn' if ok else 'error', f'{why}: {msg}' + ('' if ok else '; CHECK THE MOTOR'))])
        if self.trigger_output:
            self._trigger(False, why)

    def _disconnect(self) -> None:
        tick = self._last_tick
        if tick is not None and tick.reading.moving:
            raise TransitionRefused(f'the wings are still moving ({tick.reading.frequency_hz:.2f} '
                                    'Hz): wait until /motor/state reports them at rest')
        self.release()

    def release(self) -> None:
        """Close the backend (cleanup, a failed autostart); the wings are at rest or stopping."""
        ctl, self.ctl, self.active = self.ctl, None, False
        if ctl is not None:
            try:
                ctl.backend.close()
            except Exception as exc:
                self.get_logger().error(f'closing the backend failed: {exc}')

    def _leave(self) -> None:
        self._stop_motion('lifecycle shutdown')
        self.exit_requested = True        # run() leaves through safe_shutdown (waits for rest)

    def _renew_lease(self, now_ns: int) -> None:
        if self.ctl is not None:
            self.ctl.heartbeat(now_ns)

    def _refusal(self, resp, what: str):
        resp.success, resp.message = False, inactive_refusal(self)
        self.get_logger().warn(f'{what}: {resp.message}')
        return resp

    # -- parameters ---------------------------------------------------------------------------
    def _declare_parameters(self) -> dict:
        def d(name, default, description, *, dynamic=False, **kw):
            return declare(self, name, default, description, read_only=not dynamic, **kw)
        return {
            'backend': d('backend', 'sim', 'wingbeat motor device: sim | galil', choices=('sim', 'galil')),
            'pitch_backend': d('pitch_backend', '', 'pitch arm device: sim | akd (Kollmorgen AKD, '
                               'Modbus TCP) | galil (a Galil axis) | manual (the operator, '
                               f'{MOTOR_CONFIRM_PITCH}); default sim with backend sim, else '
                               'required', choices=('',) + PITCH_BACKENDS),
            'allow_sim_pitch': d('allow_sim_pitch', False, 'allow pitch_backend sim beside a '
                                 'hardware wingbeat motor (bench work only)'),
            'kinematics': d('kinematics', 'fourbar', 'wing angle vs phase: sinusoid | fourbar '
                            '(the robot linkage)', choices=KINEMATICS),
            'amplitude_rad': d('amplitude_rad', Rig().amplitude_rad, 'stroke amplitude theta_m [rad]',
                               range=(0.01, 1.5)),
            'max_frequency_hz': d('max_frequency_hz', MAX_FREQUENCY_HZ, 'highest wingbeat frequency accepted '
                                  '[Hz]; may change at run time', range=(0.1, MAX_FREQUENCY_HZ), dynamic=True),
            'acceleration_hzps': d('acceleration_hzps', 2.0, 'wingbeat ramp rate for moves and '
                                   'stops [Hz/s]; may change at run time', range=(0.05, 20.0),
                                   dynamic=True),
            'estop_deceleration_hzps': d('estop_deceleration_hzps', 10.0, 'e-stop deceleration, the '
                                         'fastest safe stop [Hz/s]; may change at run time',
                                         range=(0.1, 50.0), dynamic=True),
            'pitch_min_deg': d('pitch_min_deg', -MAX_ABS_PITCH_DEG, 'lowest body pitch of the sweep [deg]; may '
                               'change at run time', range=(-45.0, 45.0), dynamic=True),
            'pitch_max_deg': d('pitch_max_deg', MAX_ABS_PITCH_DEG, 'highest body pitch of the sweep [deg]; may '
                               'change at run time', range=(-45.0, 45.0), dynamic=True),
            'pitch_margin_deg': d('pitch_margin_deg', 1.0, 'accepted beyond the pitch range [deg]; '
                                  'may change at run time', range=(0.0, 5.0), dynamic=True),
            'pitch_rate_degps': d('pitch_rate_degps', 5.0, 'pitch arm slew rate (sim and galil '
                                  'pitch backends) [deg/s]', range=(0.1, 60.0)),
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

    def _ro(self, name, default, description, **kw):
        if self.has_parameter(name):       # a second configure (after cleanup): as declared
            return self.get_parameter(name).value
        return declare(self, name, default, description, read_only=True, **kw)

    def _pitch_backend_name(self, p: dict) -> str:
        name = p['pitch_backend'] or ('sim' if p['backend'] == 'sim' else '')
        if not name:
            raise ParameterError(
                f'motor_node: backend {p["backend"]} needs pitch_backend: akd (the lab\'s '
                'Kollmorgen drive), galil (a Galil axis) or manual (the operator moves the arm); '
                'sim only with allow_sim_pitch:=true')
        if name == 'sim' and p['backend'] != 'sim' and not p['allow_sim_pitch']:
            raise ParameterError(
                f'motor_node: pitch_backend sim beside the hardware backend {p["backend"]} would '
                'report a simulated pitch angle as the model\'s: set pitch_backend akd|galil|manual, '
                'or allow_sim_pitch:=true for bench work')
        if name == 'galil' and p['backend'] != 'galil':
            raise ParameterError('motor_node: pitch_backend galil needs backend galil (the pitch '
                                 'axis is on the same controller)')
        return name

    def _pitch_arm(self, now: int, p: dict, limits: MotorLimits, client):
        name, settle = self.pitch_backend, p['pitch_settle_s']
        if name == 'sim':
            return SimPitchArm(now, limits.pitch_rate_radps, settle)
        if name == 'manual':
            from flap_motor.backends.pitch_manual import ManualPitchArm
            return ManualPitchArm(settle)
        if name == 'akd':
            return self._akd_pitch(now, settle)
        return self._galil_pitch(now, limits, settle, client)

    def _akd_pitch(self, now: int, settle: float):
        from flap_motor.backends.pitch_akd import AkdConfig, AkdError, AkdPitchArm
        d, dflt = self._ro, AkdConfig()
        cfg = AkdConfig(
            host=d('akd.host', dflt.host, 'Kollmorgen AKD pitch drive IP address'),
            port=d('akd.port', dflt.port, 'AKD Modbus TCP port', range=(1, 65535)),
            unit_id=d('akd.unit_id', dflt.unit_id, 'AKD Modbus unit id', range=(0, 255)),
            counts_per_deg=d('akd.counts_per_deg', dflt.counts_per_deg, 'position counts per '
                             'degree of body pitch (the lab: 16 x 29850.74)', range=(-1e9, 1e9)),
            offset_counts=d('akd.offset_counts', dflt.offset_counts, 'added to the position '
                            'register before scaling: angle = (POS + offset) / counts_per_deg '
                            '(the lab\'s home offset)', range=(-1e15, 1e15)),
            velocity_rpm=d('akd.velocity_rpm', dflt.velocity_rpm, 'motion task speed [rpm]',
                           range=(0.1, 3000.0)),
            accel_rpmps=d('akd.accel_rpmps', dflt.accel_rpmps, 'motion task acceleration and '
                          'deceleration [rpm/s]', range=(1.0, 100000.0)),
            tolerance_deg=d('akd.tolerance_deg', dflt.tolerance_deg, 'a move is complete within '
                            'this of the target (and the moving bit clear) [deg]',
                            range=(0.001, 5.0)),
            timeout_s=d('akd.timeout_s', dflt.timeout_s, 'a move not complete after this is a '
                        'FAULT [s]', range=(1.0, 600.0)),
            io_timeout_s=d('akd.io_timeout_s', dflt.io_timeout_s, 'Modbus reply timeout [s] '
                           '(the I/O runs in its own thread: it never holds up the wingbeat loop)',
                           range=(0.05, 10.0)),
            disable_while_measuring=d('akd.disable_while_measuring', dflt.disable_while_measuring,
                                      'as the lab does: disable the drive (DRV.DIS) once the arm '
                                      'has arrived and settled, before it is reported settled '
                                      '(tare, trial); enable it (DRV.EN) before the next move. '
                                      'The angle is still read and a drift beyond '
                                      'akd.tolerance_deg is a FAULT'))
        try:
            return AkdPitchArm(cfg, settle, now)
        except (AkdError, OSError, ValueError) as exc:
            raise ParameterError(f'motor_node: cannot start the AKD pitch arm at {cfg.host}:'
                                 f'{cfg.port}: {exc}') from exc

    def _galil_pitch(self, now: int, limits: MotorLimits, settle: float, client):
        from flap_motor.backends.galil_client import GalilError
        from flap_motor.backends.pitch_galil import GalilPitchAxis
        d = self._ro
        axis = d('galil.pitch_axis', '', 'Galil axis of the pitch arm (pitch_backend galil)',
                 choices=('',) + tuple('ABCDEFGH'))
        cpr = d('galil.pitch_counts_per_rad', 10000.0, 'pitch axis counts per radian of body '
                'pitch (sign = direction)', range=(-1e9, 1e9))
        zero = d('galil.pitch_zero_counts', 0.0, 'pitch axis position [counts] at alpha = 0',
                 range=(-1e12, 1e12))
        tol = d('galil.pitch_tolerance_deg', 0.05, 'a pitch move is complete when the axis stands '
                'with TP within this of the target and SC not an error stop [deg]',
                range=(0.001, 5.0))
        if not axis or axis == self.get_parameter('galil.axis').value:
            raise ParameterError('motor_node: pitch_backend galil needs galil.pitch_axis, an axis '
                                 'other than the wingbeat axis galil.axis')
        try:
            return GalilPitchAxis(client, axis, cpr, zero, limits.pitch_rate_radps, settle, now,
                                  tolerance_rad=math.radians(tol))
        except (OSError, GalilError, RuntimeError, ValueError) as exc:
            raise ParameterError(f'motor_node: cannot start the Galil pitch axis {axis}: {exc}') from exc

    def _galil_client(self):
        from flap_motor.backends.galil_client import GalilClient
        d = self._ro
        host = d('galil.host', '192.168.1.10', 'Galil DMC-40x0 IP address')
        port = d('galil.port', 23, 'Galil TCP port', range=(1, 65535))
        timeout = d('galil.timeout_s', 1.0, 'reply timeout per command [s]', range=(0.05, 10.0))
        d('galil.axis', 'B', 'wingbeat motor axis (the lab: B)', choices=tuple('ABCDEFGH'))
        try:
            return GalilClient(host, port, timeout)
        except OSError as exc:
            raise ParameterError(f'motor_node: cannot start the Galil backend at {host}:{port}: '
                                 f'{exc}; check galil.host/galil.port and the controller') from exc

    def _galil_backend(self, now: int, kin: str, pitch, client):
        from flap_motor.backends.galil import GalilAxisConfig, GalilMotor
        from flap_motor.backends.galil_client import GalilError
        d, dflt = self._ro, GalilAxisConfig()
        axis = self.get_parameter('galil.axis').value
        counts = d('galil.counts_per_rev', 51200.0, 'step counts per motor revolution (steps x '
                   'microsteps; the lab: 200 x 256)', range=(1.0, 1e7))
        gear = d('galil.gear_ratio', 1.0, 'motor revolutions per wingbeat (gearbox ratio)',
                 range=(0.01, 1000.0))
        top = d('galil.top_counts', 0.0, 'phase-source position [counts] at the top of the '
                'stroke (calibration)', range=(-1e12, 1e12))
        park = d('galil.park_speed_hz', 0.25, 'speed of the move onto midstroke after a stop [Hz]',
                 range=(0.01, 2.0))
        enc = d('galil.encoder_counts_per_wingbeat', 0.0, 'encoder counts (TP) per wingbeat where '
                'an encoder is fitted; 0 = none: the phase comes from the step count TD',
                range=(0.0, 1e9))
        cfg = GalilAxisConfig(
            configure=d('galil.configure', True, 'send MT, AG, AU, LC, KS, YB at connect (as the '
                        'lab does every run)'),
            mt=d('galil.mt', dflt.mt, 'MT motor type (stepper: +-2, +-2.5)'),
            ag=d('galil.ag', dflt.ag, 'AG amplifier gain', range=(0, 3)),
            au=d('galil.au', dflt.au, 'AU amplifier current loop setting'),
            lc=d('galil.lc', dflt.lc, 'LC low-current stepper mode at rest', range=(0, 32767)),
            ks=d('galil.ks', dflt.ks, 'KS step smoothing [samples]', range=(0.25, 64.0)),
            yb=d('galil.yb', dflt.yb, 'YB full steps per motor revolution', range=(0, 9999)))
        if cfg.mt not in (2.0, -2.0, 2.5, -2.5):
            raise ParameterError(f'motor_node: galil.mt = {cfg.mt} is not a stepper motor type '
                                 '(2, -2, 2.5, -2.5); the wingbeat motor is a stepper')
        estop_in = d('galil.estop_input', 0, 'digital input of the hardware e-stop, polled every '
                     'tick; 0 = none', range=(0, 96))
        estop_low = d('galil.estop_active_low', True, 'the e-stop input reads 0 when pressed')
        lease = d('galil.motion_lease_s', 0.0, 'the flapping move\'s target is kept at most this '
                  'much motion ahead (PR renewed by IP): if motor_node or its host dies, the axis '
                  'stops by itself within this + f / (2 acceleration); 0 = watchdog_timeout_s '
                  '(2 s while the watchdog is disabled) [s]', range=(0.0, 60.0))
        lease = lease or self.get_parameter('watchdog_timeout_s').value or 2.0
        try:
            motor = GalilMotor(client, axis=axis, counts_per_wingbeat=counts * gear,
                               top_counts=top, kinematics=kin, pitch=pitch, t_ns=now,
                               park_speed_hz=park, config=cfg, encoder_counts_per_wingbeat=enc,
                               estop_input=estop_in, estop_active_low=estop_low, lease_s=lease)
        except (OSError, GalilError, ValueError) as exc:
            raise ParameterError(f'motor_node: cannot start the Galil backend at {client.host}:'
                                 f'{client.port}: {exc}; check galil.host/galil.port and the '
                                 'controller') from exc
        f_max = self.get_parameter('max_frequency_hz').value
        a = self.get_parameter('acceleration_hzps').value
        try:
            bound = f'{motor.motion_bound_s(f_max, a):.2f} s'
        except ValueError as exc:
            bound = f'unknown ({exc})'
        self.get_logger().info(
            f'Galil motion lease {lease:g} s: if motor_node or its host dies while flapping, the '
            f'axis decelerates to rest by itself within {bound} (at {f_max:g} Hz, {a:g} Hz/s)')
        return motor

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Run-time changes: only the limits, applied at once; everything else is read-only."""
        changes = {}
        params = [prm for prm in params     # a device parameter declared at configure: not a change
                  if self.has_parameter(prm.name)]
        for prm in params:
            if prm.name not in DYNAMIC_LIMITS:
                return SetParametersResult(successful=False, reason=(
                    f'{prm.name} is read-only at run time: restart motor_node to change it'))
            changes[prm.name] = prm.value
        if not changes:
            return SetParametersResult(successful=True)
        wider = widening(self._startup_limits, changes, MOTOR_LIMITS)    # narrow only, never widen
        if wider:
            self._log([('warn', f'parameters {changes} refused: {wider}')])
            return SetParametersResult(successful=False, reason=wider)
        values = {name: self.get_parameter(name).value for name in DYNAMIC_LIMITS}
        values.update(changes)
        try:
            limits = _limits(values, self.get_parameter('pitch_rate_degps').value)
        except (LimitError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        ok, reason = self.ctl.set_limits(limits) if self.ctl is not None else \
            (True, 'applied at configure')
        level = 'info' if ok else 'warn'
        self._log([(level, f'parameters {changes}: ' + (reason if ok else f'refused: {reason}'))])
        return SetParametersResult(successful=ok, reason=reason)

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

    def _on_trial_event(self, msg: TrialEvent) -> None:
        self._trigger(msg.event == TrialEvent.START, f'window event {msg.event} of '
                      f'{msg.spec.trial_id}')

    def _trigger(self, high: bool, why: str) -> None:
        if self.ctl is None:
            return
        try:
            self.ctl.backend.trigger(self.trigger_output, high)
        except Exception as exc:   # the trigger is a record, not a safety function: a WARN
            self.get_logger().warn(f'galil.trigger_output {self.trigger_output}: '
                                   f'{"SB" if high else "CB"} failed ({why}): {exc}')

    def _on_set_wingbeat(self, req, resp):
        if not self.active and (self.ctl is None or req.frequency_hz != 0.0):
            return self._refusal(resp, f'set_wingbeat {req.frequency_hz}')
        resp.success, resp.message = self.ctl.set_wingbeat(self._now_ns(), req.frequency_hz)
        self._log([('info' if resp.success else 'warn',
                    f'set_wingbeat {req.frequency_hz}: {resp.message}')])
        return resp

    def _on_set_pitch(self, req, resp):
        if not self.active:
            return self._refusal(resp, f'set_pitch {req.pitch_rad}')
        resp.success, resp.message = self.ctl.set_pitch(self._now_ns(), req.pitch_rad)
        if self.sim_pitch_beside_hardware:
            resp.message += f' ({SIM_PITCH_WARNING})'
        self._log([('info' if resp.success else 'warn', f'set_pitch {req.pitch_rad}: {resp.message}')])
        self._log_prompts()
        return resp

    def _log_prompts(self) -> None:
        prompts = self.ctl.backend.pitch.prompts
        while prompts:
            self.get_logger().warn(prompts.pop(0))

    def _on_confirm_pitch(self, _req, resp):
        if self.ctl is None:
            return self._refusal(resp, 'confirm_pitch')
        try:
            resp.success, resp.message = True, self.ctl.backend.pitch.confirm(self._now_ns())
        except RuntimeError as exc:
            resp.success, resp.message = False, f'pitch_backend is {self.pitch_backend}: {exc}'
        self._log([('info' if resp.success else 'warn', f'confirm_pitch: {resp.message}')])
        return resp

    def _on_stop(self, _req, resp):
        if self.ctl is None:
            resp.success, resp.message = True, f'{state_label(self)}: no motor connected, nothing moves'
            return resp
        resp.success, resp.message = self.ctl.stop(self._now_ns())
        self.get_logger().info(f'stop: {resp.message}')
        return resp

    def _on_estop(self, _req, resp):
        if self.ctl is None:
            resp.success, resp.message = True, f'{state_label(self)}: no motor connected, nothing moves'
            return resp
        resp.success, resp.message = self.ctl.estop(self._now_ns())
        return resp

    def _on_reset(self, _req, resp):
        if self.ctl is None:
            return self._refusal(resp, 'reset')
        resp.success, resp.message = self.ctl.reset(self._now_ns())
        self.get_logger().info(f'reset: {resp.message}')
        return resp

    def _tick(self) -> None:
        if self.ctl is None:
            return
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
        self.rig_model.publish_joints(r.t_ns, r.pitch_rad, s.theta_rad)

    def _publish_diagnostics(self) -> None:
        tick, state = self._last_tick, state_label(self)
        if self.ctl is None or tick is None:
            text = f'{state}: not connected' + (f' ({self.lifecycle_error})' if self.lifecycle_error else '')
            self.diag.publish('wingbeat motor', ERROR if self.lifecycle_error else WARN, text, {
                'backend': self.backend_name, 'pitch_backend': self.pitch_backend,
                'lifecycle_state': state})
            return
        r, wd = tick.reading, self.ctl.watchdog
        if tick.mode in (Mode.FAULT, Mode.ESTOP):
            level, text = ERROR, f'{tick.mode.name}: {tick.reason}'
            if r.hold:
                text += f' (still: {r.hold})'
        elif not wd.enabled:
            level, text = WARN, 'watchdog disabled (watchdog_timeout_s = 0)'
        elif self.ctl.watchdog_stops:
            level, text = WARN, f'{tick.mode.name}; the watchdog stopped the wings {self.ctl.watchdog_stops} time(s)'
        else:
            level, text = OK, tick.mode.name
        if self.sim_pitch_beside_hardware:
            level, text = max(level, WARN), f'{SIM_PITCH_WARNING} (allow_sim_pitch): {text}'
        if not self.active:
            text = f'{state} (motion refused): {text}'
        self.diag.publish('wingbeat motor', level, text, {
            'lifecycle_state': state, 'backend': self.backend_name, 'pitch_backend': self.pitch_backend,
            'pitch_simulated': self.ctl.backend.pitch.simulated, 'mode': tick.mode.name,
            'hold': r.hold, 'estop_input': r.estop_input,
            'frequency_hz': f'{r.frequency_hz:.4f}', 'setpoint_hz': f'{r.frequency_setpoint_hz:.4f}',
            'pitch_rad': f'{r.pitch_rad:.4f}', 'watchdog_armed': wd.armed,
            'motion_lease_s': f'{self.ctl.backend.lease_s:g}',
            'phase_source': getattr(self.ctl.backend, 'phase_source', self.backend_name),
            'heartbeat_age_s': f'{wd.age_s(self._now_ns()):.3f}'})

    # -- shutdown -----------------------------------------------------------------------------
    def safe_shutdown(self, executor) -> None:
        """Ramp the wings to zero (keep publishing state) before the process exits, from any
        lifecycle state (SIGINT, SIGTERM, an exception, the shutdown transition)."""
        log = self.get_logger()
        self.active = False
        if self.ctl is None:          # unconfigured: nothing connected, nothing moves
            for pub in (self.pub_beat, self.pub_state):
                pub.close(drain_s=1.0)
            return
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
        if self.trigger_output:
            self._trigger(False, 'shutdown')
        self.release()
        for pub in (self.pub_beat, self.pub_state, self.rig_model):
            pub.close(drain_s=1.0)


def main(args=None) -> int:
    return run(MotorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
