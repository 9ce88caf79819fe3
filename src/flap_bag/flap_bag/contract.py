"""Message type of every contract topic a bag holds (DESIGN.md, interface contract)."""
from __future__ import annotations

from flap_common import topics

WRENCH_T = 'geometry_msgs/msg/WrenchStamped'
WINGBEAT_T = 'flap_msgs/msg/Wingbeat'
TUNNEL_T = 'flap_msgs/msg/TunnelState'
EVENT_T = 'flap_msgs/msg/TrialEvent'
RIG_T = 'flap_msgs/msg/RigDescription'
ANALOG_T = 'flap_msgs/msg/AnalogBlock'

CONTRACT_TYPES: dict[str, str] = {
    topics.FT_WRENCH: WRENCH_T, topics.MOTOR_WINGBEAT: WINGBEAT_T,
    topics.TUNNEL_STATE: TUNNEL_T, topics.SWEEP_EVENTS: EVENT_T,
    topics.RIG_DESCRIPTION: RIG_T, topics.FT_ANALOG: ANALOG_T}
