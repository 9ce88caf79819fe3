"""A minimal stderr progress bar (only drawn when enabled: on a tty or when asked)."""
from __future__ import annotations

import sys
import time
from typing import Optional, TextIO


class Progress:
    """``update(done)`` redraws at most every ``interval_s``; ``close()`` ends the line."""

    def __init__(self, total: int, label: str = '', enabled: Optional[bool] = None,
                 stream: Optional[TextIO] = None, interval_s: float = 0.2) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total = max(int(total), 1)
        self.label = label
        self.interval_s = interval_s
        self._last = 0.0
        self._t0 = time.monotonic()
        self.done = 0

    def update(self, done: int, force: bool = False) -> None:
        self.done = done
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < self.interval_s:
            return
        self._last = now
        frac = min(done / self.total, 1.0)
        bar = '#' * int(30 * frac)
        rate = done / max(now - self._t0, 1e-9)
        self.stream.write(f'\r{self.label} [{bar:<30}] {100 * frac:5.1f}% {done}/{self.total} msgs '
                          f'{rate / 1e3:.0f}k msg/s')
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.update(self.done, force=True)
            self.stream.write('\n')
            self.stream.flush()
