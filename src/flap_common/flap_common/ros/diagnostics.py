"""Publish hardware health on /diagnostics (diagnostic_msgs/DiagnosticArray)."""
from __future__ import annotations

from typing import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from flap_common.ros.threaded_publisher import ThreadedPublisher
from flap_common.topics import DIAGNOSTICS

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def _level(level) -> bytes:
    """DiagnosticStatus.level is a byte field: accept the OK/WARN/... constants (bytes) or ints."""
    return level if isinstance(level, bytes) else bytes([int(level)])


class DiagnosticsPublisher:
    """One /diagnostics publisher per node; ``publish`` sends one status per call.

    /diagnostics is global (one aggregator for the domain), so in a namespace the status
    name and hardware_id carry it ('rig1/daq_node: backend', 'rig1/sim'); at the root they
    are as before ('daq_node: backend', 'sim')."""

    def __init__(self, node, hardware_id: str) -> None:
        self._node = node
        prefix = node.get_namespace().strip('/')
        self._prefix = f'{prefix}/' if prefix else ''
        self._hardware_id = self._prefix + hardware_id
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        # from a thread of its own: a stalled /diagnostics reader never holds up the node's loop
        self._pub = ThreadedPublisher(node, self._pub, capacity=50)

    @property
    def hardware_id(self) -> str:
        return self._hardware_id

    @hardware_id.setter
    def hardware_id(self, hardware_id: str) -> None:
        """Known only once the device is read (a managed node's configure)."""
        self._hardware_id = self._prefix + hardware_id

    def publish(self, name: str, level: int, message: str, values: Mapping[str, object]) -> None:
        status = DiagnosticStatus(
            level=_level(level),
            name=f'{self._prefix}{self._node.get_name()}: {name}', message=message,
            hardware_id=self._hardware_id,
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
