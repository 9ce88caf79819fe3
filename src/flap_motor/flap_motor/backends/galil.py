"""Wingbeat motor on a Galil DMC-41x3 axis (stepper in jog mode); pitch arm on a second Galil
axis (GalilPitchAxis) or simulated.

Frequency -> jog speed: counts/s = f * counts_per_wingbeat, where counts_per_wingbeat =
counts_per_rev (steps x microsteps) * gear_ratio (motor revolutions per crank revolution).
Ramp rate [Hz/s] -> AC/DC [counts/s^2] the same way. Commands: SH (servo here, enable),
AC/DC/JG (accel, decel, jog speed), BG (begin; only when the axis stands still: MG _BG),
ST (stop with DC), MO (motor off, after an e-stop once the axis stands still), and for
parking SP/PR/BG (a relative move at low speed onto the next midstroke position).
Read back: TP (position) gives the wing phase, phase = 2 pi (TP - top_counts) /
counts_per_wingbeat, and TV (velocity) the frequency. Wingbeat instants are where TP crosses
top_counts + n counts_per_wingbeat, interpolated linearly between two polls (so their
accuracy is the poll latency jitter, about a millisecond, not the sim's exact roots).

A start commanded while the axis is still stopping or parking is deferred: the axis finishes
(or is stopped), then the jog begins (a Galil refuses BG while the axis moves).
"""
from __future__ import annotations

import math
import time
from typing import Optional, Sequence

from flap_motor.backends.base import MotorReading
from flap_motor.backends.galil_client import GalilClient
from flap_common.kinematics import KINEMATICS, TWO_PI, midstroke_phases
from flap_motor.ramp import NS, Crossing


def _is_moving(client: GalilClient, axis: str) -> bool:
    return client.query_float(f'MG _BG{axis}') != 0


class GalilPitchAxis:
    """Body pitch on a Galil axis in position mode (PA/SP/BG, TP read back)."""

    def __init__(self, client: GalilClient, axis: str, counts_per_rad: float, zero_counts: float,
                 rate_radps: float, settle_s: float, t_ns: int) -> None:
        if not (counts_per_rad != 0 and math.isfinite(counts_per_rad)):
            raise ValueError(f'pitch counts per radian must be non-zero, got {counts_per_rad!r}')
        self.client, self.axis = client, axis
        self.cpr, self.zero = float(counts_per_rad), float(zero_counts)
        self.rate, self.settle_ns = rate_radps, int(round(settle_s * NS))
        self.client.command(f'SH{axis}')
        self._pos = self._read()
        self.setpoint = self._pos
        self._pending: Optional[float] = None
        self._moving = False
        self._arrived_ns: Optional[int] = int(t_ns) - self.settle_ns

    def _read(self) -> float:
        return (self.client.query_float(f'TP{self.axis}') - self.zero) / self.cpr

    def command(self, t_ns: int, pitch_rad: float) -> None:
        self.setpoint, self._arrived_ns = pitch_rad, None
        if self._moving or _is_moving(self.client, self.axis):
            self.client.command(f'ST{self.axis}')
            self._pending, self._moving = pitch_rad, False
        else:
            self._begin(pitch_rad)

    def _begin(self, pitch_rad: float) -> None:
        ax = self.axis
        self.client.command(f'SP{ax}={max(1, int(round(abs(self.rate * self.cpr))))}')
        self.client.command(f'PA{ax}={int(round(self.zero + pitch_rad * self.cpr))}')
        self.client.command(f'BG{ax}')
        self._pending, self._moving = None, True

    def update(self, t_ns: int) -> None:
        self._pos = self._read()
        if self._pending is not None and not _is_moving(self.client, self.axis):
            self._begin(self._pending)
        elif self._moving and not _is_moving(self.client, self.axis):
            self._moving, self._arrived_ns = False, int(t_ns)

    def position(self, t_ns: int) -> float:
        return self._pos

    def settled(self, t_ns: int) -> bool:
        return self._arrived_ns is not None and t_ns >= self._arrived_ns + self.settle_ns


class GalilMotor:
    """MotorBackend for a Galil axis. Device errors raise GalilError (the node latches FAULT)."""

    def __init__(self, client: GalilClient, axis: str, counts_per_wingbeat: float,
                 top_counts: float, kinematics: str, pitch, t_ns: int,
                 park_speed_hz: float = 0.25) -> None:
        if kinematics not in KINEMATICS:
            raise ValueError(f'unknown kinematics {kinematics!r}; use one of {KINEMATICS}')
        if not (counts_per_wingbeat > 0 and math.isfinite(counts_per_wingbeat)):
            raise ValueError(f'counts per wingbeat must be > 0, got {counts_per_wingbeat!r}')
        self.client, self.axis = client, axis
        self.cpw, self.top = float(counts_per_wingbeat), float(top_counts)
        self.kinematics = kinematics
        self._parks: Sequence[float] = tuple(p / TWO_PI for p in midstroke_phases(kinematics))
        self.park_speed_hz = park_speed_hz
        self.pitch = pitch
        self._setpoint = 0.0
        self._rate = 0.0
        self._state = 'idle'        # idle | jog | stopping | parking
        self._begin_pending = False
        self._motor_off_pending = False
        self.client.command(f'SH{axis}')
        self._servo_on = True
        tp = self.client.query_float(f'TP{axis}')
        self._prev = (int(t_ns), tp)
        self._count_at = math.floor((tp - self.top) / self.cpw)
        self._index = 0
        self._last_cross_ns: Optional[int] = None

    def _enable(self) -> None:
        """Servo on again (SH) if an e-stop or fault switched the motor off (MO)."""
        if not self._servo_on:
            self.client.command(f'SH{self.axis}')
            self._servo_on = True

    def _counts(self, per_wingbeat: float) -> int:
        return max(1, int(round(per_wingbeat * self.cpw)))

    # -- commands -----------------------------------------------------------------------------
    def set_frequency(self, t_ns: int, frequency_hz: float, rate_hzps: float) -> None:
        if frequency_hz == 0.0:
            self.stop(t_ns, rate_hzps)
            return
        a, ax = self._counts(rate_hzps), self.axis
        self._enable()
        if self._state == 'parking':       # a position move: stop it, then jog
            self.client.command(f'ST{ax}')
            self._state = 'stopping'
        self.client.command(f'AC{ax}={a}')
        self.client.command(f'DC{ax}={a}')
        self.client.command(f'JG{ax}={self._counts(frequency_hz)}')
        if self._state == 'jog':
            pass                           # jogging: the new speed applies at once
        elif _is_moving(self.client, ax):
            self._begin_pending = True     # still stopping: begin once it stands still
        else:
            self.client.command(f'BG{ax}')
            self._state = 'jog'
        self._setpoint, self._rate = frequency_hz, rate_hzps
        self._motor_off_pending = False

    def stop(self, t_ns: int, rate_hzps: float) -> None:
        """Ramp down at ``rate_hzps``, then park at the next midstroke position."""
        self._halt(rate_hzps)

    def estop(self, t_ns: int, rate_hzps: float) -> None:
        """Stop at the e-stop deceleration; the motor is switched off (MO) once stopped."""
        self._halt(rate_hzps)
        self._motor_off_pending = True

    def _halt(self, rate_hzps: float) -> None:
        self._setpoint, self._rate, self._begin_pending = 0.0, rate_hzps, False
        self.client.command(f'DC{self.axis}={self._counts(rate_hzps)}')
        self.client.command(f'ST{self.axis}')
        self._state = 'stopping'

    def set_pitch(self, t_ns: int, pitch_rad: float) -> None:
        self.pitch.command(t_ns, pitch_rad)

    # -- read back ----------------------------------------------------------------------------
    def poll(self, t_ns: int) -> MotorReading:
        ax = self.axis
        m0 = time.monotonic_ns()
        tp = self.client.query_float(f'TP{ax}')
        t_tp = int(t_ns) + (time.monotonic_ns() - m0) // 2   # TP sampled mid round trip
        tv = self.client.query_float(f'TV{ax}')
        f = abs(tv) / self.cpw
        crossings = self._crossings(t_tp, tp)
        if self._state in ('stopping', 'parking') and tv == 0 and not _is_moving(self.client, ax):
            self._at_rest(tp)
        update = getattr(self.pitch, 'update', None)
        if update is not None:
            update(t_ns)
        if self._setpoint == 0:
            settled = self._state == 'idle'
            fdot = 0.0 if self._state != 'stopping' or tv == 0 else -self._rate
        else:
            settled = self._state == 'jog' and abs(f - self._setpoint) <= 0.002 * self._setpoint
            fdot = 0.0 if settled else (self._rate if f < self._setpoint else -self._rate)
        cycles = (tp - self.top) / self.cpw
        return MotorReading(
            t_ns=int(t_ns), phase_rad=TWO_PI * (cycles - math.floor(cycles)), frequency_hz=f,
            frequency_rate_hzps=fdot, frequency_setpoint_hz=self._setpoint,
            frequency_settled=settled, pitch_rad=self.pitch.position(t_ns),
            pitch_setpoint_rad=self.pitch.setpoint, pitch_settled=self.pitch.settled(t_ns),
            crossings=crossings)

    def _at_rest(self, tp: float) -> None:
        """The axis stands still after a stop or a park move: begin, park, or switch off."""
        ax = self.axis
        if self._begin_pending:
            self.client.command(f'BG{ax}')
            self._state, self._begin_pending = 'jog', False
        elif self._motor_off_pending:
            self.client.command(f'MO{ax}')
            self._state, self._motor_off_pending, self._servo_on = 'idle', False, False
        elif self._state == 'stopping':
            delta = int(round(self._park_target(tp) - tp))
            if delta >= 1:
                self._enable()
                self.client.command(f'SP{ax}={self._counts(self.park_speed_hz)}')
                self.client.command(f'PR{ax}={delta}')
                self.client.command(f'BG{ax}')
                self._state = 'parking'
            else:
                self._state = 'idle'
        else:
            self._state = 'idle'

    def _park_target(self, tp: float) -> float:
        """Next position (counts, forward) where the wing is at midstroke."""
        cycles = (tp - self.top) / self.cpw
        base = math.floor(cycles)
        targets = [base + k + p for k in (0, 1) for p in self._parks]
        return self.top + self.cpw * min(c for c in targets if c >= cycles - 0.5 / self.cpw)

    def _crossings(self, t_ns: int, tp: float) -> list[Crossing]:
        t0, p0 = self._prev
        self._prev = (t_ns, tp)
        now = math.floor((tp - self.top) / self.cpw)
        out: list[Crossing] = []
        while self._count_at < now:          # forward motion only counts wingbeats
            n = self._count_at + 1
            p_n = self.top + n * self.cpw
            frac = (p_n - p0) / (tp - p0) if tp != p0 else 1.0
            t_cross = t0 + int(round(min(max(frac, 0.0), 1.0) * (t_ns - t0)))
            period = ((t_cross - self._last_cross_ns) / NS if self._last_cross_ns is not None
                      else math.nan)
            self._index += 1
            out.append(Crossing(self._index, t_cross, period))
            self._last_cross_ns, self._count_at = t_cross, n
        if now < self._count_at:             # moved backwards (by hand): re-anchor
            self._count_at = now
        return out

    def close(self) -> None:
        self.client.close()
