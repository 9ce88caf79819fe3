"""The hand-off between the acquisition thread and the publishing thread.

Acquisition must never wait for a reader: a dead or stalled subscriber can make a DDS
``publish`` block (shared-memory buffers still held by a killed reader, a reliable writer's
full history). So acquisition only ``put``s blocks into this bounded ring, which never
blocks; a separate publishing thread ``get``s them and may block as long as DDS likes. When
the ring is full the OLDEST block is dropped and its samples counted: the live stream resumes
with fresh data and the loss is on ``DaqStatus.samples_publish_dropped``.
"""
from __future__ import annotations

import threading
from collections import deque
from typing import Generic, Optional, TypeVar

T = TypeVar('T')


class BlockRing(Generic[T]):
    """A bounded FIFO of (item, n_samples) sized in samples; ``put`` never blocks."""

    def __init__(self, capacity_samples: int) -> None:
        if capacity_samples < 1:
            raise ValueError('ring capacity must be at least one sample')
        self.capacity = int(capacity_samples)
        self._items: deque[tuple[T, int]] = deque()
        self._held = 0
        self._cond = threading.Condition()
        self.dropped_samples = 0
        self.dropped_items = 0
        self.high_water = 0
        self._closed = False

    def put(self, item: T, n_samples: int) -> int:
        """Append; drop the oldest items while over capacity. Returns samples dropped now."""
        dropped = 0
        with self._cond:
            self._items.append((item, n_samples))
            self._held += n_samples
            while self._held > self.capacity and len(self._items) > 1:
                _, n = self._items.popleft()
                self._held -= n
                dropped += n
                self.dropped_items += 1
            self.dropped_samples += dropped
            self.high_water = max(self.high_water, self._held)
            self._cond.notify()
        return dropped

    def get(self, timeout_s: float) -> Optional[T]:
        """The oldest item, waiting up to ``timeout_s``; None on timeout or after ``close``."""
        with self._cond:
            if not self._items and not self._closed:
                self._cond.wait(timeout_s)
            if not self._items:
                return None
            item, n = self._items.popleft()
            self._held -= n
            return item

    def close(self) -> None:
        """Wake every waiter; ``get`` returns what is left, then None."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def held_samples(self) -> int:
        with self._cond:
            return self._held
