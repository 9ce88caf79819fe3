"""The interface every F/T backend implements, and the block of samples it returns."""
from __future__ import annotations

import abc
import threading
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from flap_daq.clock_model import ClockModel


class BackendFault(RuntimeError):
    """The device stopped delivering valid data (overrun, lost connection, ...)."""


@dataclass
class Block:
    """Consecutive samples: sample k has device index ``first_index + k``; its host stamp is
    ``stamps[k]`` (the clock model's mapping, ``clock_model.Segment``) or, without ``stamps``,
    ``t0_ns + round(k * 1e9 / stamp_rate_hz)``. ``sample_rate_hz`` is the device's nominal rate;
    ``stamp_rate_hz`` the block's rate on the host timeline (0 = sample_rate_hz)."""

    first_index: int
    t0_ns: int
    sample_rate_hz: float
    data: np.ndarray            # (n, 6) Fx Fy Fz Tx Ty Tz in N and N m, untared
    gauge_fraction: Optional[np.ndarray] = None   # (6,) peak |gauge V| / input range, if known
    status: int = 0             # sensor status word (OR of the block's records; 0 = healthy)
    stamps: Optional[np.ndarray] = None           # (n,) int64 host stamps (the mapped device time)
    stamp_rate_hz: float = 0.0
    aux: Optional[dict] = None  # extra analog inputs on the same sample clock: name -> (n,) volts

    def __len__(self) -> int:
        return int(self.data.shape[0])

    @property
    def host_rate_hz(self) -> float:
        return float(self.stamp_rate_hz or self.sample_rate_hz)

    def stamps_ns(self) -> np.ndarray:
        """Host stamp of every sample [int64 ns]."""
        if self.stamps is not None:
            return self.stamps
        k = np.arange(len(self), dtype=np.float64)
        return self.t0_ns + np.round(k * (1e9 / self.host_rate_hz)).astype(np.int64)


@dataclass
class Health:
    """Counters a backend keeps for /diagnostics and /ft/status."""

    samples_read: int = 0
    samples_dropped: int = 0    # lost: gaps in the device counter / sequence
    samples_duplicate: int = 0  # duplicate or reordered records dropped (Net F/T)
    overruns: int = 0           # device buffer overruns / FIFO overflows
    status_errors: int = 0      # records with a non-zero sensor status word
    last_status: int = 0        # the latest non-zero status word
    faults: int = 0
    reconnects: int = 0
    ok: bool = True
    message: str = 'not started'
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def fault(self, message: str) -> None:
        with self.lock:
            self.faults += 1
            self.ok = False
            self.message = message

    def good(self, message: str = 'streaming') -> None:
        with self.lock:
            self.ok = True
            self.message = message


class Backend(abc.ABC):
    """An F/T source. ``read_block`` returns the next contiguous block (or None on timeout).

    The node calls start(), then read_block() in a loop from its acquisition thread, then stop().
    """

    name: str = 'abstract'

    def __init__(self, sample_rate_hz: float, rated_max: np.ndarray, serial: str = '') -> None:
        self.sample_rate_hz = float(sample_rate_hz)
        self.rated_max = np.asarray(rated_max, dtype=np.float64)
        self.serial = serial
        self.health = Health()
        self.clock_options: dict = {}           # ClockModel keywords (the node sets them)
        self.clock: Optional[ClockModel] = None

    def make_clock(self) -> ClockModel:
        """The clock model of this acquisition (once the rate is known); kept across restarts."""
        if self.clock is None:
            self.clock = ClockModel(self.sample_rate_hz, **self.clock_options)
        return self.clock

    def stamped_block(self, first_index: int, data: np.ndarray, arrival_ns: int,
                      **kw) -> Block:
        """A Block whose samples are stamped by the clock model from their device index and
        when the read returned (``arrival_ns``, host clock)."""
        clock = self.make_clock()
        stamps = clock.stamp(first_index, data.shape[0], arrival_ns)
        seg = clock.segment
        return Block(first_index, int(stamps[0]), self.sample_rate_hz, data, stamps=stamps,
                     stamp_rate_hz=seg.rate_hz, **kw)

    @abc.abstractmethod
    def start(self) -> None:
        """Begin acquisition (hardware-timed where the device allows)."""

    @abc.abstractmethod
    def stop(self) -> None:
        """End acquisition and release the device; safe to call twice."""

    def restart(self) -> None:
        """Re-arm after a fault; the default is stop() then start()."""
        self.stop()
        self.start()
        with self.health.lock:
            self.health.reconnects += 1

    @abc.abstractmethod
    def read_block(self, timeout_s: float) -> Optional[Block]:
        """Next contiguous block; None if nothing arrived in ``timeout_s``; BackendFault on a fault."""
