"""monitor_node: the ROS side of flap-monitor (subscriptions -> MonitorState dicts)."""
from __future__ import annotations

import time
from typing import Any

from flap_msgs.msg import DaqStatus, RigDescription, StabilitySlope, StabilityTable, SweepStatus, TrialResult
from rclpy.node import Node

from flap_common import topics
from flap_common.ros import qos

from flap_analysis.monitor_state import MonitorState


def to_dict(msg: Any) -> Any:
    """A ROS message as plain Python (nested messages -> dicts, arrays -> lists)."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {name: to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == 'ndarray' or type(msg).__name__ == 'array':
        return [to_dict(v) for v in msg]
    return msg


class MonitorNode(Node):
    def __init__(self, state: MonitorState, name: str = 'flap_monitor') -> None:
        super().__init__(name)
        self.state = state
        subs = [(SweepStatus, topics.SWEEP_STATUS, state.on_sweep_status, qos.LATCHED),
                (DaqStatus, topics.FT_STATUS, state.on_daq_status, qos.STATE),
                (TrialResult, topics.ANALYSIS_TRIAL_RESULT, state.on_trial_result, qos.EVENTS),
                (StabilitySlope, topics.ANALYSIS_STABILITY, state.on_stability, qos.EVENTS),
                (StabilityTable, topics.ANALYSIS_STABILITY_TABLE, state.on_stability_table, qos.LATCHED),
                (RigDescription, topics.RIG_DESCRIPTION, state.on_rig, qos.LATCHED)]
        for cls, topic, handler, profile in subs:
            self.create_subscription(cls, topics.relative(topic), lambda m, h=handler: h(to_dict(m), time.time()), profile)


def spin_for(executor, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))
