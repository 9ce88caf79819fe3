"""The tunnel's decisions, without ROS: the fan backend, the wind measurement, limits and a lease.

Fan backends: ``sim`` (SimTunnel), ``manual`` (the operator sets the fan, ManualTunnel) and
``abb`` (AbbFan; m/s -> rpm through the FanCalibration). Wind sources: ``sim`` (the sim fan's
speed), ``pitot`` (PitotWind), ``speed`` (MeasuredSpeed: the tunnel program's own measured
speed), ``operator`` (the value the operator confirms) and ``setpoint``
(no measurement: the commanded speed, never ``at_setpoint``).

Whenever ``fault`` is non-empty the reported wind speed is NaN: nothing downstream may take a
fan that tripped, a lost drive or a stale pitot for a steady freestream. A drive fault or a
lost connection latches until ``reset``; a stale measurement clears when data flows again.
The lease: while the fan is commanded above 0 a heartbeat must arrive within the watchdog
timeout, else the fan is ramped down (``watchdog_timeout_s = 0`` disables it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Union

from flap_motor.air import Air, AirState
from flap_motor.backends.abb_fan import AbbFan, AbbStatus, FanError, FanRefused
from flap_motor.fan_calibration import CalibrationError, FanCalibration
from flap_motor.limits import LimitError, TunnelLimits
from flap_motor.pitot import PitotWind
from flap_motor.tunnel import TunnelFan
from flap_motor.watchdog import Watchdog

from flap_common.timeutil import NS

WIND_SOURCES = ('sim', 'pitot', 'speed', 'operator', 'setpoint')


@dataclass
class TunnelTick:
    wind_speed_mps: float
    setpoint_mps: float
    at_setpoint: bool
    source: str
    air: Air
    fault: str
    waiting_for_operator: bool
    fan: dict = field(default_factory=dict)          # fan/drive values for /diagnostics
    warnings: list = field(default_factory=list)     # non-fatal conditions for /diagnostics
    logs: list = field(default_factory=list)         # (level, text)


class TunnelController:
    """One tunnel: commands return (accepted, message) at once; ``tick`` runs at the state rate."""

    def __init__(self, backend: str, wind_source: str, fan: Union[TunnelFan, AbbFan], limits: TunnelLimits, air: AirState,
                 watchdog: Watchdog, band_mps: float, pitot: Optional[PitotWind] = None,
                 calibration: Optional[FanCalibration] = None, reconnect_max_s: float = 10.0) -> None:
        if wind_source not in WIND_SOURCES:
            raise ValueError(f'wind_source {wind_source!r} is not one of {list(WIND_SOURCES)}')
        if wind_source == 'sim' and backend != 'sim':
            raise ValueError(f'wind_source sim needs backend sim (backend is {backend}): a real fan '
                             'needs a measured wind (pitot or operator) or, knowingly, setpoint')
        if wind_source in ('pitot', 'speed') and pitot is None:
            raise ValueError(f'wind_source {wind_source} needs its measurement (PitotWind or '
                             'MeasuredSpeed)')
        if backend == 'abb' and (calibration is None or not isinstance(fan, AbbFan)):
            raise ValueError('backend abb needs an AbbFan and a fan calibration table '
                             '(abb.calibration_file)')
        self.backend, self.source, self.fan = backend, wind_source, fan
        self.limits, self.air, self.watchdog, self.band = limits, air, watchdog, band_mps
        self.pitot, self.calibration = pitot, calibration
        self.setpoint = 0.0
        self.latched = ''                    # drive fault / lost drive, until reset
        self.watchdog_stops = 0
        self._confirmed: Optional[float] = 0.0 if wind_source == 'operator' else None
        self._confirmed_read = True          # False: confirmed without a reading (operator_setpoint)
        self._logs: list[tuple[str, str]] = []
        self._last_abb: Optional[AbbStatus] = None
        self._reconnect_ns = 0
        self._conn_error = ''
        self._stale = ''
        self._backoff_s = 1.0
        self.reconnect_max_s = reconnect_max_s

    # -- commands -----------------------------------------------------------------------------
    @property
    def needs_operator(self) -> bool:
        return self.backend == 'manual' or self.source == 'operator'

    def set_wind_speed(self, t_ns: int, u: float) -> tuple[bool, str]:
        try:
            u = self.limits.check_wind_speed(u)
        except LimitError as exc:
            return False, str(exc)
        if self.latched and u > 0:
            return False, f'tunnel FAULT: {self.latched}; fix it, then call /tunnel/reset'
        try:
            if self.backend == 'abb':
                rpm = self.calibration.rpm_for(u)
                if rpm > self.fan.cfg.max_rpm:
                    raise FanRefused(f'wind speed {u:g} m/s needs {rpm:.1f} rpm (table '
                                     f'{self.calibration.source}): above abb.max_rpm = '
                                     f'{self.fan.cfg.max_rpm:g} rpm')
                if not self.fan.connected:   # a stop cannot be confirmed either
                    raise FanRefused(f'{self.fan.where} is not connected (retrying): '
                                     f'{self._conn_error or "no connection yet"}')
                msg = self.fan.set_rpm(t_ns, rpm)
            else:
                self.fan.command(t_ns, u)
                msg = f'wind speed setpoint {u:g} m/s'
        except (CalibrationError, FanRefused) as exc:
            return False, str(exc)
        except FanError as exc:   # the drive refused a write (still connected) or the link broke
            return (False, str(exc)) if self.fan.connected else (False, self._fault(t_ns, str(exc)))
        self.setpoint = u
        if u > 0:
            self.watchdog.arm(t_ns)
        else:
            self.watchdog.disarm()
        if self.source == 'operator' and u != self._confirmed:
            self._confirmed = None
        if self.needs_operator and self._pending():
            msg = f'{msg}; {self.prompt()}'
        return True, msg

    def prompt(self) -> str:
        if self.backend == 'manual':
            what = f'set the tunnel fan to {self.setpoint:.2f} m/s, wait until the flow is steady'
        else:
            what = f'wait until the flow is steady at {self.setpoint:.2f} m/s'
        give = (', or /tunnel/confirm_wind_speed (flap_msgs/SetWindSpeed) with the speed the '
                "tunnel's display reads") if self.source == 'operator' else ''
        return f'OPERATOR: {what}, then call /tunnel/confirm (std_srvs/Trigger){give}'

    def _pending(self) -> bool:
        if self.backend == 'manual' and self.fan.pending:
            return True
        return self.source == 'operator' and self._confirmed is None

    def confirm(self, t_ns: int, measured_mps: Optional[float] = None) -> tuple[bool, str]:
        """The operator confirms the fan (manual) and/or gives the measured speed (operator)."""
        if not self.needs_operator:
            return False, (f'nothing to confirm: backend {self.backend} with wind_source '
                           f'{self.source} needs no operator')
        if measured_mps is not None:
            if self.source != 'operator':
                return False, f'wind_source is {self.source}: a confirmed speed would not be used'
            if not (math.isfinite(measured_mps) and 0.0 <= measured_mps <= 2 * self.limits.max_wind_speed_mps):
                return False, f'confirmed wind speed {measured_mps!r} m/s is not plausible'
        if not self._pending():
            return True, f'nothing to confirm: tunnel already confirmed at {self.setpoint:.2f} m/s'
        if self.backend == 'manual':
            self.fan.confirm(t_ns)
        if self.source == 'operator':
            self._confirmed = self.setpoint if measured_mps is None else float(measured_mps)
            self._confirmed_read = measured_mps is not None or self.setpoint == 0.0
            return True, f'confirmed: wind speed {self._confirmed:.2f} m/s (operator)'
        return True, f'confirmed: tunnel fan at {self.setpoint:.2f} m/s'

    def stop(self, t_ns: int, why: str) -> tuple[bool, str]:
        """Fan to 0 now (lease lapse, shutdown, fault). Never refused for a latched fault."""
        self.watchdog.disarm()
        self.setpoint = 0.0
        if self.source == 'operator':
            self._confirmed = None if self.backend == 'manual' else 0.0
        try:
            if self.backend == 'abb':
                if not self.fan.connected:
                    return False, f'{why}: {self.fan.where} not connected: the stop could not be sent'
                return True, f'{why}: {self.fan.stop(t_ns)}'
            self.fan.command(t_ns, 0.0)
            return True, f'{why}: fan to 0 m/s'
        except FanError as exc:
            return False, f'{why}: the stop failed: {exc}'

    def reset(self, t_ns: int) -> tuple[bool, str]:
        if not self.latched:
            return True, 'nothing to reset'
        if self.backend == 'abb':
            if not self.fan.connected:
                return False, f'cannot reset: {self.fan.where} is not connected yet (retrying)'
            try:
                sw = self.fan.reset_fault(t_ns)
            except FanError as exc:
                return False, f'reset failed: {exc}'
            if sw.tripped:
                return False, (f'the drive is still tripped after the reset pulse ({sw.describe()}): '
                               'clear the cause (see the panel), then reset again')
        old, self.latched = self.latched, ''
        self._logs.append(('warn', f'reset: tunnel fault cleared ({old})'))
        return True, 'tunnel fault cleared; the fan is stopped'

    def drain_logs(self) -> list[tuple[str, str]]:
        """Log lines produced by commands since the last tick (the node logs them)."""
        logs, self._logs = self._logs, []
        return logs

    @property
    def drive_status(self) -> Optional[AbbStatus]:
        """The ABB drive's last polled status (None before the first poll or for other fans)."""
        return self._last_abb

    def heartbeat(self, t_ns: int) -> None:
        self.watchdog.feed(t_ns)

    def set_max_wind_speed(self, max_mps: float) -> tuple[bool, str]:
        """Apply a new limit at once; refused while the setpoint is above it."""
        try:
            new = TunnelLimits(max_wind_speed_mps=max_mps)
        except LimitError as exc:
            return False, str(exc)
        if self.setpoint > new.max_wind_speed_mps:
            return False, (f'max_wind_speed_mps {max_mps:g} refused: the tunnel is commanded to '
                           f'{self.setpoint:g} m/s; lower the wind speed first')
        self.limits = new
        return True, ''

    # -- periodic -----------------------------------------------------------------------------
    def tick(self, t_ns: int) -> TunnelTick:
        if self.watchdog.expired(t_ns):
            self.watchdog_stops += 1
            age = self.watchdog.age_s(t_ns)
            ok, text = self.stop(t_ns, 'watchdog')
            self._logs.append(('error', f'watchdog: no heartbeat for {age:.2f} s (watchdog_timeout_s '
                                        f'= {self.watchdog.timeout_ns / NS:g} s): ramping the fan down; {text}'
                               + ('' if self.backend != 'manual' else '; OPERATOR: switch the tunnel fan off')))
        air = self.air.read(t_ns)
        fan_info: dict = {}
        warnings: list[str] = [f'{s} stopped publishing: using the parameter'
                               for s in self.air.stale_sensors(t_ns)]
        at_ref = True
        model = None
        if self.backend == 'abb':
            at_ref, fan_info = self._tick_abb(t_ns)
        elif self.backend == 'sim':
            model = self.fan.read(t_ns)          # the sim's instrument (noise included) and fan
        waiting = self.needs_operator and self._pending()
        fault = self.latched
        if self.backend == 'abb' and not self.fan.connected:
            fault = fault or f'{self.fan.where} not connected: {self._conn_error}'
        if self.source == 'sim':
            # at the setpoint as a drive says it (the fan at its reference): the air's wander
            # about it, beyond the band at high speed, must not keep a SET_WIND waiting
            u = model.wind_speed_mps if model is not None else math.nan
            at = model is not None and model.at_setpoint
        elif self.source in ('pitot', 'speed'):
            u, stale = self.pitot.speed(t_ns, air.density_kgpm3)
            fault = fault or stale
            at = not stale and at_ref and not waiting and abs(u - self.setpoint) <= self.band
            if not stale and at_ref and not waiting and not at and self.backend == 'abb' \
                    and self._last_abb is not None and self._last_abb.at_reference:
                warnings.append(f'the drive is at its reference but the {self.source} reads {u:.2f} m/s for '
                                f'a setpoint of {self.setpoint:.2f} m/s: recalibrate the fan table')
        elif self.source == 'operator':
            u = self._confirmed if self._confirmed is not None else math.nan
            at = self._confirmed is not None and at_ref
        else:   # setpoint: nothing measured
            u, at = self.setpoint, False
            warnings.append('wind speed NOT MEASURED (wind_source setpoint): the state reports the '
                            'commanded speed; trials are marked "wind speed not measured"')
        if fault != self._stale:
            if fault and not self.latched:
                self._logs.append(('error', f'wind speed unknown: {fault}'))
            elif not fault:
                self._logs.append(('info', 'tunnel healthy again: the wind speed is known'))
            self._stale = fault
        if fault:
            u, at = math.nan, False
        logs, self._logs = self._logs, []
        source = self.source
        if source == 'operator' and self._confirmed is not None and not self._confirmed_read:
            source = 'operator_setpoint'    # confirmed by Trigger, no reading: the setpoint, NOT measured
        return TunnelTick(u, self.setpoint, at, source, air, fault, waiting, fan_info,
                          warnings, logs)

    def _tick_abb(self, t_ns: int) -> tuple[bool, dict]:
        fan: AbbFan = self.fan
        if not fan.connected:
            if t_ns >= self._reconnect_ns:
                try:
                    self._logs.extend(fan.connect(t_ns))
                    self._backoff_s, self._conn_error = 1.0, ''
                    if self.latched:
                        self._logs.append(('warn', f'{fan.where} reconnected; the fan is stopped; '
                                                   'call /tunnel/reset to clear the fault'))
                except FanError as exc:
                    self._conn_error = str(exc)
                    self._reconnect_ns = t_ns + int(self._backoff_s * NS)
                    msg = f'{exc}; retrying in {self._backoff_s:g} s'
                    self._backoff_s = min(2 * self._backoff_s, self.reconnect_max_s)
                    if self._last_abb is not None or self.setpoint > 0:
                        self._fault(t_ns, str(exc))
                    self._logs.append(('error', msg))
                    return False, {'connected': False, 'error': str(exc)}
            else:
                return False, {'connected': False, 'error': self._conn_error}
        try:
            st = fan.poll(t_ns)
        except FanError as exc:
            self._conn_error = str(exc)
            self._fault(t_ns, str(exc))
            self._reconnect_ns = t_ns + int(self._backoff_s * NS)
            return False, {'connected': False, 'error': str(exc)}
        self._last_abb = st
        self._logs.extend(st.logs)
        if st.fault and not self.latched:
            self._fault(t_ns, st.fault)
        a = st.actuals
        info = {'connected': True, 'drive_state': st.status.describe(), 'phase': st.phase,
                'commanded_rpm': f'{st.commanded_rpm:.1f}', 'speed_rpm': f'{a.speed_rpm:.0f}',
                'output_frequency_hz': f'{a.output_frequency_hz:.1f}', 'current_a': f'{a.current_a:.1f}',
                'torque_pct': f'{a.torque_pct:.1f}', 'power_kw': f'{a.power_kw:.1f}',
                'at_reference': st.at_reference, 'ref1_max': fan.ref1_max}
        at_ref = st.at_reference if self.setpoint > 0 else (st.phase == 'stopped')
        return at_ref, info

    def _fault(self, t_ns: int, text: str) -> str:
        if not self.latched:
            self.latched = text
            self._logs.append(('error', f'FAULT: {text}; ramping the fan down (/tunnel/reset clears '
                                        'the fault once the cause is fixed)'))
            ok, msg = self.stop(t_ns, 'fault')
            if not ok:
                self._logs.append(('error', f'{msg}. CHECK THE FAN: the drive\'s own comm-loss '
                                            'function is all that stops it now'))
        self.setpoint = 0.0
        self.watchdog.disarm()
        return f'FAULT: {text}'
