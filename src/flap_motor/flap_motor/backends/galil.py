"""Wingbeat motor: a stepper on a Galil DMC-40x0 axis (the lab's DMC-4143 + AMP-43547).

Follows the command reference, not habit:
- A stepper's position is the count of steps output, ``TD`` (``RP`` the commanded reference);
  ``TP``/``TV`` read an encoder, which only a fitted one (``encoder_counts_per_wingbeat``)
  makes meaningful. Phase and wingbeat instants come from TD (or that encoder), the frequency
  from the step count's slope over the last ``window_s``. The registers are 32-bit and wrap
  (after 2.3 h at 5 Hz): they are unwrapped (counter32), and re-zeroed with ``DP`` at rest, by
  whole wingbeats, once they pass 2^30 (the phase reference is kept).
- The controller bounds the motion, not the host: flapping is a finite ``PR`` move whose
  target the node keeps at most ``lease_s`` of motion ahead with ``IP`` (the reference: "the
  motor will move to a new position target, which is the old target plus the specified
  increment"). If the node or its host dies, the axis runs out its target and decelerates to a
  stop by itself, at rest within ``lease_s + f / (2 a)`` (``motion_bound_s``). Speed changes are
  ``SP`` (allowed while moving); ``DC`` is not accepted during a position move, so every stop of
  a running move (ST, the e-stop included) decelerates at the move's own DC.
- ``AC``/``DC`` are quantised by the controller to multiples of 1024 counts/s^2; values below
  1024 are refused here before sending, and the ramp reported is the quantised one.
- Parking on midstroke is a ``PR`` move too. ``SH``/``MO``/``PR``/``BG``/``DP`` only at rest,
  and "at rest" is ``_TD == _RP`` with the moving bit clear (``KS`` smoothing emits the last
  steps after ``_BG`` clears).
- Motor off (``MO``) only where the lab's programs send it: at the end of a run (``close``, the
  node's shutdown) and after a fault (``fault_stop``, the lab's clean-up ``ST; MO``). The
  reference: with MO "the controller will continue to monitor the motor position", and it is
  "useful for positioning the motors by hand": an unpowered linkage moves, and a stepper's TD
  does not see it (lost steps). So the e-stop decelerates (ST) and keeps the axis energised
  where it stopped (``LC`` holding current), with no park move; the next command after the reset
  (``set_frequency``, 0 Hz for a gliding trial) parks it at midstroke, energised.
- Connect like the lab: ``ST`` (all axes and the program threads: a program left running is
  stopped; ``STB`` would not stop it), then the set-up.
- Every poll is one query (``MG _TD,_RP,_TS,_SC[,@IN[n]][,_TP]``): a limit switch, an
  amplifier fault or an abort (TS bits, SC codes) becomes a fault with its meaning.
- A dropped connection is a fault at once; the backend reconnects with backoff, stops the
  axis, configures it again and only then lets ``/motor/reset`` clear the fault.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

from flap_motor.backends.base import MotorReading, PitchArm
from flap_motor.backends.counter32 import Unwrap32, wrap32
from flap_motor.backends.galil_client import GalilClient, GalilConnectionError, GalilError
from flap_motor.backends.galil_codes import (SC_FAULT, TS_MOTOR_OFF, TS_MOVING, limit_text,
                                             sc_text)
from flap_common.kinematics import KINEMATICS, TWO_PI, midstroke_phases
from flap_motor.ramp import NS, Crossing

ACCEL_QUANTUM = 1024            # AC/DC resolution [counts/s^2]
ACCEL_MAX = 1073740800
STEPPER_MAX_SPEED = 6_000_000   # JG/SP limit for steppers [steps/s]
SAMPLE_S = 0.001                # TM1000 servo sample (KS delays by ~3 KS samples)
RENEW_MARGIN_S = 0.25           # the lead beyond the stopping distance, at the least [s]
RENEW_STEP_S = 0.05             # an IP is sent once this much motion of the lead is used [s]
REZERO_COUNTS = 1 << 30         # re-zero the registers (DP, at rest) beyond this


class GalilRefusal(ValueError):
    """A value the controller would refuse, caught before sending."""


def quantise_accel(counts_per_s2: float, what: str = 'AC/DC') -> int:
    """The AC/DC value the controller keeps (rounded down to 1024); GalilRefusal below 1024."""
    q = int(counts_per_s2 // ACCEL_QUANTUM) * ACCEL_QUANTUM
    if q < ACCEL_QUANTUM or q > ACCEL_MAX:
        raise GalilRefusal(f'{what} = {counts_per_s2:.0f} counts/s^2 is outside the Galil range '
                           f'{ACCEL_QUANTUM}..{ACCEL_MAX} (rounded down to a multiple of 1024): '
                           'raise the rate or check galil.counts_per_rev/galil.gear_ratio')
    return q


@dataclass(frozen=True)
class GalilAxisConfig:
    """Axis set-up sent at every connect, as the lab's flapping_commands.dmc does each run."""

    configure: bool = True
    mt: float = -2.0     # stepper motor type
    ag: int = 2          # amplifier gain
    au: float = 9.0      # amplifier current loop
    lc: int = 1          # low-current stepper mode at rest
    ks: float = 16.0     # step smoothing
    yb: int = 200        # full steps per motor revolution

    def commands(self, axis: str) -> list[str]:
        return [f'MT{axis}={self.mt:g}', f'AG{axis}={self.ag}', f'AU{axis}={self.au:g}',
                f'LC{axis}={self.lc}', f'KS{axis}={self.ks:g}', f'YB{axis}={self.yb}']


class GalilMotor:
    """MotorBackend for a Galil stepper axis. Device errors raise (the node latches FAULT)."""

    def __init__(self, client: GalilClient, axis: str, counts_per_wingbeat: float,
                 top_counts: float, kinematics: str, pitch: PitchArm, t_ns: int,
                 park_speed_hz: float = 0.25, config: GalilAxisConfig = GalilAxisConfig(),
                 encoder_counts_per_wingbeat: float = 0.0, estop_input: int = 0,
                 estop_active_low: bool = True, window_s: float = 0.25,
                 settle_timeout_s: float = 30.0, lease_s: float = 2.0,
                 rezero_counts: Optional[int] = REZERO_COUNTS,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if kinematics not in KINEMATICS:
            raise ValueError(f'unknown kinematics {kinematics!r}; use one of {KINEMATICS}')
        if not (counts_per_wingbeat > 0 and math.isfinite(counts_per_wingbeat)):
            raise ValueError(f'counts per wingbeat must be > 0, got {counts_per_wingbeat!r}')
        if not (encoder_counts_per_wingbeat >= 0 and math.isfinite(encoder_counts_per_wingbeat)):
            raise ValueError('galil.encoder_counts_per_wingbeat must be >= 0 (0 = no encoder)')
        self.client, self.axis = client, axis
        self.cpw = float(counts_per_wingbeat)
        self.enc_cpw = float(encoder_counts_per_wingbeat)
        self.phase_cpw = self.enc_cpw or self.cpw          # counts of the phase source
        self.phase_source = (f'encoder TP ({self.enc_cpw:g} counts per wingbeat)' if self.enc_cpw else
                             'open-loop stepper: no encoder; lost steps detected only from data '
                             '(flap-analyze --phase-calibration)')
        self.top = float(top_counts)
        self.kinematics = kinematics
        self._parks: Sequence[float] = tuple(p / TWO_PI for p in midstroke_phases(kinematics))
        self.park_speed_hz = park_speed_hz
        self.pitch = pitch
        self.config = config
        self.estop_input, self.estop_active_low = int(estop_input), bool(estop_active_low)
        self.window_ns = int(window_s * NS)
        if not (lease_s > 0 and math.isfinite(lease_s)):
            raise ValueError(f'the motion lease must be > 0 s, got {lease_s!r}')
        self.lease_s = float(lease_s)
        self._clock = clock
        self._unwrap = (Unwrap32(), Unwrap32(), Unwrap32())   # TD, RP, TP
        self._rp = 0                # RP, unwrapped, at the last read
        self._target = 0            # the running move's target (RP frame, unwrapped)
        self._speed_counts = 0      # SP of the running move [counts/s]
        self.rezeroed = 0           # DP re-zeros done
        self.rezero_counts = rezero_counts
        self._setpoint = 0.0
        self._rate = 0.0            # quantised ramp [Hz/s] of the current move
        self._ramp_end_ns = 0
        self._state = 'idle'        # idle | run | stopping | parking | recovering
        self._pending: Optional[tuple[float, int]] = None   # (Hz, AC) to begin once at rest
        self._motor_off_pending = False
        self._no_park = False       # an e-stop or a fault: no motion until the next command
        self._unparked = False      # at rest where an e-stop/fault left it: park on the next stop
        self._servo_on = False
        self._samples: deque[tuple[int, float]] = deque()
        self._last_sc_fault: Optional[int] = None
        self._fault_once = ''
        self._lost = ''             # why the connection is down ('' = connected)
        self._retry_at = 0.0
        self._backoff = 0.5
        self._last: Optional[MotorReading] = None
        self._index = 0
        self._last_cross_ns: Optional[int] = None
        self._query = self._make_query()
        self._in: Optional[float] = None
        self._setup_blocking(settle_timeout_s)
        pos, _, _, _, _ = self._read()
        self._prev = (int(t_ns), pos)
        self._count_at = math.floor((pos - self.top) / self.phase_cpw)

    # -- connect / configure ------------------------------------------------------------------
    def _make_query(self) -> str:
        ax = self.axis
        parts = [f'_TD{ax}', f'_RP{ax}', f'_TS{ax}', f'_SC{ax}']
        if self.estop_input:
            parts.append(f'@IN[{self.estop_input}]')
        if self.enc_cpw:
            parts.append(f'_TP{ax}')
        return 'MG ' + ','.join(parts)

    def _setup_blocking(self, timeout_s: float) -> None:
        """Stop every axis and program thread (ST), wait at rest, configure and enable."""
        self.client.command('ST')
        deadline = self._clock() + timeout_s
        while not self._at_rest_now():
            if self._clock() > deadline:
                raise GalilError('ST', f'the axis {self.axis} did not come to rest within '
                                 f'{timeout_s} s after ST')
            time.sleep(0.02)
        self._configure()

    def _at_rest_now(self) -> bool:
        td, rp, ts, _sc, _pos = self._raw()
        return wrap32(td - rp) == 0 and not int(ts) & TS_MOVING

    def _configure(self) -> None:
        ax = self.axis
        if self.config.configure:
            self.client.command(f'MO{ax}')          # MT is not valid while the motor is on
            for cmd in self.config.commands(ax):
                self.client.command(cmd)
        self.client.command(f'SH{ax}')
        self._servo_on = True

    def _raw(self) -> tuple[float, float, float, float, float]:
        """TD, RP (unwrapped), TS, SC and the phase-source position, in one round trip."""
        n = 4 + bool(self.estop_input) + bool(self.enc_cpw)
        v = self.client.query_floats(self._query, n)
        self._in = v[4] if self.estop_input else None
        td, rp = self._unwrap[0](v[0]), self._unwrap[1](v[1])
        self._rp = rp
        pos = self._unwrap[2](v[-1]) if self.enc_cpw else td
        return td, rp, v[2], v[3], pos

    def _read(self):
        td, rp, ts, sc, pos = self._raw()
        return pos, td, rp, int(ts), int(sc)

    # -- commands -----------------------------------------------------------------------------
    def accel_counts(self, rate_hzps: float) -> int:
        """AC/DC for a ramp rate [Hz/s], quantised; GalilRefusal if the controller cannot."""
        return quantise_accel(rate_hzps * self.cpw, f'the ramp {rate_hzps} Hz/s as AC/DC')

    def quantised_rate(self, rate_hzps: float) -> float:
        return self.accel_counts(rate_hzps) / self.cpw

    def _speed(self, frequency_hz: float) -> int:
        counts = int(round(frequency_hz * self.cpw / 2.0)) * 2     # JG takes an even integer
        if counts > STEPPER_MAX_SPEED:
            raise GalilRefusal(f'{frequency_hz} Hz is {counts} steps/s, above the stepper '
                               f'maximum {STEPPER_MAX_SPEED} steps/s')
        return max(2, counts)

    def _require_link(self) -> None:
        if self._lost:
            raise GalilConnectionError(self._lost)
        if self._state == 'recovering':
            raise GalilConnectionError('the Galil reconnected and the axis is being stopped and '
                                       'configured; wait, then /motor/reset')

    def motion_bound_s(self, frequency_hz: float, rate_hzps: float) -> float:
        """Longest time the axis moves on its own once the host stops renewing the move [s]."""
        return self.lease_s + frequency_hz / (2.0 * self.quantised_rate(rate_hzps))

    def _lead(self, speed: int, a: int) -> int:
        """The move's target ahead of RP: lease_s of motion, GalilRefusal if it cannot hold
        the stop from this speed."""
        need = speed * speed / (2.0 * a) + speed * RENEW_MARGIN_S
        lead = int(speed * self.lease_s)
        if lead < need:
            raise GalilRefusal(
                f'{speed / self.cpw:g} Hz at {a / self.cpw:g} Hz/s needs a motion lease of at '
                f'least {need / speed:.2f} s (the stop alone takes {speed / a:.2f} s), the lease '
                f'is {self.lease_s:g} s: raise watchdog_timeout_s or acceleration_hzps')
        return lead

    def set_frequency(self, t_ns: int, frequency_hz: float, rate_hzps: float) -> None:
        # a command (the node accepts one only once an ESTOP/FAULT is reset) may move again
        self._no_park = False
        if frequency_hz == 0.0:
            self.stop(t_ns, rate_hzps)
            return
        self._require_link()
        a, sp, ax = self.accel_counts(rate_hzps), self._speed(frequency_hz), self.axis
        self._motor_off_pending = False
        if self._state == 'run':             # SP changes while moving; DC cannot
            a = int(round(self._rate * self.cpw))
            self._lead(sp, a)
            self.client.command(f'SP{ax}={sp}')
            self._speed_counts = sp
            self._started(t_ns, frequency_hz, a)
            self._renew()
        elif self._state == 'idle':
            self._lead(sp, a)
            self._begin(t_ns, frequency_hz, a)
        else:                                # stopping or parking: begin once at rest
            self._lead(sp, a)
            if self._state == 'parking':
                self.client.command(f'ST{ax}')   # the park move ends first
                self._state = 'stopping'
            self._pending = (frequency_hz, a)
            self._setpoint, self._rate = frequency_hz, a / self.cpw

    def _begin(self, t_ns: int, frequency_hz: float, a: int) -> None:
        """At rest: the flapping move, a PR of lease_s of motion, renewed by IP."""
        ax, sp = self.axis, self._speed(frequency_hz)
        lead = self._lead(sp, a)
        self._enable()
        self.client.command(f'AC{ax}={a}')
        self.client.command(f'DC{ax}={a}')
        self.client.command(f'SP{ax}={sp}')
        self.client.command(f'PR{ax}={lead}')
        self.client.command(f'BG{ax}')
        self._target, self._speed_counts = self._rp + lead, sp
        self._state = 'run'
        self._started(t_ns, frequency_hz, a)

    def _renew(self) -> None:
        """Keep the running move's target lease_s of motion ahead of RP (IP, same direction)."""
        lead = int(self._speed_counts * self.lease_s)
        inc = lead - (self._target - self._rp)
        if inc >= max(1, int(self._speed_counts * RENEW_STEP_S)):
            self.client.command(f'IP{self.axis}={inc}')
            self._target += inc

    def _started(self, t_ns: int, frequency_hz: float, a: int) -> None:
        f_now = self._last.frequency_hz if self._last is not None else 0.0
        self._setpoint, self._rate = frequency_hz, a / self.cpw
        ks_delay = 3 * self.config.ks * SAMPLE_S
        self._ramp_end_ns = int(t_ns + (abs(frequency_hz - f_now) / self._rate + ks_delay) * NS)

    def stop(self, t_ns: int, rate_hzps: float) -> None:
        """Ramp down (at the move's DC), then park at the next midstroke position, energised.
        At rest away from midstroke (after an e-stop and its reset) the park move starts now;
        after an e-stop or a fault that is not reset nothing moves."""
        self._halt(t_ns, rate_hzps)

    def estop(self, t_ns: int, rate_hzps: float) -> None:
        """Stop now (a running move decelerates at its own DC, the only rate the controller
        takes during a position move), no park move; the axis stays energised where it stops
        (MO would let the linkage move by hand and lose the phase)."""
        self._no_park = True
        self._halt(t_ns, rate_hzps)

    def fault_stop(self, t_ns: int, rate_hzps: float) -> None:
        """After a fault: the e-stop, then motor off (MO) once at rest, as the lab's clean-up
        (``galil_clear.dmc``: ST; MO) does."""
        self._no_park = True
        self._motor_off_pending = True
        self._halt(t_ns, rate_hzps)

    def _halt(self, t_ns: int, rate_hzps: float) -> None:
        self._setpoint, self._pending = 0.0, None
        if self._lost or self._state == 'recovering':
            return                           # nothing to send: the reconnect stops the axis
        ax = self.axis
        if self._state == 'run':
            self.client.command(f'ST{ax}')
            self._state = 'stopping'
        elif self._state == 'parking':
            if self._no_park:                    # e-stop: abandon the park move
                self.client.command(f'ST{ax}')
                self._state = 'stopping'
        elif self._state == 'idle':
            if self._motor_off_pending:
                if self._servo_on:
                    self.client.command(f'MO{ax}')
                self._servo_on, self._motor_off_pending = False, False
            elif self._unparked and not self._no_park:
                self._park(self._prev[1])

    def _park(self, pos: float) -> None:
        """At rest: a PR move forward to the next midstroke, if not there already."""
        ax = self.axis
        delta = int(round((self._park_target(pos) - pos) * self.cpw / self.phase_cpw))
        self._unparked = False
        if delta < 1:
            self._state = 'idle'
            return
        self._enable()
        a = self.accel_counts(max(self._rate, self.park_speed_hz))
        self.client.command(f'AC{ax}={a}')
        self.client.command(f'DC{ax}={a}')
        self.client.command(f'SP{ax}={self._speed(self.park_speed_hz)}')
        self.client.command(f'PR{ax}={delta}')
        self.client.command(f'BG{ax}')
        self._state = 'parking'

    def _enable(self) -> None:
        if not self._servo_on:
            self.client.command(f'SH{self.axis}')
            self._servo_on = True

    def set_pitch(self, t_ns: int, pitch_rad: float) -> None:
        self.pitch.command(t_ns, pitch_rad)

    def trigger(self, output: int, high: bool) -> None:
        """The lab's hardware trigger: digital output ``output`` set (SB) or cleared (CB); the
        DAQ records it on an analog input. Raises on a device error."""
        self._require_link()
        self.client.command(f'{"SB" if high else "CB"} {int(output)}')

    # -- read back ----------------------------------------------------------------------------
    def poll(self, t_ns: int) -> MotorReading:
        if self._lost:
            self._try_reconnect()
            if self._lost:
                return self._stale(t_ns, self._lost, hold=self._lost)
        m0 = time.monotonic_ns()
        try:
            pos, td, rp, ts, sc = self._read()
        except GalilConnectionError as exc:
            return self._connection_lost(t_ns, exc)
        t_pos = int(t_ns) + (time.monotonic_ns() - m0) // 2   # sampled mid round trip
        at_rest = wrap32(td - rp) == 0 and not ts & TS_MOVING
        f = self._frequency(t_pos, pos, at_rest)
        crossings = self._crossings(t_pos, pos)
        faults, hold = [], ''
        if self._fault_once:
            faults.append(self._fault_once)
            self._fault_once = ''
        limit = limit_text(ts)
        if limit:
            faults.append(limit)
            hold = limit
        if sc in SC_FAULT:
            if self._last_sc_fault != sc:
                self._last_sc_fault = sc
                faults.append(sc_text(sc))
        elif sc == 0:
            self._last_sc_fault = None
        estop_in = self._estop_active()
        if estop_in:
            hold = hold or f'e-stop input {self.estop_input} is active'
        if at_rest and ts & TS_MOTOR_OFF:
            self._servo_on = False
        try:
            if at_rest:
                self._on_rest(t_ns, pos, sc)
            elif self._state == 'run' and ts & TS_MOVING:
                self._renew()
        except GalilConnectionError as exc:
            return self._connection_lost(t_ns, exc)
        except GalilError as exc:
            faults.append(str(exc))
        if self._state == 'recovering':
            hold = hold or 'reconnected: stopping and configuring the axis'
        pitch_fault = self._update_pitch(t_ns)
        if pitch_fault:
            faults.append(pitch_fault)
        hold = hold or self.pitch.hold
        settled, fdot = self._settled(t_ns, f)
        cycles = (pos - self.top) / self.phase_cpw
        reading = MotorReading(
            t_ns=int(t_ns), phase_rad=TWO_PI * (cycles - math.floor(cycles)), frequency_hz=f,
            frequency_rate_hzps=fdot, frequency_setpoint_hz=self._setpoint,
            frequency_settled=settled, pitch_rad=self.pitch.position(t_ns),
            pitch_setpoint_rad=self.pitch.setpoint, pitch_settled=self.pitch.settled(t_ns),
            crossings=crossings, fault='; '.join(faults), hold=hold, estop_input=estop_in)
        self._last = reading
        return reading

    def _estop_active(self) -> bool:
        if not self.estop_input or self._in is None:
            return False
        return (self._in == 0) if self.estop_active_low else (self._in != 0)

    def _update_pitch(self, t_ns: int) -> str:
        try:
            return self.pitch.update(t_ns) or ''
        except Exception as exc:   # the pitch arm's device: a fault, not a crash
            return f'pitch arm: {exc}'

    def _frequency(self, t_ns: int, pos: float, at_rest: bool) -> float:
        """Step-count slope over the last window_s [Hz]; exactly 0 at rest."""
        self._samples.append((t_ns, pos))
        while len(self._samples) > 2 and self._samples[1][0] <= t_ns - self.window_ns:
            self._samples.popleft()
        if at_rest:
            return 0.0
        (t0, p0), (t1, p1) = self._samples[0], self._samples[-1]
        if t1 <= t0:
            return self._last.frequency_hz if self._last is not None else 0.0
        return abs(p1 - p0) / self.phase_cpw / ((t1 - t0) / NS)

    def _settled(self, t_ns: int, f: float) -> tuple[bool, float]:
        if self._setpoint == 0.0:
            stopping = self._state in ('stopping', 'parking') and f > 0
            return self._state == 'idle', (-self._rate if stopping else 0.0)
        if self._state != 'run':
            return False, 0.0
        ramping = t_ns < self._ramp_end_ns
        settled = not ramping and abs(f - self._setpoint) <= 0.01 * self._setpoint
        fdot = 0.0 if not ramping else math.copysign(self._rate, self._setpoint - f)
        return settled, fdot

    def _on_rest(self, t_ns: int, pos: float, sc: int) -> None:
        """The axis stands still: finish a reconnect, begin, switch off or park."""
        ax = self.axis
        if self._state == 'recovering':
            self._configure()
            self._state = 'idle'
            self._servo_on = True
        if self._state == 'run':             # stopped under us: a limit, an abort, the lease
            if sc not in SC_FAULT and self._setpoint > 0:
                self._fault_once = (
                    f'the wingbeat axis stopped by itself at the end of its move (SC={sc}): '
                    f'the node did not renew the motion lease within {self.lease_s:g} s '
                    '(a stalled host or link)')
            self._state = 'idle'
        if self._state == 'idle' and not self._pending and not self._motor_off_pending:
            self._rezero(t_ns, pos)
            return
        if self._pending is not None:
            f, a = self._pending
            self._pending = None
            self._begin(t_ns, f, a)
        elif self._motor_off_pending:
            if self._servo_on:
                self.client.command(f'MO{ax}')
            self._state, self._motor_off_pending, self._servo_on = 'idle', False, False
            self._unparked = True
        elif self._state == 'stopping' and not self._no_park:
            self._park(pos)
        else:
            if self._state == 'stopping':    # an e-stop: energised where it stopped
                self._unparked = True
            self._state = 'idle'

    def _rezero(self, t_ns: int, pos: float) -> None:
        """At rest, past 2^30 counts: DP by whole wingbeats (the phase reference is kept), so
        the registers wrap only in one continuous run of more than an hour at 5 Hz."""
        if self.enc_cpw or self.rezero_counts is None or abs(pos) < self.rezero_counts:
            return                           # an encoder's TP is not set by DP (steppers)
        k = math.floor((pos - self.top) / self.cpw)
        new = int(round(pos - k * self.cpw))
        self.client.command(f'DP{self.axis}={new}')
        shift = pos - new
        for u in self._unwrap[:2]:
            u.redefine(new)
        self._rp = new
        self._count_at -= k
        self._prev = (self._prev[0], self._prev[1] - shift)
        self._samples.clear()
        self.rezeroed += 1

    def _park_target(self, pos: float) -> float:
        """Next position (phase counts, forward) where the wing is at midstroke."""
        cycles = (pos - self.top) / self.phase_cpw
        base = math.floor(cycles)
        targets = [base + k + p for k in (0, 1) for p in self._parks]
        return self.top + self.phase_cpw * min(c for c in targets
                                               if c >= cycles - 0.5 / self.phase_cpw)

    def _crossings(self, t_ns: int, pos: float) -> list[Crossing]:
        t0, p0 = self._prev
        self._prev = (t_ns, pos)
        now = math.floor((pos - self.top) / self.phase_cpw)
        out: list[Crossing] = []
        while self._count_at < now:          # forward motion only counts wingbeats
            n = self._count_at + 1
            p_n = self.top + n * self.phase_cpw
            frac = (p_n - p0) / (pos - p0) if pos != p0 else 1.0
            t_cross = t0 + int(round(min(max(frac, 0.0), 1.0) * (t_ns - t0)))
            period = ((t_cross - self._last_cross_ns) / NS if self._last_cross_ns is not None
                      else math.nan)
            self._index += 1
            out.append(Crossing(self._index, t_cross, period))
            self._last_cross_ns, self._count_at = t_cross, n
        if now < self._count_at:             # moved backwards (by hand): re-anchor
            self._count_at = now
        return out

    # -- connection loss ----------------------------------------------------------------------
    def _connection_lost(self, t_ns: int, exc: Exception) -> MotorReading:
        self._lost = (f'Galil connection lost ({exc}); the axis may still be moving: '
                      'reconnecting, then the axis is stopped')
        self._retry_at, self._backoff = self._clock() + 0.5, 0.5
        return self._stale(t_ns, self._lost, hold=self._lost)

    def _try_reconnect(self) -> None:
        if self._clock() < self._retry_at:
            return
        try:   # a short connect timeout: the attempt runs inside the node's tick
            self.client.connect(connect_timeout_s=min(0.2, self.client.timeout_s))
            self.client.command('ST')
        except (GalilConnectionError, GalilError) as exc:
            self._backoff = min(self._backoff * 2, 5.0)
            self._retry_at = self._clock() + self._backoff
            self._lost = (f'Galil connection lost; reconnecting every {self._backoff:g} s '
                          f'(last attempt: {exc})')
            return
        self._lost = ''
        self._state, self._pending, self._setpoint = 'recovering', None, 0.0
        self._motor_off_pending = False
        self._samples.clear()
        self._fault_once = 'Galil reconnected: the axes were stopped (ST) and are configured again'

    def _stale(self, t_ns: int, fault: str, hold: str) -> MotorReading:
        last = self._last
        pitch_fault = self._update_pitch(t_ns)
        fault = fault + (f'; {pitch_fault}' if pitch_fault else '')
        if last is None:
            return MotorReading(t_ns, 0.0, 0.0, 0.0, 0.0, False, self.pitch.position(t_ns),
                                self.pitch.setpoint, False, [], fault, hold=hold)
        return MotorReading(t_ns, last.phase_rad, last.frequency_hz, 0.0,
                            last.frequency_setpoint_hz, False, self.pitch.position(t_ns),
                            self.pitch.setpoint, False, [], fault, hold=hold)

    def close(self) -> None:
        """End of the run, as the lab's programs end (ST B; MO B): motor off if the axis is at
        rest (MO is refused while moving; the node stops the wings before it closes)."""
        try:
            if not self._lost and self._at_rest_now():
                self.client.command(f'MO{self.axis}')
                self._servo_on = False
        except (GalilConnectionError, GalilError):
            pass                             # closing anyway: the link or the controller is gone
        self.pitch.close()
        self.client.close()
