"""Counting the messages a node had to drop: undecodable, or unusable by its callback.

A stranger or a broken peer on the network can publish anything on a topic a node subscribes
to. A node must drop such a message, say so, and keep running: one bad /sweep/events message
must not stop a recorder in the middle of a night. ``InputGuard`` keeps the counts per topic
and the last reason; flap_common.ros.inbox wraps the subscriptions and reports them on
/diagnostics.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Optional

# what decoding bad bytes, or using a well-formed message with impossible content, raises;
# anything else (an OSError of a full disk, a RuntimeError of a shut-down context) is not an
# input problem and is left to the node
INPUT_ERRORS: tuple[type[BaseException], ...] = (ValueError, IndexError, KeyError, TypeError,
                                                 AttributeError, ArithmeticError, struct.error)

LOG_EVERY_S = 10.0


@dataclass
class TopicInput:
    """Drops on one topic."""
    undecodable: int = 0       # bytes that are not a message of the topic's type
    rejected: int = 0          # a message its callback could not use
    last_error: str = ''

    @property
    def dropped(self) -> int:
        return self.undecodable + self.rejected


@dataclass
class InputGuard:
    """Per-topic drop counts of one node; times are float seconds of any monotonic clock."""
    topics: dict[str, TopicInput] = field(default_factory=dict)
    _last_log: dict[str, float] = field(default_factory=dict)

    def dropped(self, topic: str, kind: str, error: BaseException, now_s: float) -> bool:
        """Count one dropped message (``kind``: 'undecodable' or 'rejected'); True when it
        should be logged (the first on a topic, then at most every LOG_EVERY_S)."""
        entry = self.topics.setdefault(topic, TopicInput())
        if kind == 'undecodable':
            entry.undecodable += 1
        else:
            entry.rejected += 1
        entry.last_error = f'{type(error).__name__}: {error}'[:200]
        last: Optional[float] = self._last_log.get(topic)
        if last is None or now_s - last >= LOG_EVERY_S:
            self._last_log[topic] = now_s
            return True
        return False

    @property
    def total(self) -> int:
        return sum(t.dropped for t in self.topics.values())

    def values(self) -> dict[str, str]:
        """Key-values for /diagnostics: the total and, per topic, the counts and last reason."""
        out = {'dropped_messages': str(self.total)}
        for name, t in sorted(self.topics.items()):
            out[f'{name} undecodable'] = str(t.undecodable)
            out[f'{name} rejected'] = str(t.rejected)
            out[f'{name} last error'] = t.last_error
        return out

    def summary(self) -> str:
        if not self.total:
            return 'every message received was usable'
        parts = ', '.join(f'{name}: {t.dropped}' for name, t in sorted(self.topics.items()) if t.dropped)
        return f'{self.total} message(s) dropped (undecodable or unusable): {parts}'
