"""Piecewise-constant-acceleration wingbeat frequency profiles and their exact phase.

The profile is a list of segments; in each the frequency changes at a constant rate fdot, so
the wing position in cycles is c(t) = c0 + f0 dt + fdot dt^2 / 2 (dt = t - t0). Cycle counts
are unwrapped wingbeats: integer values are the top of the stroke (phase 0, theta = +theta_m),
so the instants of the wingbeats are the roots of c(t) = n, solved in closed form. This is the
integrator behind the motor sim and, through WingState (phase, f, fdot), the DAQ sim.

Times are int nanoseconds; within a segment they are converted to float seconds relative to
the segment start, so precision does not degrade over long runs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

from flap_common.timeutil import NS

TWO_PI = 2.0 * math.pi
PARK_FROM_REST_HZ = 0.25      # the move onto a park position from rest: at most a crawl


@dataclass(frozen=True)
class Segment:
    """Constant acceleration from t0_ns (until t1_ns, or open-ended when t1_ns is None)."""

    t0_ns: int
    cycles0: float
    f0: float
    fdot: float
    t1_ns: Optional[int] = None

    def dt(self, t_ns: int) -> float:
        return (t_ns - self.t0_ns) / NS

    def cycles_at(self, t_ns: int) -> float:
        dt = self.dt(t_ns)
        return self.cycles0 + self.f0 * dt + 0.5 * self.fdot * dt * dt

    def frequency_at(self, t_ns: int) -> float:
        return max(0.0, self.f0 + self.fdot * self.dt(t_ns))

    def time_of_cycles(self, cycles: float) -> int:
        """Instant [ns] this segment reaches ``cycles`` (>= cycles0); closed-form root."""
        d = max(0.0, cycles - self.cycles0)
        disc = max(0.0, self.f0 * self.f0 + 2.0 * self.fdot * d)
        denom = self.f0 + math.sqrt(disc)
        dt = 2.0 * d / denom if denom > 0 else 0.0
        return self.t0_ns + int(round(dt * NS))


@dataclass(frozen=True)
class PhaseState:
    """The wing at one instant."""

    t_ns: int
    cycles: float          # unwrapped wingbeats since start (integer = top of stroke)
    frequency_hz: float
    frequency_rate_hzps: float
    target_hz: float

    @property
    def phase_rad(self) -> float:
        """Phase in [0, 2 pi), 0 at the top of the stroke."""
        return TWO_PI * (self.cycles - math.floor(self.cycles))


@dataclass(frozen=True)
class Crossing:
    """One top-of-stroke instant: the wingbeat message."""

    index: int        # wingbeat counter (crossings since the integrator started)
    t_ns: int
    period_s: float   # since the previous crossing (nan for the first)


def _ramp_segments(t_ns: int, cycles: float, f0: float, target: float,
                   rate: float) -> list[Segment]:
    """Ramp f0 -> target at |rate|, then hold."""
    if rate <= 0:
        raise ValueError(f'ramp rate must be > 0 Hz/s, got {rate}')
    if target == f0:
        return [Segment(t_ns, cycles, f0, 0.0)]
    fdot = rate if target > f0 else -rate
    t1 = t_ns + int(round(abs(target - f0) / rate * NS))
    first = Segment(t_ns, cycles, f0, fdot, t1)
    return [first, Segment(t1, first.cycles_at(t1), target, 0.0)]


def _next_park(position: float, parks: Sequence[float]) -> float:
    """Smallest cycle count >= position whose fractional part is one of ``parks``."""
    base = math.floor(position)
    candidates = [base + k + p for k in (0, 1) for p in parks]
    return min(c for c in candidates if c >= position - 1e-12)


def _park_segments(t_ns: int, cycles: float, f0: float, rate: float,
                   parks: Sequence[float]) -> list[Segment]:
    """Stop at ``rate`` so that the wing comes to rest on a park position (fraction of a cycle).

    Two exact plans, the faster is used: coast at f0 then decelerate at ``rate`` onto the next
    park position, or decelerate now and then make a short move onto it (triangular, or
    trapezoidal with its cruise at f0 so that a stop never runs the wings faster than before).
    """
    plans: list[tuple[int, list[Segment]]] = []
    stop_cycles = f0 * f0 / (2.0 * rate)
    # plan A: coast then decelerate
    if f0 > 0:
        target = _next_park(cycles + stop_cycles, parks)
        t_coast = (target - cycles - stop_cycles) / f0
        t1 = t_ns + int(round(t_coast * NS))
        coast = Segment(t_ns, cycles, f0, 0.0, t1)
        t2 = t1 + int(round(f0 / rate * NS))
        decel = Segment(t1, coast.cycles_at(t1), f0, -rate, t2)
        plans.append((t2, [coast, decel, Segment(t2, target, 0.0, 0.0)]))
    # plan B: stop now, then a triangular move (accelerate, decelerate) onto the next park
    t1 = t_ns + int(round(f0 / rate * NS))
    decel = Segment(t_ns, cycles, f0, -rate, t1)
    rest = cycles + stop_cycles
    target = _next_park(rest, parks)
    gap = target - rest
    if gap <= 1e-9:
        plans.append((t1, [decel, Segment(t1, target, 0.0, 0.0)]))
    else:
        # never faster than the wings already ran (a stop must not speed them up past a limit);
        # from rest, no faster than a crawl
        peak = min(math.sqrt(gap * rate), f0 if f0 > 0 else PARK_FROM_REST_HZ)
        ramp_s = peak / rate
        cruise_s = max(0.0, gap - peak * peak / rate) / peak
        t2 = t1 + int(round(ramp_s * NS))
        t3 = t2 + int(round(cruise_s * NS))
        t4 = t3 + int(round(ramp_s * NS))
        up = Segment(t1, rest, 0.0, rate, t2)
        cruise = Segment(t2, up.cycles_at(t2), peak, 0.0, t3)
        down = Segment(t3, cruise.cycles_at(t3), peak, -rate, t4)
        plans.append((t4, [decel, up, cruise, down, Segment(t4, target, 0.0, 0.0)]))
    plans.sort(key=lambda p: p[0])
    return plans[0][1]


class PhaseIntegrator:
    """Wing phase under commanded frequency ramps; exact top-of-stroke instants.

    ``command`` re-plans from the current state; ``state(t)`` evaluates the plan; ``advance(t)``
    returns the wingbeats (crossings of integer cycles) since the previous ``advance``.
    Query times must not go backwards past the latest command.
    """

    def __init__(self, t_ns: int, phase_rad: float = 0.5 * math.pi) -> None:
        self._segments: list[Segment] = [Segment(int(t_ns), phase_rad / TWO_PI, 0.0, 0.0)]
        self._target = 0.0
        self._count_at = math.floor(self._segments[0].cycles0)   # integer cycles already reported
        self._index = 0
        self._last_crossing_ns: Optional[int] = None
        self._advanced_ns = int(t_ns)

    # -- planning -----------------------------------------------------------------------------
    def command(self, t_ns: int, target_hz: float, rate_hzps: float,
                park: Optional[Sequence[float]] = None) -> int:
        """Ramp to ``target_hz`` at ``rate_hzps`` from ``t_ns``; return the planned arrival [ns].

        With target 0 and ``park`` (fractions of a cycle, e.g. midstroke), the wing stops on
        the next park position.
        """
        if not (math.isfinite(target_hz) and target_hz >= 0):
            raise ValueError(f'target frequency must be finite and >= 0, got {target_hz}')
        t_ns = int(t_ns)
        seg = self._segment_at(t_ns)
        cycles, f0 = seg.cycles_at(t_ns), seg.frequency_at(t_ns)
        if target_hz == 0.0 and park:
            plan = _park_segments(t_ns, cycles, f0, rate_hzps, park)
        else:
            plan = _ramp_segments(t_ns, cycles, f0, target_hz, rate_hzps)
        plan = [s for s in plan if s.t1_ns is None or s.t1_ns > s.t0_ns]
        keep = [s for s in self._segments if s.t0_ns < t_ns]
        if keep:
            last = keep[-1]
            keep[-1] = Segment(last.t0_ns, last.cycles0, last.f0, last.fdot, t_ns)
        self._segments = keep + plan
        self._target = target_hz
        return plan[-1].t0_ns

    # -- evaluation ---------------------------------------------------------------------------
    def _segment_at(self, t_ns: int) -> Segment:
        for seg in reversed(self._segments):
            if seg.t0_ns <= t_ns:
                return seg
        return self._segments[0]

    def state(self, t_ns: int) -> PhaseState:
        seg = self._segment_at(int(t_ns))
        if seg.t0_ns > t_ns:   # before the first segment: hold its start
            return PhaseState(int(t_ns), seg.cycles0, seg.f0, 0.0, self._target)
        return PhaseState(int(t_ns), seg.cycles_at(t_ns), seg.frequency_at(t_ns), seg.fdot,
                          self._target)

    def arrival_ns(self) -> int:
        """Instant the current plan reaches its final (constant) segment."""
        return self._segments[-1].t0_ns

    def advance(self, t_ns: int) -> list[Crossing]:
        """Wingbeats (top-of-stroke instants) since the previous call, up to ``t_ns``."""
        t_ns = int(t_ns)
        out: list[Crossing] = []
        for seg in self._segments:
            end = seg.t1_ns if seg.t1_ns is not None else t_ns
            lo, hi = max(seg.t0_ns, self._advanced_ns), min(end, t_ns)
            if hi < lo:
                continue
            top = math.floor(seg.cycles_at(hi) + 1e-12)
            while self._count_at < top:
                n = self._count_at + 1
                t_cross = min(max(seg.time_of_cycles(n), seg.t0_ns), end)
                period = ((t_cross - self._last_crossing_ns) / NS
                          if self._last_crossing_ns is not None else math.nan)
                self._index += 1
                out.append(Crossing(self._index, t_cross, period))
                self._last_crossing_ns = t_cross
                self._count_at = n
        self._advanced_ns = max(self._advanced_ns, t_ns)
        self._prune(t_ns)
        return out

    def _prune(self, t_ns: int) -> None:
        while len(self._segments) > 1 and self._segments[1].t0_ns <= t_ns:
            self._segments.pop(0)
