"""Wingbeat motor on a Galil DMC-41x3 axis (stepper in jog mode), pitch arm simulated.

Frequency -> jog speed: counts/s = f * counts_per_wingbeat, where counts_per_wingbeat =
counts_per_rev (steps x microsteps) * gear_ratio (motor revolutions per crank revolution).
Ramp rate [Hz/s] -> AC/DC [counts/s^2] the same way. Commands: SH (servo here, enable),
AC/DC/JG (accel, decel, jog speed), BG (begin, only when the axis is not already moving:
MG _BG), ST (stop with DC), MO (motor off, after an e-stop once the axis stands still).
Read back: TP (position) gives the wing phase, phase = 2 pi (TP - top_counts) /
counts_per_wingbeat, and TV (velocity) the frequency. Wingbeat instants are where TP crosses
top_counts + n counts_per_wingbeat, interpolated linearly between two polls (so their
accuracy is the poll latency jitter, about a millisecond, not the sim's exact roots).
"""
from __future__ import annotations

import math

from flap_motor.backends.base import MotorReading
from flap_motor.backends.galil_client import GalilClient
from flap_motor.backends.sim_pitch import SimPitchArm
from flap_motor.kinematics import KINEMATICS, TWO_PI
from flap_motor.ramp import NS, Crossing


class GalilMotor:
    """MotorBackend for a Galil axis. Device errors raise GalilError (the node latches FAULT)."""

    def __init__(self, client: GalilClient, axis: str, counts_per_wingbeat: float,
                 top_counts: float, kinematics: str, pitch: SimPitchArm, t_ns: int) -> None:
        if kinematics not in KINEMATICS:
            raise ValueError(f'unknown kinematics {kinematics!r}; use one of {KINEMATICS}')
        if not (counts_per_wingbeat > 0 and math.isfinite(counts_per_wingbeat)):
            raise ValueError(f'counts per wingbeat must be > 0, got {counts_per_wingbeat!r}')
        self.client, self.axis = client, axis
        self.cpw, self.top = float(counts_per_wingbeat), float(top_counts)
        self.kinematics = kinematics
        self.pitch = pitch
        self._setpoint = 0.0
        self._rate = 0.0
        self._motor_off_pending = False
        self.client.command(f'SH{axis}')
        tp = self.client.query_float(f'TP{axis}')
        self._prev = (int(t_ns), tp)
        self._count_at = math.floor((tp - self.top) / self.cpw)
        self._index = 0
        self._last_cross_ns: int | None = None

    def _counts(self, per_wingbeat: float) -> int:
        return max(1, int(round(per_wingbeat * self.cpw)))

    def set_frequency(self, t_ns: int, frequency_hz: float, rate_hzps: float) -> None:
        if frequency_hz == 0.0:
            self.stop(t_ns, rate_hzps)
            return
        a, ax = self._counts(rate_hzps), self.axis
        self.client.command(f'AC{ax}={a}')
        self.client.command(f'DC{ax}={a}')
        self.client.command(f'JG{ax}={self._counts(frequency_hz)}')
        if self.client.query_float(f'MG _BG{ax}') == 0:
            self.client.command(f'BG{ax}')
        self._setpoint, self._rate = frequency_hz, rate_hzps
        self._motor_off_pending = False

    def stop(self, t_ns: int, rate_hzps: float) -> None:
        self._setpoint, self._rate = 0.0, rate_hzps
        self.client.command(f'DC{self.axis}={self._counts(rate_hzps)}')
        self.client.command(f'ST{self.axis}')

    def estop(self, t_ns: int, rate_hzps: float) -> None:
        """Stop at the e-stop deceleration; the motor is switched off (MO) once stopped."""
        self._motor_off_pending = True
        self.stop(t_ns, rate_hzps)

    def set_pitch(self, t_ns: int, pitch_rad: float) -> None:
        self.pitch.command(t_ns, pitch_rad)

    def poll(self, t_ns: int) -> MotorReading:
        ax = self.axis
        tp = self.client.query_float(f'TP{ax}')
        tv = self.client.query_float(f'TV{ax}')
        f = abs(tv) / self.cpw
        crossings = self._crossings(int(t_ns), tp)
        if self._motor_off_pending and tv == 0:
            self.client.command(f'MO{ax}')
            self._motor_off_pending = False
        err = f - self._setpoint
        tol = 0.002 * self._setpoint
        settled = (tv == 0) if self._setpoint == 0 else abs(err) <= tol
        fdot = 0.0 if settled else (-self._rate if err > 0 else self._rate)
        cycles = (tp - self.top) / self.cpw
        return MotorReading(
            t_ns=int(t_ns), phase_rad=TWO_PI * (cycles - math.floor(cycles)), frequency_hz=f,
            frequency_rate_hzps=fdot, frequency_setpoint_hz=self._setpoint,
            frequency_settled=settled, pitch_rad=self.pitch.position(t_ns),
            pitch_setpoint_rad=self.pitch.setpoint, pitch_settled=self.pitch.settled(t_ns),
            crossings=crossings)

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
