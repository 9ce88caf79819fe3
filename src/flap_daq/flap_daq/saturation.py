"""Saturation: per-axis load as a fraction of the sensor's rated range."""
from __future__ import annotations

import threading

import numpy as np


class SaturationMonitor:
    """Tracks max |raw load| / rated max per axis since the last ``take_period``.

    ``saturated`` is True while the latest block had an axis above ``fraction``.
    Raw (untared) loads are used: the gauges feel the whole load, offsets included.
    """

    def __init__(self, rated_max: np.ndarray, fraction: float) -> None:
        rated_max = np.asarray(rated_max, dtype=np.float64)
        if rated_max.shape != (6,) or not np.all(rated_max > 0):
            raise ValueError('rated_max must be six positive numbers')
        if not 0.0 < fraction <= 1.0:
            raise ValueError('saturation fraction must be in (0, 1]')
        self.rated_max = rated_max
        self.fraction = float(fraction)
        self._period_max = np.zeros(6)
        self.saturated = False
        self.saturated_axes: list[int] = []
        self._lock = threading.Lock()

    def update(self, raw: np.ndarray) -> bool:
        """Feed a (n, 6) raw block; returns whether it saturated."""
        if raw.shape[0] == 0:
            return self.saturated
        frac = np.abs(raw).max(axis=0) / self.rated_max
        with self._lock:
            np.maximum(self._period_max, frac, out=self._period_max)
            over = np.nonzero(frac > self.fraction)[0]
            self.saturated_axes = [int(i) for i in over]
            self.saturated = bool(over.size)
        return self.saturated

    def take_period(self) -> np.ndarray:
        """Per-axis max load fraction since the last call (then reset)."""
        with self._lock:
            out = self._period_max.copy()
            self._period_max[:] = 0.0
        return out
