"""The hand-off between a loop that must never wait and a thread that publishes for it.

A dead or stalled subscriber can make a DDS ``publish`` block (shared-memory buffers still
held by a killed reader, a reliable writer's full history). So a loop that must keep time (the
DAQ's acquisition, a motor's control tick, the fan's lease) only ``put``s into a bounded
``BlockRing``, which never blocks; a ``RingDrainer`` thread ``get``s the items and hands them
to the (possibly blocking) sink. When the ring is full the OLDEST item is dropped and counted:
the stream resumes with fresh data and the loss is visible (``dropped_samples``).
Pure Python: no rclpy here (flap_common.ros.threaded_publisher wraps a ROS publisher in it).
"""
from __future__ import annotations

import threading
import time
from collections import deque
from typing import Callable, Generic, Optional, TypeVar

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
        self.taken_items = 0
        self._closed = False

    def put(self, item: T, n_samples: int = 1) -> int:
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
            self.taken_items += 1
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

    @property
    def held_items(self) -> int:
        with self._cond:
            return len(self._items)


class RingDrainer(Generic[T]):
    """A daemon thread that hands every item of a ``BlockRing`` to ``sink``, oldest first.

    ``sink`` may block as long as it likes: only this thread waits. An exception from ``sink``
    is counted (``errors``) and passed to ``on_error`` (not while stopping: the context may be
    shutting down under us); the item is not retried.
    """

    def __init__(self, ring: BlockRing[T], sink: Callable[[T], None], name: str,
                 on_error: Optional[Callable[[BaseException], None]] = None) -> None:
        self.ring = ring
        self._sink = sink
        self._on_error = on_error
        self._stop = threading.Event()
        self.delivered = 0
        self.errors = 0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def start(self) -> 'RingDrainer[T]':
        self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.is_set():
            item = self.ring.get(0.2)
            if item is None:
                continue
            try:
                self._sink(item)
                self.delivered += 1
            except Exception as exc:   # noqa: BLE001 - the thread must outlive a bad publish
                self.errors += 1
                if self._on_error is not None and not self._stop.is_set():
                    self._on_error(exc)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def drain(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for the ring to empty and the last item to be handed over;
        returns how many samples are still held."""
        deadline = time.monotonic() + timeout_s
        while ((self.ring.held_items or self.ring.taken_items > self.delivered + self.errors)
               and self.alive and time.monotonic() < deadline):
            time.sleep(0.01)
        return self.ring.held_samples

    def stop(self, join_s: float = 3.0) -> bool:
        """Stop the thread (what is still held is not handed over); True if it ended in time."""
        self._stop.set()
        self.ring.close()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=join_s)
        return not self._thread.is_alive()
