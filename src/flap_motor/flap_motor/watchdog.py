"""Heartbeat lease: while the wings flap, a client must keep feeding the watchdog.

The lease is armed while flapping is commanded; each heartbeat (and each accepted command)
renews it. If no heartbeat arrives for ``timeout_s`` the lease expires and the motor must
ramp to a stop. ``timeout_s = 0`` disables the watchdog (bench work by hand only).
"""
from __future__ import annotations

import math
from typing import Optional

from flap_common.timeutil import NS


class Watchdog:
    """Lease of ``timeout_s`` seconds, renewed by ``feed``; times are int nanoseconds."""

    def __init__(self, timeout_s: float) -> None:
        if not (math.isfinite(timeout_s) and timeout_s >= 0):
            raise ValueError(f'watchdog_timeout_s must be >= 0 (0 disables), got {timeout_s!r}')
        self.timeout_ns = int(round(timeout_s * NS))
        self._last_ns: Optional[int] = None
        self._armed = False

    @property
    def enabled(self) -> bool:
        return self.timeout_ns > 0

    @property
    def armed(self) -> bool:
        return self._armed

    def arm(self, t_ns: int) -> None:
        """Start (or renew) the lease: flapping has been commanded at ``t_ns``."""
        self._armed = True
        self.feed(t_ns)

    def disarm(self) -> None:
        """No lease needed (wings stopping or stopped)."""
        self._armed = False

    def feed(self, t_ns: int) -> None:
        """A heartbeat at ``t_ns``."""
        self._last_ns = int(t_ns) if self._last_ns is None else max(self._last_ns, int(t_ns))

    def expired(self, t_ns: int) -> bool:
        """True when armed, enabled and the last heartbeat is older than the timeout."""
        if not (self.enabled and self._armed) or self._last_ns is None:
            return False
        return int(t_ns) - self._last_ns > self.timeout_ns

    def age_s(self, t_ns: int) -> float:
        """Seconds since the last heartbeat (nan if none yet)."""
        return math.nan if self._last_ns is None else (int(t_ns) - self._last_ns) / NS
