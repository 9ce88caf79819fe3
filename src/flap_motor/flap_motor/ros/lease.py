"""Client side of the motor watchdog: keep /motor/heartbeat alive while you command flapping.

    lease = MotorLease(node)      # publishes std_msgs/Header every period_s (QoS STATE)
    ...                           # call /motor/set_wingbeat etc.
    lease.stop()                  # stop renewing (the motor stops within its watchdog timeout)

The period must be well below the motor's ``watchdog_timeout_s`` (default 2 s). Each
heartbeat names its holder in ``header.frame_id`` (``holder_id``): the motor and the fan follow
one holder at a time (flap_motor.lease_holder) and refuse the others' heartbeats.
"""
from __future__ import annotations

from std_msgs.msg import Header

from flap_common import topics
from flap_common.ros import qos
from flap_common.ros.lease_id import holder_id


class MotorLease:
    """Heartbeat publisher on an existing node (the node's executor must spin)."""

    def __init__(self, node, period_s: float = 0.25) -> None:
        if not period_s > 0:
            raise ValueError(f'heartbeat period must be > 0 s, got {period_s!r}')
        self._node = node
        self.holder_id = holder_id(node)
        self._pub = node.create_publisher(Header, topics.relative(topics.MOTOR_HEARTBEAT), qos.STATE)
        self._timer = node.create_timer(period_s, self.beat)
        self.beat()

    def beat(self) -> None:
        msg = Header(frame_id=self.holder_id)
        msg.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)

    def stop(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
