"""What the recorder records: topic -> (message type, QoS kind), from the architecture's table."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from flap_common import topics as T

SENSOR, STATE, EVENTS, LATCHED, DIAGNOSTICS = 'sensor', 'state', 'events', 'latched', 'diagnostics'


@dataclass(frozen=True)
class RecordedTopic:
    name: str
    msgtype: str        # rosbags / ROS 2 name, e.g. 'geometry_msgs/msg/WrenchStamped'
    qos_kind: str       # one of SENSOR, STATE, EVENTS, LATCHED, DIAGNOSTICS

    @property
    def latched(self) -> bool:
        return self.qos_kind == LATCHED


KNOWN_TOPICS: dict[str, RecordedTopic] = {t.name: t for t in (
    RecordedTopic(T.FT_WRENCH, 'geometry_msgs/msg/WrenchStamped', SENSOR),
    RecordedTopic(T.MOTOR_WINGBEAT, 'flap_msgs/msg/Wingbeat', EVENTS),
    RecordedTopic(T.TUNNEL_STATE, 'flap_msgs/msg/TunnelState', STATE),
    RecordedTopic(T.SWEEP_EVENTS, 'flap_msgs/msg/TrialEvent', EVENTS),
    RecordedTopic(T.SWEEP_DRIFT_OFFSETS, 'flap_msgs/msg/DriftOffsets', EVENTS),
    RecordedTopic(T.RIG_DESCRIPTION, 'flap_msgs/msg/RigDescription', LATCHED),
    RecordedTopic(T.FT_TARE_OFFSETS, 'geometry_msgs/msg/WrenchStamped', LATCHED),
    RecordedTopic(T.FT_STATUS, 'flap_msgs/msg/DaqStatus', STATE),
    RecordedTopic(T.MOTOR_STATE, 'flap_msgs/msg/WingState', STATE),
    RecordedTopic(T.SWEEP_STATUS, 'flap_msgs/msg/SweepStatus', LATCHED),
    RecordedTopic(T.ANALYSIS_TRIAL_RESULT, 'flap_msgs/msg/TrialResult', EVENTS),
    RecordedTopic(T.ANALYSIS_STABILITY, 'flap_msgs/msg/StabilitySlope', EVENTS),
    RecordedTopic(T.DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', DIAGNOSTICS),
    # the DAQ's trigger / pitot volts on the F/T sample clock (issue 21: the analysis places the
    # window from the trigger's edges); only published when such an input is configured
    RecordedTopic(T.FT_ANALOG, 'flap_msgs/msg/AnalogBlock', SENSOR),
    # not recorded by default (it duplicates /ft/wrench); add it through the `topics` parameter
    RecordedTopic(T.FT_BLOCK, 'flap_msgs/msg/WrenchBlock', SENSOR),
)}

DEFAULT_TOPICS: tuple[str, ...] = tuple(n for n in KNOWN_TOPICS if n != T.FT_BLOCK)


def resolve(names: Iterable[str]) -> list[RecordedTopic]:
    """Look topic names up in KNOWN_TOPICS; unknown names raise ValueError listing the known ones."""
    names = list(names)
    unknown = [n for n in names if n not in KNOWN_TOPICS]
    if unknown:
        raise ValueError(f'cannot record {unknown}: the recorder knows only {sorted(KNOWN_TOPICS)}')
    if len(set(names)) != len(names):
        raise ValueError(f'topics listed twice in {names}')
    if not names:
        raise ValueError('no topics to record: give at least one')
    return [KNOWN_TOPICS[n] for n in names]
