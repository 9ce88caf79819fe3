"""The motor's decisions, without ROS: limits, modes, watchdog, and the backend they drive.

Every command returns ``(accepted, message)`` at once; the backend then moves with a ramp.
``tick`` is called at the state rate: it polls the backend, enforces the watchdog, latches
device faults and returns the reading plus log lines for the node to publish.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from flap_motor.backends.base import MotorBackend, MotorReading
from flap_motor.limits import LimitError, MotorLimits
from flap_motor.state_machine import CommandRefused, Mode, MotorStateMachine
from flap_motor.watchdog import Watchdog


@dataclass
class Tick:
    reading: MotorReading
    mode: Mode
    reason: str
    logs: list[tuple[str, str]] = field(default_factory=list)   # (level, text)


class MotorController:
    """Wingbeat motor and pitch arm behind limits, a state machine and a heartbeat lease."""

    def __init__(self, backend: MotorBackend, limits: MotorLimits, watchdog: Watchdog) -> None:
        self.backend = backend
        self.limits = limits
        self.watchdog = watchdog
        self.sm = MotorStateMachine()
        self._logs: list[tuple[str, str]] = []
        self._last: Optional[MotorReading] = None
        self.watchdog_stops = 0

    # -- commands -----------------------------------------------------------------------------
    def set_wingbeat(self, t_ns: int, frequency_hz: float) -> tuple[bool, str]:
        try:
            self.sm.require_commandable()
            f = self.limits.check_frequency(frequency_hz)
        except (LimitError, CommandRefused) as exc:
            return False, str(exc)
        try:
            self.backend.set_frequency(t_ns, f, self.limits.acceleration_hzps)
        except ValueError as exc:   # refused before sending (e.g. a rate the device cannot do)
            return False, f'set_wingbeat {f} Hz refused: {exc}'
        except Exception as exc:   # device error: latch FAULT, try to stop
            return False, self._device_fault(t_ns, f'set_wingbeat {f} Hz: {exc}')
        if f > 0:
            self.watchdog.arm(t_ns)
        else:
            self.watchdog.disarm()
        rate = self.backend.quantised_rate(self.limits.acceleration_hzps)
        return True, (f'ramping to {f} Hz at {rate:g} Hz/s'
                      + ('' if f > 0 else ', parking the wings at midstroke'))

    def set_pitch(self, t_ns: int, pitch_rad: float) -> tuple[bool, str]:
        try:
            self.sm.require_commandable()
            p = self.limits.check_pitch(pitch_rad)
        except (LimitError, CommandRefused) as exc:
            return False, str(exc)
        try:
            self.backend.set_pitch(t_ns, p)
        except Exception as exc:
            return False, self._device_fault(t_ns, f'set_pitch {p} rad: {exc}')
        return True, f'moving pitch to {p:.4f} rad ({math.degrees(p):.2f} deg)'

    def stop(self, t_ns: int, why: str = '/motor/stop') -> tuple[bool, str]:
        """Ramp the wings to zero now (allowed in every mode)."""
        self.watchdog.disarm()
        if self.sm.mode == Mode.ESTOP:
            return True, 'already stopping at the e-stop rate (ESTOP)'
        try:
            self.backend.stop(t_ns, self.limits.acceleration_hzps)
        except Exception as exc:
            return False, self._device_fault(t_ns, f'stop ({why}): {exc}')
        return True, f'stopping at {self.limits.acceleration_hzps} Hz/s ({why})'

    def estop(self, t_ns: int, why: str = '/motor/estop') -> tuple[bool, str]:
        """Fastest safe stop; latches ESTOP until ``reset``."""
        self.watchdog.disarm()
        self.sm.estop(f'e-stop: {why}')
        self._logs.append(('error', f'E-STOP ({why}): stopping at '
                                    f'{self.limits.estop_deceleration_hzps} Hz/s; /motor/reset '
                                    'clears it once the wings stand still'))
        try:
            self.backend.estop(t_ns, self.limits.estop_deceleration_hzps)
        except Exception as exc:
            msg = f'e-stop sent but the controller failed: {exc}; CUT MOTOR POWER'
            self._logs.append(('error', msg))
            return False, msg
        return True, f'ESTOP latched; stopping at {self.limits.estop_deceleration_hzps} Hz/s'

    def reset(self, t_ns: int) -> tuple[bool, str]:
        if not self.sm.latched:
            return True, f'nothing to reset (mode {self.sm.mode.name})'
        moving = self._last.moving if self._last is not None else False
        if self._last is not None and self._last.hold:
            return False, f'reset refused: {self._last.hold}'
        if self._last is not None and self._last.estop_input:
            return False, 'reset refused: the hardware e-stop input is still active; release it'
        try:
            self.sm.reset(moving)
        except CommandRefused as exc:
            return False, str(exc)
        self._logs.append(('warn', 'reset: FAULT/ESTOP cleared, motor IDLE'))
        return True, 'reset: motor IDLE'

    def set_limits(self, limits: MotorLimits) -> tuple[bool, str]:
        """Apply new limits at once; refused if the current motion or setpoint violates them."""
        last = self._last
        if last is not None:
            f = max(last.frequency_setpoint_hz, last.frequency_hz)
            if f > limits.max_frequency_hz:
                return False, (f'the wings run at {f:.3f} Hz, above the new max_frequency_hz = '
                               f'{limits.max_frequency_hz} Hz: slow them down first')
            for what, p in (('setpoint', last.pitch_setpoint_rad), ('angle', last.pitch_rad)):
                if math.isnan(p):
                    continue
                try:
                    limits.check_pitch(p)
                except LimitError as exc:
                    return False, f'the current pitch {what} is outside the new range: {exc}'
        try:
            self.backend.quantised_rate(limits.acceleration_hzps)
            self.backend.quantised_rate(limits.estop_deceleration_hzps)
        except ValueError as exc:
            return False, str(exc)
        self.limits = limits
        return True, 'limits applied'

    def heartbeat(self, t_ns: int) -> None:
        self.watchdog.feed(t_ns)

    # -- periodic -----------------------------------------------------------------------------
    def tick(self, t_ns: int) -> Tick:
        if self.watchdog.expired(t_ns):
            age = self.watchdog.age_s(t_ns)
            self.watchdog_stops += 1
            self._logs.append(('error', f'watchdog: no heartbeat on /motor/heartbeat for '
                                        f'{age:.2f} s (watchdog_timeout_s = '
                                        f'{self.watchdog.timeout_ns / 1e9} s): stopping the wings'))
            self.stop(t_ns, 'watchdog')
        try:
            reading = self.backend.poll(t_ns)
        except Exception as exc:
            reading = self._stale(t_ns, f'reading the controller failed: {exc}')
        if reading.estop_input and self.sm.mode != Mode.ESTOP:
            self.estop(t_ns, 'hardware e-stop input (galil.estop_input)')
        if reading.fault and not self.sm.latched:
            self._device_fault(t_ns, reading.fault)
        self._last = reading
        mode = self.sm.update(reading.frequency_hz, reading.frequency_setpoint_hz,
                              reading.frequency_settled and reading.pitch_settled)
        logs, self._logs = self._logs, []
        return Tick(reading, mode, self.sm.reason, logs)

    # -- helpers ------------------------------------------------------------------------------
    def _device_fault(self, t_ns: int, text: str) -> str:
        self.sm.fault(text)
        self.watchdog.disarm()
        self._logs.append(('error', f'FAULT: {text}; stopping the wings (no parking move, '
                                    'motor off once stopped)'))
        try:   # the stop without any further motion (a backend's fault_stop: then motor off)
            getattr(self.backend, 'fault_stop', self.backend.estop)(t_ns, self.limits.acceleration_hzps)
        except Exception as exc:
            self._logs.append(('error', f'stop after the fault failed too: {exc}; CUT MOTOR POWER'))
        return f'FAULT: {text}'

    def _stale(self, t_ns: int, fault: str) -> MotorReading:
        last = self._last
        if last is None:
            return MotorReading(t_ns, 0.0, 0.0, 0.0, 0.0, False, 0.0, 0.0, False, [], fault)
        return MotorReading(t_ns, last.phase_rad, last.frequency_hz, 0.0,
                            last.frequency_setpoint_hz, False, last.pitch_rad,
                            last.pitch_setpoint_rad, False, [], fault)
