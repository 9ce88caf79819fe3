"""Saturation: per-axis load as a fraction of the rated range, and per-gauge voltage.

ATI: a strain gauge can saturate while the resolved wrench looks in range (the matrix mixes
the gauges), so a backend that sees gauge volts (nidaqmx) also reports each gauge's peak |V|
as a fraction of the input range; either trips saturation.
"""
from __future__ import annotations

import threading
from typing import Optional

import numpy as np


class SaturationMonitor:
    """Tracks max |raw load| / rated max per axis, and max gauge fraction, since ``take_period``.

    ``saturated`` is True while the latest block had an axis above ``fraction`` or a gauge
    above ``gauge_fraction`` of its input range. Raw (untared) loads are used: the gauges feel
    the whole load, offsets included.
    """

    def __init__(self, rated_max: np.ndarray, fraction: float, gauge_fraction: float = 0.95) -> None:
        rated_max = np.asarray(rated_max, dtype=np.float64)
        if rated_max.shape != (6,) or not np.all(rated_max > 0):
            raise ValueError('rated_max must be six positive numbers')
        if not 0.0 < fraction <= 1.0:
            raise ValueError('saturation fraction must be in (0, 1]')
        if not 0.0 < gauge_fraction <= 1.0:
            raise ValueError('gauge saturation fraction must be in (0, 1]')
        self.rated_max = rated_max
        self.fraction = float(fraction)
        self.gauge_fraction = float(gauge_fraction)
        self._period_max = np.zeros(6)
        self._period_gauge = np.zeros(6)
        self.saturated = False
        self.saturated_axes: list[int] = []
        self.saturated_gauges: list[int] = []
        self._lock = threading.Lock()

    def update(self, raw: np.ndarray, gauge: Optional[np.ndarray] = None) -> bool:
        """Feed a (n, 6) raw block (and its (6,) peak gauge fractions); returns whether it saturated."""
        if raw.shape[0] == 0:
            return self.saturated
        frac = np.abs(raw).max(axis=0) / self.rated_max
        with self._lock:
            np.maximum(self._period_max, frac, out=self._period_max)
            over = np.nonzero(frac > self.fraction)[0]
            self.saturated_axes = [int(i) for i in over]
            self.saturated_gauges = []
            if gauge is not None:
                np.maximum(self._period_gauge, gauge, out=self._period_gauge)
                self.saturated_gauges = [int(i) for i in np.nonzero(gauge >= self.gauge_fraction)[0]]
            self.saturated = bool(over.size or self.saturated_gauges)
        return self.saturated

    def describe(self) -> str:
        """What saturates, e.g. 'Fz above 80 % of rated range; gauge G3 at >= 95 % of its input range'."""
        axes = ('Fx', 'Fy', 'Fz', 'Tx', 'Ty', 'Tz')
        with self._lock:
            parts = []
            if self.saturated_axes:
                parts.append(', '.join(axes[i] for i in self.saturated_axes) +
                             f' above {self.fraction:.0%} of rated range')
            if self.saturated_gauges:
                parts.append('gauge ' + ', '.join(f'G{i}' for i in self.saturated_gauges) +
                             f' at >= {self.gauge_fraction:.0%} of its input range')
        return '; '.join(parts)

    def take_period(self) -> np.ndarray:
        """Per-axis max load fraction since the last call (then reset)."""
        with self._lock:
            out = self._period_max.copy()
            self._period_max[:] = 0.0
        return out

    def take_gauge_period(self) -> np.ndarray:
        """Per-gauge max |V| / range since the last call (zeros if the backend has no volts)."""
        with self._lock:
            out = self._period_gauge.copy()
            self._period_gauge[:] = 0.0
        return out
