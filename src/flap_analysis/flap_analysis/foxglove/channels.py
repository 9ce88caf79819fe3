"""Which graph topics the Foxglove view serves, with their types and QoS kinds."""
from __future__ import annotations

from dataclasses import dataclass

from flap_common import topics as T

SENSOR, STATE, EVENTS, LATCHED = 'sensor', 'state', 'events', 'latched'

PREVIEW_TOPIC = '/ft/wrench_preview'
WRENCH_TYPE = 'geometry_msgs/msg/WrenchStamped'
BLOCK_TYPE = 'flap_msgs/msg/WrenchBlock'
TF_TYPE = 'tf2_msgs/msg/TFMessage'


@dataclass(frozen=True)
class ChannelSpec:
    """One served topic: its name, ROS 2 type (``pkg/msg/Name``) and QoS kind."""
    topic: str
    msgtype: str
    qos_kind: str

    @property
    def latched(self) -> bool:
        return self.qos_kind == LATCHED


# Every contract topic except /ft/wrench (opt-in, see served_channels), forwarded at its own rate.
FORWARDED: tuple[ChannelSpec, ...] = (
    ChannelSpec(T.FT_BLOCK, BLOCK_TYPE, SENSOR),
    ChannelSpec(T.FT_STATUS, 'flap_msgs/msg/DaqStatus', STATE),
    ChannelSpec(T.FT_TARE_OFFSETS, WRENCH_TYPE, LATCHED),
    ChannelSpec(T.MOTOR_WINGBEAT, 'flap_msgs/msg/Wingbeat', EVENTS),
    ChannelSpec(T.MOTOR_STATE, 'flap_msgs/msg/WingState', STATE),
    ChannelSpec(T.TUNNEL_STATE, 'flap_msgs/msg/TunnelState', STATE),
    ChannelSpec(T.SWEEP_EVENTS, 'flap_msgs/msg/TrialEvent', EVENTS),
    ChannelSpec(T.SWEEP_STATUS, 'flap_msgs/msg/SweepStatus', LATCHED),
    ChannelSpec(T.RIG_DESCRIPTION, 'flap_msgs/msg/RigDescription', LATCHED),
    ChannelSpec(T.ANALYSIS_TRIAL_RESULT, 'flap_msgs/msg/TrialResult', EVENTS),
    ChannelSpec(T.ANALYSIS_STABILITY, 'flap_msgs/msg/StabilitySlope', EVENTS),
    ChannelSpec(T.DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', STATE),
    # the rig model for the 3D panel (flap_common.rig_model); without tf2_msgs (PyPI) foxglove_node
    # derives /tf_static and /tf from these two itself (flap_analysis.foxglove.rig_frames)
    ChannelSpec(T.ROBOT_DESCRIPTION, 'std_msgs/msg/String', LATCHED),
    ChannelSpec(T.JOINT_STATES, 'sensor_msgs/msg/JointState', STATE),
    ChannelSpec(T.TF_STATIC, TF_TYPE, LATCHED),
    ChannelSpec(T.TF, TF_TYPE, STATE),
)
DERIVED_TF = (T.TF_STATIC, T.TF)

FULL_RATE = ChannelSpec(T.FT_WRENCH, WRENCH_TYPE, SENSOR)
PREVIEW = ChannelSpec(PREVIEW_TOPIC, WRENCH_TYPE, SENSOR)


def served_channels(full_rate_wrench: bool) -> list[ChannelSpec]:
    """Forwarded topics (plus /ft/wrench when ``full_rate_wrench``); the preview is separate."""
    return [*FORWARDED, *((FULL_RATE,) if full_rate_wrench else ())]
