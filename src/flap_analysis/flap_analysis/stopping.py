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
