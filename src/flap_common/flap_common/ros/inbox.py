"""Subscriptions whose callbacks survive an undecodable or unusable message.

    self.inbox = Inbox(self)
    self.inbox.subscribe(TrialEvent, topics.relative(topics.SWEEP_EVENTS), self._on_event, qos.EVENTS)
    self.inbox.subscribe(WrenchStamped, name, self._on_cdr, qos.SENSOR, raw=True)   # bytes in

A typed subscription receives the CDR bytes and decodes them here (rclpy's own take drops an
undecodable message without a word), so each one is counted. A callback that raises one of
flap_common.input_guard.INPUT_ERRORS on a message drops that message only. Both are counted
per topic, logged (the first one, then at most every 10 s) and reported on /diagnostics as
'<node>: input' (WARN once anything was dropped, every 2 s). Other exceptions propagate.
"""
from __future__ import annotations

import time
import traceback
from typing import Callable

from rclpy.serialization import deserialize_message

from flap_common import topics
from flap_common.input_guard import INPUT_ERRORS, InputGuard
from flap_common.ros.diagnostics import OK, WARN, DiagnosticsPublisher

REPORT_PERIOD_S = 2.0


class Inbox:
    """The guarded subscriptions of one node and their drop counts."""

    def __init__(self, node, report_period_s: float = REPORT_PERIOD_S) -> None:
        self._node = node
        self.guard = InputGuard()
        self._diag = DiagnosticsPublisher(node, hardware_id='input')
        self._timer = node.create_timer(report_period_s, self.report)

    def subscribe(self, msg_type, topic: str, callback: Callable, qos, raw: bool = False, **kwargs):
        """A subscription whose ``callback`` gets a decoded message (``raw``: the CDR bytes)."""
        name = self._node.resolve_topic_name(topic)

        def on_bytes(data: bytes) -> None:
            if raw:
                message = data
            else:
                try:
                    message = deserialize_message(data, msg_type)
                except Exception as exc:   # rclpy raises RMWError (a RuntimeError) on bad CDR
                    self.drop(name, 'undecodable', exc)
                    return
            try:
                callback(message)
            except INPUT_ERRORS as exc:
                self.drop(name, 'undecodable' if raw else 'rejected', exc)
        # relative() leaves a relative name (and /diagnostics) as it is: callers pass relative names
        return self._node.create_subscription(msg_type, topics.relative(topic), on_bytes, qos, raw=True, **kwargs)

    def drop(self, topic: str, kind: str, error: BaseException) -> None:
        """Count one dropped message (also for a node's own checks of what it received)."""
        first = topic not in self.guard.topics
        if self.guard.dropped(topic, kind, error, time.monotonic()):
            entry = self.guard.topics[topic]
            detail = ('\n' + ''.join(traceback.format_exception(error))) if first and kind == 'rejected' else ''
            self._node.get_logger().error(
                f'{topic}: dropped {"an" if kind[0] in "aeiou" else "a"} {kind} message ({entry.last_error}); {entry.dropped} so far '
                f'on this topic. A broken or foreign publisher? ros2 topic info -v {topic}{detail}')
        if first:
            self.report()

    def report(self) -> None:
        total = self.guard.total
        self._diag.publish('input', WARN if total else OK, self.guard.summary(), self.guard.values())
