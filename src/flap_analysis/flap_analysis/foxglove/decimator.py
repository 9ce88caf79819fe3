"""Block-mean decimation of the F/T stream for /ft/wrench_preview.

Output bins are fixed on the device's sample counter: sample ``i`` (nominal rate ``r``) falls
into bin ``floor(i * p / r)`` for an output rate ``p``, so the preview keeps exactly ``p`` points
per second of samples even when ``r / p`` is not an integer (bins of 18 or 19 samples, ...).
``r`` is the device's nominal rate (WrenchBlock.device_rate_hz; for records without it, the
first block's rate to the nearest Hz), taken once: a block's ``sample_rate_hz`` is its rate on
the host timeline, which the DAQ's clock model moves by a few ppm (issue 21), and the bins must
not move with it. Each point is the mean of its
bin's samples, stamped at the mean of their sample times (each block's own stamp and rate). A
bin that straddles two blocks is completed by the next block; a gap in the counter closes the
open bin with the samples it has.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np


class BlockMeanDecimator:
    """Feed sample blocks with :meth:`add`; get back the completed bins' (stamps, means)."""

    def __init__(self, out_rate_hz: float) -> None:
        if not (math.isfinite(out_rate_hz) and out_rate_hz > 0):
            raise ValueError(f'preview rate {out_rate_hz!r} Hz: give a positive number')
        self.out_rate_hz = float(out_rate_hz)
        self._open: Optional[tuple[int, int, np.ndarray, float, int]] = None  # bin, n, sum, tsum, t_ref
        self._next_index: Optional[int] = None
        self._bin_rate: Optional[float] = None      # the device's nominal rate [Hz]

    def add(self, stamp_ns: int, sample_rate_hz: float, first_index: int, wrench: np.ndarray,
            device_rate_hz: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Add a block (first sample at ``stamp_ns``, sample k at ``stamp_ns + k / rate``).

        Returns int64 stamps [ns] and an (m, 6) array of means of the bins it completed.
        """
        w = np.asarray(wrench, dtype=np.float64).reshape(-1, 6)
        n = w.shape[0]
        done_t: list[np.ndarray] = []
        done_w: list[np.ndarray] = []
        if n == 0 or not (sample_rate_hz > 0 and math.isfinite(sample_rate_hz)):
            return np.empty(0, np.int64), np.empty((0, 6))
        if self._bin_rate is None:
            self._bin_rate = (float(device_rate_hz) if device_rate_hz > 0 and math.isfinite(device_rate_hz)
                              else float(max(1, round(sample_rate_hz))))
        if self._open is not None and first_index != self._next_index:
            self._close(done_t, done_w)
        idx = first_index + np.arange(n, dtype=np.int64)
        bins = np.floor(idx * (self.out_rate_hz / self._bin_rate)).astype(np.int64)
        starts = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
        counts = np.diff(np.r_[starts, n]).astype(np.float64)
        sums = np.add.reduceat(w, starts, axis=0)
        tsums = np.add.reduceat(np.arange(n, dtype=np.float64) * (1e9 / sample_rate_hz), starts)
        if self._open is not None and bins[0] == self._open[0]:   # the block continues the open bin
            _, on, osum, otsum, oref = self._open
            sums[0] += osum
            tsums[0] += otsum + on * float(oref - stamp_ns)       # re-referenced to stamp_ns
            counts[0] += on
            self._open = None
        elif self._open is not None:
            self._close(done_t, done_w)
        stamps = stamp_ns + np.round(tsums / counts).astype(np.int64)
        done_t.append(stamps[:-1])
        done_w.append(sums[:-1] / counts[:-1, None])
        self._open = (int(bins[-1]), int(counts[-1]), sums[-1].copy(), float(tsums[-1]), int(stamp_ns))
        self._next_index = first_index + n
        return np.concatenate(done_t), np.concatenate(done_w)

    def _close(self, done_t: list, done_w: list) -> None:
        _, n, s, tsum, ref = self._open
        done_t.append(np.array([ref + int(round(tsum / n))], np.int64))
        done_w.append((s / n)[None, :])
        self._open = None
