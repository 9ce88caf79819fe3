"""The actuator side of the lease: /motor/heartbeat through a LeaseHolder, on /diagnostics.

    self.lease_guard = LeaseGuard(self, self.inbox, self.ctl.heartbeat, self._now_ns, timeout_s)

Only the holder's heartbeats reach ``renew(now_ns)``. A '<node>: lease' status (every second)
names the holder, the refused heartbeats and, WARN, every publisher on /motor/heartbeat when
there is more than one (ros2 topic info -v /motor/heartbeat shows them too).
"""
from __future__ import annotations

import time
from typing import Callable

from std_msgs.msg import Header

from flap_common import topics
from flap_common.ros import qos
from flap_common.ros.diagnostics import OK, WARN, DiagnosticsPublisher
from flap_common.timeutil import stamp_to_ns
from flap_motor.lease_holder import LeaseHolder

LOG_EVERY_S = 10.0


class LeaseGuard:
    def __init__(self, node, inbox, renew: Callable[[int], None], now_ns: Callable[[], int],
                 timeout_s: float) -> None:
        self._node, self._renew, self._now_ns = node, renew, now_ns
        # a disabled watchdog (0) still has one holder at a time: free after 2 s of silence
        self.holder = LeaseHolder(timeout_ns=int(round((timeout_s if timeout_s > 0 else 2.0) * 1e9)))
        inbox.subscribe(Header, topics.relative(topics.MOTOR_HEARTBEAT), self._on_heartbeat, qos.STATE)
        self._diag = DiagnosticsPublisher(node, hardware_id='lease')
        self._last_log = -LOG_EVERY_S
        node.create_timer(1.0, self.report)

    def _on_heartbeat(self, msg: Header) -> None:
        now = self._now_ns()
        renews, what = self.holder.offer(msg.frame_id, stamp_to_ns(msg.stamp), now)
        if renews:
            self._renew(now)
        elif what.startswith('lease taken'):
            self._node.get_logger().info(what)
        elif what and time.monotonic() - self._last_log >= LOG_EVERY_S:
            self._last_log = time.monotonic()
            self._node.get_logger().warn(f'{what}; {self.holder.refused} refused so far')
            self.report()

    def report(self) -> None:
        h = self.holder
        infos = self._node.get_publishers_info_by_topic(topics.relative(topics.MOTOR_HEARTBEAT))
        publishers = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos)
        level, text = OK, (f'held by {h.holder}' if not h.free(self._now_ns()) else 'free')
        if len(publishers) > 1:
            level, text = WARN, (f'{len(publishers)} publishers on {topics.MOTOR_HEARTBEAT}: '
                                 f'{", ".join(publishers)}; {text}')
        if h.refused:
            level, text = WARN, f'{text}; {h.refused} heartbeat(s) refused ({h.last_refusal})'
        self._diag.publish('lease', level, text, {
            'holder': h.holder, 'free': h.free(self._now_ns()), 'refused': h.refused,
            'refused_from': ', '.join(f'{k}: {v}' for k, v in sorted(h.refused_from.items())),
            'publishers': ', '.join(publishers)})
