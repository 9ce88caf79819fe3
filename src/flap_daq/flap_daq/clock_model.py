"""The device's sample clock mapped onto the host timeline (pure core, no rclpy).

A DAQ samples on its own crystal: sample ``i`` is taken at device time ``d = i / rate``. The host
sees only when blocks of samples arrive. A block whose last sample is ``j`` cannot arrive before
that sample was taken, and usually arrives a little (and sometimes a lot) later, so
``y = arrival - d`` lies on or above the line ``a + b d`` (host time of device time ``d`` is
``a + (1 + b) d``). The model keeps the minimum of ``y`` per ``bin_s`` of device time over a
sliding ``window_s`` (the lower envelope), fits the line through those minima by least squares,
drops minima well above it (bins in which every block was delayed) and fits again.

The stamps handed out follow a *published* mapping: straight segments, re-knotted at most once
per ``knot_s`` of device time at a block boundary, each starting where the previous one ends (so
stamps never jump and never go backwards), whose slope is the fit's plus a correction
``(estimate - published) / slew_time_s`` bounded by ``max_slew_ppm``: a correction is slewed,
never stepped. Inside a segment, sample ``i`` is stamped ``t0 + round((i - i0) * 1e9 / r)`` with
``r`` the segment's rate on the host timeline, the same rule a WrenchBlock reader applies to
``header.stamp`` and ``sample_rate_hz``.

A residual of a new block beyond ``-step_threshold_s`` (a block that arrived before it was
sampled) or beyond ``+step_threshold_s`` for ``step_confirm_s`` of host time (every block late
by the same amount: not a scheduling delay, which the next reads catch up) is a step of the host
clock: it is reported as an event, the envelope is shifted by the step, and the published mapping
slews to the new timeline. A fitted drift beyond ``max_drift_ppm`` is reported as an event too.

With ``enabled=False`` the stamps are the naive ``t0 + i / rate`` (``t0`` = the host clock at
start), as before the model existed; the estimate is still computed and reported.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np



@dataclass(frozen=True)
class ClockEvent:
    """Something the operator should know about the device clock."""

    host_ns: int
    kind: str           # 'host_step' | 'drift_high' | 'drift_ok'
    message: str
    value: float        # the step [s] or the drift [ppm]


@dataclass(frozen=True)
class ClockStatus:
    """What /ft/status and /diagnostics report about the mapping."""

    enabled: bool
    drift_ppm: float    # device clock rate vs the host's, (f_device / f_nominal - 1) as the host sees it
    offset_s: float     # published stamp minus the naive stamp (start reading + i / rate), newest sample
    latency_s: float    # median arrival minus published stamp of a block's last sample (recent blocks)
    residual_s: float   # rms of the envelope's minima about the fit
    slew_s: float       # estimate minus published stamp at the newest sample (still to slew)
    steps: int          # host clock steps seen
    bins: int           # envelope points in the fit


@dataclass
class Segment:
    """One straight piece of the published mapping: stamp(i) = t0_ns + round((i - i0) * period_ns)."""

    i0: int
    t0_ns: int
    rate_hz: float      # samples per second of host time

    def stamps(self, first_index: int, n: int) -> np.ndarray:
        k = np.arange(first_index - self.i0, first_index - self.i0 + n, dtype=np.float64)
        return self.t0_ns + np.round(k * (1e9 / self.rate_hz)).astype(np.int64)

    def stamp(self, index: int) -> int:
        return self.t0_ns + int(round((index - self.i0) * (1e9 / self.rate_hz)))


def _line(d: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares y = a + b d."""
    dm, ym = d.mean(), y.mean()
    dd = d - dm
    b = float(np.dot(dd, y - ym) / np.dot(dd, dd))
    return float(ym - b * dm), b


def _hull_line(points: list) -> Optional[tuple[float, float]]:
    """(a, b) of the lower convex hull's edge above the points' mean d: the line under every point
    closest to them on average (the lower envelope of few points). None if they span < 0.5 s."""
    if len(points) < 2 or points[-1][0] - points[0][0] < 0.5:
        return None
    hull: list = []
    for p in points:                                  # sorted by d: Andrew's monotone chain
        while len(hull) >= 2 and ((hull[-1][0] - hull[-2][0]) * (p[1] - hull[-2][1])
                                  - (hull[-1][1] - hull[-2][1]) * (p[0] - hull[-2][0])) <= 0:
            hull.pop()
        hull.append(p)
    dm = sum(p[0] for p in points) / len(points)
    for (d0, y0), (d1, y1) in zip(hull, hull[1:]):
        if d1 >= dm and d1 > d0:
            b = (y1 - y0) / (d1 - d0)
            return y0 - b * d0, b
    return None


class ClockModel:
    """Device sample index -> host stamp [ns], estimated from block arrivals. See module doc."""

    def __init__(self, rate_hz: float, enabled: bool = True, window_s: float = 300.0,
                 bin_s: float = 2.0, knot_s: float = 1.0, slew_time_s: float = 10.0,
                 max_slew_ppm: float = 5000.0,
                 max_drift_ppm: float = 500.0, step_threshold_s: float = 0.25,
                 step_confirm_s: float = 1.0) -> None:
        if not rate_hz > 0:
            raise ValueError(f'clock model: sample rate must be > 0, got {rate_hz}')
        if not (0 < bin_s and window_s >= 3 * bin_s):
            raise ValueError('clock model: need bin_s > 0 and window_s >= 3 bin_s')
        self.rate_hz = float(rate_hz)
        self.enabled = bool(enabled)
        self.window_s, self.bin_s = float(window_s), float(bin_s)
        self.slew_time_s, self.max_slew = float(slew_time_s), float(max_slew_ppm) * 1e-6
        self.max_drift_ppm = float(max_drift_ppm)
        self.step_threshold_s, self.step_confirm_s = float(step_threshold_s), float(step_confirm_s)
        self.knot_samples = max(1, int(round(knot_s * self.rate_hz)))
        self._naive_t0: Optional[int] = None     # host clock read at start
        self._ref: Optional[int] = None          # host ns origin of the float arithmetic
        self._bins: deque[list] = deque()        # [key, d, y] minima, oldest first
        self._young: list[tuple[float, float]] = []   # every (d, y) until the bins can be fitted
        self._a = 0.0                            # fit: host - ref = a + (1 + b) d   [s]
        self._b = 0.0
        self._fitted = False                     # a line from >= 3 bins
        self._have_estimate = False
        self._residual = math.nan
        self._kept = 0
        self._above_since: Optional[float] = None
        self._above_min = math.inf
        self._above_n = 0
        self._latency: deque[float] = deque(maxlen=256)
        self._seg: Optional[Segment] = None
        self._last_index: Optional[int] = None
        self._last_stamp: Optional[int] = None
        self._events: list[ClockEvent] = []
        self._drift_warned = False
        self.steps = 0

    # ---- inputs ---------------------------------------------------------------------------
    def start(self, host_ns: int) -> None:
        """The host clock when the device started (the naive anchor); later calls keep it."""
        if self._naive_t0 is None:
            self._naive_t0 = int(host_ns)

    def stamp(self, first_index: int, n: int, arrival_ns: int) -> np.ndarray:
        """Observe a block of ``n`` samples from ``first_index`` that arrived at ``arrival_ns``
        (host clock) and return its samples' host stamps [int64 ns]."""
        first_index, n, arrival_ns = int(first_index), int(n), int(arrival_ns)
        if n <= 0:
            return np.empty(0, np.int64)
        if self._ref is None:
            self._ref = arrival_ns
        if self._naive_t0 is None:
            self._naive_t0 = arrival_ns - int(round((first_index + n - 1) * 1e9 / self.rate_hz))
        last = first_index + n - 1
        self._observe(last, arrival_ns)
        seg = self._segment_for(first_index) if self.enabled else self.naive_segment()
        out = seg.stamps(first_index, n)
        self._latency.append((arrival_ns - int(out[-1])) / 1e9)
        self._last_index, self._last_stamp = last, int(out[-1])
        return out

    def naive_segment(self) -> Segment:
        return Segment(0, int(self._naive_t0 or 0), self.rate_hz)

    @property
    def segment(self) -> Optional[Segment]:
        """The published segment the latest block was stamped with."""
        return self._seg if self.enabled else (self.naive_segment() if self._naive_t0 is not None else None)

    def estimate_ns(self, index: int) -> int:
        """The fit's host time of sample ``index`` (not slewed)."""
        d = index / self.rate_hz
        return int(self._ref or 0) + int(round((self._a + (1.0 + self._b) * d) * 1e9))

    def index_at(self, host_ns: int) -> int:
        """The device sample index placed at ``host_ns`` (e.g. to index a re-armed task): the last
        index the published mapping stamps at or before ``host_ns``, so a re-indexed stream's
        samples are never stamped after they arrived (the fit may still be slewing: placing by the
        fit would put them ahead of the host clock by the slew still to come)."""
        seg = self.segment
        if seg is not None:
            return seg.i0 + int(math.floor((int(host_ns) - seg.t0_ns) * seg.rate_hz / 1e9))
        if not self._have_estimate:
            return int(round((host_ns - (self._naive_t0 or host_ns)) * self.rate_hz / 1e9))
        h = (int(host_ns) - int(self._ref)) / 1e9
        return int(round((h - self._a) / (1.0 + self._b) * self.rate_hz))

    def pop_events(self) -> list[ClockEvent]:
        ev, self._events = self._events, []
        return ev

    def status(self) -> ClockStatus:
        drift = (1.0 / (1.0 + self._b) - 1.0) * 1e6 if self._fitted else math.nan
        offset = slew = math.nan
        if self._last_index is not None:
            naive = self.naive_segment().stamp(self._last_index)
            offset = (self._last_stamp - naive) / 1e9
            slew = (self.estimate_ns(self._last_index) - self._last_stamp) / 1e9
        lat = float(np.median(self._latency)) if self._latency else math.nan
        return ClockStatus(self.enabled, drift, offset, lat, self._residual, slew, self.steps,
                           self._kept)

    # ---- estimate -------------------------------------------------------------------------
    def _observe(self, last: int, arrival_ns: int) -> None:
        d = last / self.rate_hz
        h = (arrival_ns - self._ref) / 1e9
        y = h - d
        if self._have_estimate:
            self._check_step(h, y - (self._a + self._b * d), arrival_ns)
        key = int(d // self.bin_s)
        bins = self._bins
        if not self._fitted:
            self._young.append((d, y))
        if bins and bins[-1][0] == key:
            if y < bins[-1][2]:
                bins[-1][1], bins[-1][2] = d, y
            if not self._fitted:                      # young: follow the envelope at once
                self._fit(include_open=True)
            return
        closed = bool(bins)
        bins.append([key, d, y])
        while bins and bins[0][1] < d - self.window_s:
            bins.popleft()
        if closed:
            self._fit(include_open=False)
        elif not self._have_estimate:
            self._fit(include_open=True)

    def _fit(self, include_open: bool) -> None:
        rows = list(self._bins) if include_open else list(self._bins)[:-1]
        if not rows:
            return
        d = np.fromiter((r[1] for r in rows), np.float64, len(rows))
        y = np.fromiter((r[2] for r in rows), np.float64, len(rows))
        if len(rows) < 3 or d[-1] - d[0] < 2 * self.bin_s:
            # young: the lower convex hull of every arrival so far (no bins to take minima of yet)
            line = _hull_line(self._young)
            if line is not None and abs(line[1]) <= self.max_slew:
                self._a, self._b = line
            elif line is not None:
                # a slope no crystal has: early arrivals delayed (a loaded start), not drift; the
                # line of bounded slope under every arrival (else the stamps overshoot by the delay)
                self._b = math.copysign(self.max_slew, line[1])
                self._a = min(yy - self._b * dd for dd, yy in self._young)
            else:
                self._a = float(np.min(y - self._b * d))
            self._have_estimate = True
            self._kept = len(rows)
            return
        self._young = []
        a, b = _line(d, y)
        r = y - (a + b * d)
        med = float(np.median(r))
        mad = 1.4826 * float(np.median(np.abs(r - med)))
        keep = r <= med + max(3.0 * mad, 1e-4)              # drop the minima of delayed bins
        if 3 <= int(keep.sum()) < len(d):
            a, b = _line(d[keep], y[keep])
        rk = (y - (a + b * d))[keep]
        self._a, self._b = a, b
        self._residual = float(np.sqrt(np.mean(rk * rk)))
        self._kept = int(keep.sum())
        self._fitted = self._have_estimate = True
        drift = (1.0 / (1.0 + b) - 1.0) * 1e6
        if abs(drift) > self.max_drift_ppm and not self._drift_warned and self._kept >= 10:
            self._drift_warned = True
            self._event('drift_high', drift,
                        f'device clock drift {drift:+.0f} ppm is beyond {self.max_drift_ppm:.0f} ppm: '
                        'the device clock or its rate setting is suspect (check sample_rate_hz)')
        elif self._drift_warned and abs(drift) < 0.8 * self.max_drift_ppm:
            self._drift_warned = False
            self._event('drift_ok', drift, f'device clock drift back to {drift:+.0f} ppm')

    def _check_step(self, h: float, r: float, arrival_ns: int) -> None:
        step = None
        if r < -self.step_threshold_s:
            step = r                                  # arrived before it was sampled: clock went back
        elif r > self.step_threshold_s:
            if self._above_since is None:
                self._above_since, self._above_min, self._above_n = h, r, 0
            self._above_min = min(self._above_min, r)
            self._above_n += 1
            if h - self._above_since >= self.step_confirm_s and self._above_n >= 3:
                step = self._above_min                # every block late by the same: clock went on
        else:
            self._above_since = None
        if step is None:
            return
        self._above_since = None
        for row in self._bins:                        # the envelope on the new host timeline
            row[2] += step
        self._a += step
        self.steps += 1
        self._event('host_step', step,
                    f'host clock stepped {step:+.3f} s (NTP or a manual set?): F/T stamps stay '
                    f'continuous and slew onto the new host time at up to '
                    f'{self.max_slew * 1e6:.0f} ppm')

    def _event(self, kind: str, value: float, message: str) -> None:
        t = self._last_stamp if self._last_stamp is not None else (self._ref or 0)
        self._events.append(ClockEvent(int(t), kind, message, float(value)))

    # ---- published mapping ---------------------------------------------------------------
    def _segment_for(self, first_index: int) -> Segment:
        seg = self._seg
        if seg is None:
            self._seg = Segment(first_index, self.estimate_ns(first_index),
                                self.rate_hz / (1.0 + self._b))
            return self._seg
        if first_index - seg.i0 < self.knot_samples:
            return seg
        t0 = seg.stamp(first_index)
        err = (self.estimate_ns(first_index) - t0) / 1e9
        # while the fit is young its errors are those of the first seconds: slew them out faster
        slew_time = self.slew_time_s if self._kept >= 5 else min(self.slew_time_s, 2.0)
        c = max(-self.max_slew, min(self.max_slew, err / slew_time))
        self._seg = Segment(first_index, t0, self.rate_hz / (1.0 + self._b + c))
        return self._seg
