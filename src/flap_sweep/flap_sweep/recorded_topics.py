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
    # the live stopping rule's answer (issue 27): the running mean and SE a window stopped at
    RecordedTopic(T.ANALYSIS_WINDOW_STOP, 'flap_msgs/msg/WindowStop', EVENTS),
    RecordedTopic(T.DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', DIAGNOSTICS),
    # the DAQ's trigger / pitot volts on the F/T sample clock (issue 21: the analysis places the
    # window from the trigger's edges); only published when such an input is configured
    RecordedTopic(T.FT_ANALOG, 'flap_msgs/msg/AnalogBlock', SENSOR),
    # not recorded by default (it duplicates /ft/wrench); add it through the `topics` parameter
    RecordedTopic(T.FT_BLOCK, 'flap_msgs/msg/WrenchBlock', SENSOR),
    # the rig model (flap_common.rig_model): the bag shows the rig in Foxglove / RViz
    RecordedTopic(T.ROBOT_DESCRIPTION, 'std_msgs/msg/String', LATCHED),
    RecordedTopic(T.TF_STATIC, 'tf2_msgs/msg/TFMessage', LATCHED),
    RecordedTopic(T.JOINT_STATES, 'sensor_msgs/msg/JointState', STATE),
    RecordedTopic(T.TF, 'tf2_msgs/msg/TFMessage', STATE),
)}

DEFAULT_TOPICS: tuple[str, ...] = tuple(n for n in KNOWN_TOPICS if n != T.FT_BLOCK)
# recorded whatever `topics` says: a bag without the frames cannot show (or rotate) anything
ALWAYS: tuple[str, ...] = (T.ROBOT_DESCRIPTION, T.TF_STATIC)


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
    return [KNOWN_TOPICS[n] for n in names] + [KNOWN_TOPICS[n] for n in ALWAYS if n not in names]


def parse_extra(entries: Iterable[str], known_types: dict[str, str]) -> list[tuple[str, str]]:
    """``extra_topics`` entries -> (topic, type): 'TOPIC:pkg/msg/Name', or 'TOPIC' alone when
    the graph names its type (``known_types``: topic -> type of its publishers)."""
    out: list[tuple[str, str]] = []
    for entry in entries:
        name, _, msgtype = str(entry).strip().partition(':')
        name, msgtype = name.strip(), msgtype.strip()
        if not name.startswith('/') or len(name) < 2:
            raise ValueError(f'extra_topics entry {entry!r}: give an absolute topic name, '
                             "'/topic' or '/topic:pkg/msg/Name'")
        if name in KNOWN_TOPICS:
            raise ValueError(f'extra_topics entry {entry!r}: {name} is a contract topic; list it '
                             'in topics instead')
        if not msgtype:
            msgtype = known_types.get(name, '')
            if not msgtype:
                raise ValueError(f'extra_topics entry {entry!r}: nothing publishes {name} yet, so its '
                                 f"type is unknown: give it as '{name}:pkg/msg/Name'")
        if msgtype.count('/') == 1:      # pkg/Name, as ros2 topic info prints it
            msgtype = msgtype.replace('/', '/msg/')
        if any(n == name for n, _ in out):
            raise ValueError(f'extra_topics: {name} listed twice')
        out.append((name, msgtype))
    return out
