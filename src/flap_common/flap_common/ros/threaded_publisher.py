"""A ROS publisher whose ``publish`` never blocks the caller (flap_common.ring).

A killed or stalled reliable reader can make a DDS ``publish`` wait (shared-memory buffers
held for a dead reader, a full reliable history). A safety loop (the motor's control tick,
the fan's lease, the sweep's heartbeat and state machine) must never wait for a reader, so it
publishes through this: the message goes into a bounded ring and a thread of its own does the
real ``publish``. For state (only the newest matters) a small ring drops the oldest; for
must-arrive events a large one keeps them all unless the reader is gone for very long, and a
drop is logged as an error and counted (``dropped``).
"""
from __future__ import annotations

from flap_common.ring import BlockRing, RingDrainer


class ThreadedPublisher:
    """A publisher of ``node`` (from ``node.create_publisher``), published from its own thread:
    ``pub = ThreadedPublisher(node, node.create_publisher(...), capacity=...)``."""

    def __init__(self, node, publisher, capacity: int) -> None:
        self._node = node
        self.publisher = publisher
        self.topic: str = publisher.topic_name
        self.ring: BlockRing = BlockRing(capacity)
        self._reported = 0
        name = 'pub' + self.topic.replace('/', '-')
        self.drainer = RingDrainer(self.ring, self.publisher.publish, name[:15], self._on_error).start()

    def publish(self, msg) -> None:
        """Queue ``msg``; never blocks. The oldest queued message is dropped if the ring is full."""
        if self.ring.put(msg, 1):
            self._report_drops()

    def get_subscription_count(self) -> int:
        """Matched subscriptions of the wrapped publisher (as ``Publisher.get_subscription_count``)."""
        return self.publisher.get_subscription_count()

    @property
    def dropped(self) -> int:
        """Messages dropped because the publishing thread could not keep up (a stalled reader)."""
        return self.ring.dropped_samples

    def _report_drops(self) -> None:
        if self.ring.dropped_samples >= 2 * max(self._reported, 1) or self._reported == 0:
            self._reported = self.ring.dropped_samples
            self._node.get_logger().error(
                f'{self.topic}: {self.ring.dropped_samples} messages dropped so far: a reader is '
                'stalling the publisher (its queue is full)')

    def _on_error(self, exc: BaseException) -> None:
        try:
            if self._node.context.ok():     # not the context shutting down under us
                self._node.get_logger().error(f'{self.topic}: publish failed: {exc!r}')
        except Exception:                   # noqa: BLE001 - the node may be destroyed already
            pass

    def close(self, drain_s: float = 1.0) -> int:
        """Publish what is queued (up to ``drain_s``), stop the thread; returns messages left."""
        left = self.drainer.drain(drain_s)
        self.drainer.stop()
        return left
