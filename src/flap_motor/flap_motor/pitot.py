"""Freestream speed from a pitot-static probe: U = sqrt(2 q / rho), q on /tunnel/dynamic_pressure.

A measurement older than ``timeout_s`` (or none yet) is stale: the speed is unknown (NaN) and
``fault`` says why, which the tunnel reports and the sweep's wind suspender trips on. A small
negative q is the transducer's zero offset at rest (U = 0); one below ``-negative_limit_pa``
means swapped tubes or a bad zero and is a fault.
"""
from __future__ import annotations

import math
from typing import Optional

from flap_common.timeutil import NS


class PitotWind:
    """Latest dynamic pressure and its age."""

    def __init__(self, timeout_s: float, negative_limit_pa: float = 20.0,
                 topic: str = '/tunnel/dynamic_pressure') -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f'wind_timeout_s must be > 0 s, got {timeout_s!r}')
        self.timeout_ns = int(timeout_s * NS)
        self.negative_limit_pa = float(negative_limit_pa)
        self.topic = topic
        self._q: Optional[tuple[int, float]] = None

    def on_dynamic_pressure(self, t_ns: int, q_pa: float) -> None:
        self._q = (int(t_ns), float(q_pa))

    @property
    def q_pa(self) -> float:
        return math.nan if self._q is None else self._q[1]

    def age_s(self, t_ns: int) -> float:
        return math.nan if self._q is None else (int(t_ns) - self._q[0]) / NS

    def speed(self, t_ns: int, rho_kgpm3: float) -> tuple[float, str]:
        """(U [m/s], fault): U is NaN and fault non-empty when there is no valid measurement."""
        if self._q is None:
            return math.nan, f'no wind measurement yet: nothing on {self.topic}'
        age = self.age_s(t_ns)
        if age * NS > self.timeout_ns:
            return math.nan, (f'wind measurement stale: last {self.topic} {age:.1f} s ago '
                              f'(wind_timeout_s = {self.timeout_ns / NS:g} s)')
        q = self._q[1]
        if not math.isfinite(q):
            return math.nan, f'wind measurement invalid: {self.topic} reads {q!r} Pa'
        if q < -self.negative_limit_pa:
            return math.nan, (f'wind measurement invalid: {self.topic} reads q = {q:.1f} Pa '
                              f'(below -{self.negative_limit_pa:g} Pa): pitot tubes swapped or '
                              'the transducer zero has drifted; check and re-zero it')
        return math.sqrt(2.0 * max(q, 0.0) / rho_kgpm3), ''
