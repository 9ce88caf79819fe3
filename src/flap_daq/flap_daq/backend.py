"""The interface every F/T backend implements, and the block of samples it returns."""
from __future__ import annotations

import abc
import threading
from dataclasses import dataclass, field
from typing import Optional

import numpy as np


class BackendFault(RuntimeError):
    """The device stopped delivering valid data (overrun, lost connection, ...)."""


@dataclass
class Block:
    """Consecutive samples: sample k has index ``first_index + k`` and time
    ``t0_ns + round(k * 1e9 / sample_rate_hz)`` on the device clock."""

    first_index: int
    t0_ns: int
    sample_rate_hz: float
    data: np.ndarray            # (n, 6) Fx Fy Fz Tx Ty Tz in N and N m, untared
    gauge_fraction: Optional[np.ndarray] = None   # (6,) peak |gauge V| / input range, if known
    status: int = 0             # sensor status word (OR of the block's records; 0 = healthy)

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def stamps_ns(self) -> np.ndarray:
        """Device time of every sample [int64 ns]."""
        k = np.arange(len(self), dtype=np.float64)
        return self.t0_ns + np.round(k * (1e9 / self.sample_rate_hz)).astype(np.int64)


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
