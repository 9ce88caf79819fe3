"""A pitot-static pressure transducer on a spare analog input of the F/T DAQ (issue 22).

Linear calibration ``q = pa_per_v * (V - zero_v)``; the zero is re-taken at every wind-off tare
from the same settled samples the F/T offsets average, so the transducer's offset drift over a
night does not become a wind speed. Each read's mean is one ``/tunnel/dynamic_pressure`` stamped
at the read's middle sample, in the samples' own (mapped) time.
"""
from __future__ import annotations

import math
import threading
from typing import Optional

import numpy as np


class PitotChannel:
    def __init__(self, channel: str, pa_per_v: float, zero_v: float = 0.0) -> None:
        if not (math.isfinite(pa_per_v) and pa_per_v > 0):
            raise ValueError(f'pitot.pa_per_v must be > 0 (got {pa_per_v})')
        self.channel = channel.strip()
        self.pa_per_v = float(pa_per_v)
        self.zero_v = float(zero_v)
        self.zeroed_at_ns: Optional[int] = None
        self.zeros = 0
        self._lock = threading.Lock()
        self._tare_id: Optional[int] = None
        self._sum = 0.0
        self._count = 0
        self.last_pa = math.nan

    def pressure_pa(self, volts: np.ndarray) -> float:
        q = self.pa_per_v * (float(np.mean(volts)) - self.zero_v)
        self.last_pa = q
        return q

    def feed_tare(self, collector, volts: np.ndarray, stamps: np.ndarray) -> None:
        """Accumulate the volts of the samples ``collector`` (a TareCollector) is about to take;
        call before ``collector.feed``."""
        with self._lock:
            if self._tare_id != id(collector):
                self._tare_id, self._sum, self._count = id(collector), 0.0, 0
            start = int(np.searchsorted(stamps, collector.not_before_ns, side='left'))
            take = volts[start:][: max(0, collector.n - collector.count)]
            self._sum += float(np.sum(take))
            self._count += int(take.shape[0])

    def tared(self, collector, wind_on: Optional[bool]) -> bool:
        """The tare succeeded: re-zero if the wind was off (the tunnel said so); True if zeroed."""
        with self._lock:
            ok = self._tare_id == id(collector) and self._count > 0 and wind_on is False
            if ok:
                self.zero_v = self._sum / self._count
                self.zeroed_at_ns = collector.first_ns
                self.zeros += 1
            self._tare_id = None
            return ok

    def diagnostics(self) -> dict:
        return {'pitot_channel': self.channel, 'pitot_zero_v': f'{self.zero_v:.6f}',
                'pitot_zeros': self.zeros, 'pitot_q_pa': f'{self.last_pa:.3f}'}
