"""Stopping rule for a trial's window (issue 27): stop once the answer is known.

Each complete wingbeat k gives a cycle-averaged value x_k (C_M_LE, or the pitch moment in N m
with the wind off). The window's answer is the mean of the x_k; its standard error must allow
for the serial correlation of consecutive wingbeats (a wake that remembers the last cycle, slow
structural modes): treating the x_k as independent would stop too early with a SE too small.

The running SE assumes x_k is AR(1) with lag-1 correlation rho, for which the variance of the
mean of n values is exactly

    var(x_bar) = s^2 / n * [ (1 + rho) / (1 - rho) - 2 rho (1 - rho^n) / (n (1 - rho)^2) ]

with s^2 the marginal variance. rho is estimated from the window's own lag-1 autocorrelation,
clipped to [0, RHO_MAX]: a negative estimate (usually noise) never shrinks the SE below the
independent one. Everything is kept as running sums, so each wingbeat costs O(1) (the live
path adds one value per wingbeat; the estimate is current as soon as the wingbeat closes).

``StopRule.decide`` ends the window at the first whole wingbeat n >= min_wingbeats where
SE <= target ('se_target'), and at max_wingbeats at the latest ('max_wingbeats'). Optional
stopping biases nothing in expectation for a mean of a stationary series whose stopping
depends only on its SE estimate to first order; bench/bench_protocols.py measures it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Optional

import numpy as np

RHO_MAX = 0.95
REASON_SE = 'se_target'
REASON_MAX = 'max_wingbeats'


def ar1_mean_variance_factor(rho: float, n: int) -> float:
    """n var(x_bar) / s^2 for an AR(1) series of n values with lag-1 correlation ``rho``."""
    if n <= 0:
        return math.nan
    if rho == 0.0:
        return 1.0
    return (1 + rho) / (1 - rho) - 2 * rho * (1 - rho ** n) / (n * (1 - rho) ** 2)


class RunningSE:
    """Running mean of per-wingbeat values and its serial-correlation-corrected SE."""

    def __init__(self) -> None:
        self.n = 0
        self._sum = 0.0
        self._sum2 = 0.0
        self._lag = 0.0          # sum of x_k x_{k-1}
        self._first = 0.0
        self._last = 0.0

    def add(self, x: float) -> None:
        x = float(x)
        if not math.isfinite(x):
            raise ValueError(f'stopping: a wingbeat value must be finite, got {x!r}')
        if self.n:
            self._lag += x * self._last
        else:
            self._first = x
        self.n += 1
        self._sum += x
        self._sum2 += x * x
        self._last = x

    def extend(self, xs: Iterable[float]) -> None:
        for x in xs:
            self.add(x)

    @property
    def mean(self) -> float:
        return self._sum / self.n if self.n else math.nan

    @property
    def variance(self) -> float:
        """Sample variance (n - 1) of the values."""
        if self.n < 2:
            return math.nan
        return max(self._sum2 - self._sum ** 2 / self.n, 0.0) / (self.n - 1)

    @property
    def rho(self) -> float:
        """Lag-1 autocorrelation estimate, clipped to [0, RHO_MAX] (nan before 3 values)."""
        n = self.n
        if n < 3:
            return math.nan
        m = self.mean
        c0 = self._sum2 - n * m * m
        if c0 <= 0:
            return 0.0
        # sum_{k>=1} (x_k - m)(x_{k-1} - m) from the running sums
        c1 = self._lag - m * (2 * self._sum - self._first - self._last) + (n - 1) * m * m
        return min(max(c1 / c0, 0.0), RHO_MAX)

    @property
    def se(self) -> float:
        """SE of the running mean, AR(1)-corrected (nan before 3 values)."""
        if self.n < 3:
            return math.nan
        return math.sqrt(self.variance / self.n * ar1_mean_variance_factor(self.rho, self.n))


@dataclass(frozen=True)
class StopRule:
    """End the window at the first whole wingbeat >= min_wingbeats with SE <= se_target."""
    se_target: float
    min_wingbeats: int = 30
    max_wingbeats: int = 180

    def __post_init__(self) -> None:
        if not (self.se_target > 0 and math.isfinite(self.se_target)):
            raise ValueError(f'stopping: se_target must be a positive number, got {self.se_target!r}')
        if not 3 <= self.min_wingbeats <= self.max_wingbeats:
            raise ValueError(f'stopping: need 3 <= min_wingbeats <= max_wingbeats, got '
                             f'{self.min_wingbeats}, {self.max_wingbeats}')

    def decide(self, running: RunningSE) -> Optional[str]:
        """Why the window ends after the wingbeats seen so far ('se_target', 'max_wingbeats'),
        or None to go on."""
        if running.n >= self.max_wingbeats:
            return REASON_MAX
        if running.n >= self.min_wingbeats and running.se <= self.se_target:
            return REASON_SE
        return None

    def run(self, values: Iterable[float]) -> tuple[int, str, RunningSE]:
        """Feed wingbeat values until the rule stops: (wingbeats used, reason, running state).
        A series that runs out first ends with reason 'exhausted'."""
        running = RunningSE()
        for x in values:
            running.add(x)
            why = self.decide(running)
            if why:
                return running.n, why, running
        return running.n, 'exhausted', running


def expected_wingbeats(sigma: float, rho: float, rule: StopRule, n_planned: int) -> float:
    """Wingbeats a window is expected to take under ``rule`` when its per-wingbeat values have
    marginal SD ``sigma`` and lag-1 correlation ``rho`` (for the tunnel-time estimate):
    the smallest n with sigma sqrt(factor(rho, n) / n) <= target, within [min, min(max, planned)]."""
    hi = min(rule.max_wingbeats, n_planned)
    lo = min(rule.min_wingbeats, hi)
    for n in range(lo, hi + 1):
        if sigma * math.sqrt(ar1_mean_variance_factor(rho, n) / n) <= rule.se_target:
            return float(n)
    return float(hi)


class LiveWindow:
    """The running answer of an open window, fed as the live path receives it (issue 27).

    Wrench samples (sensor frame, as /ft/wrench) and wingbeat marks (/motor/wingbeat: the
    start of wingbeat ``index`` at ``t_ns``) arrive in any interleaving; each wingbeat whose
    end mark and samples up to that mark have arrived is averaged once (whole wingbeats only,
    as the offline reduction averages them) and its pitch moment about the leading edge,
    divided by q S c when ``q_pa`` > 0 (else in N m), goes into a RunningSE. ``poll`` returns
    the rule's reason ('se_target' / 'max_wingbeats') at the first wingbeat that meets it,
    with the wingbeat's end stamp: the window ends there. Cost: O(samples) memory and time,
    samples before the first mark are dropped, a wingbeat's samples are freed once used.
    """

    def __init__(self, rule: StopRule, le_offset_m: float, rotation: Optional[np.ndarray] = None,
                 q_pa: float = 0.0, wing_area_m2: float = 1.0, chord_m: float = 1.0) -> None:
        self.rule = rule
        self.le = float(le_offset_m)
        self.rot = None if rotation is None else np.asarray(rotation, dtype=float)
        self.scale = q_pa * wing_area_m2 * chord_m if q_pa > 0 else 1.0
        self.running = RunningSE()
        self._t: list[np.ndarray] = []
        self._w: list[np.ndarray] = []
        self._marks: list[int] = []
        self.reason: Optional[str] = None
        self.end_ns: Optional[int] = None
        self.latest_sample_ns = -1

    def add_samples(self, t_ns: np.ndarray, w: np.ndarray) -> None:
        t_ns = np.asarray(t_ns, dtype=np.int64)
        if t_ns.size:
            self._t.append(t_ns)
            self._w.append(np.asarray(w, dtype=float))
            self.latest_sample_ns = max(self.latest_sample_ns, int(t_ns[-1]))

    def add_mark(self, t_ns: int) -> None:
        self._marks.append(int(t_ns))

    def _moment(self, w: np.ndarray) -> float:
        mean = w.mean(axis=0)
        if self.rot is not None:        # sensor -> body axes, as reduction.to_body
            mean = np.concatenate([self.rot @ mean[:3], self.rot @ mean[3:]])
        return float(-mean[4] - self.le * mean[2]) / self.scale

    def poll(self) -> Optional[str]:
        """Average every wingbeat now complete; the reason the window ends, or None."""
        if self.reason is not None:
            return self.reason
        while len(self._marks) >= 2 and self.latest_sample_ns >= self._marks[1]:
            start, end = self._marks[0], self._marks[1]
            t = np.concatenate(self._t) if len(self._t) > 1 else (self._t[0] if self._t else np.zeros(0, np.int64))
            w = np.concatenate(self._w) if len(self._w) > 1 else (self._w[0] if self._w else np.zeros((0, 6)))
            inside = (t >= start) & (t < end)
            keep = t >= end
            self._t, self._w = ([t[keep]], [w[keep]]) if keep.any() else ([], [])
            self._marks.pop(0)
            if not inside.any():
                continue
            self.running.add(self._moment(w[inside]))
            why = self.rule.decide(self.running)
            if why:
                self.reason, self.end_ns = why, end
                return why
        return None
