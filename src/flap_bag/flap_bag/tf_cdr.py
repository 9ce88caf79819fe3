"""tf2_msgs/TFMessage as CDR bytes without tf2_msgs: serialized with the contract typestore
(rosbags' Jazzy store carries TFMessage's definition), for the PyPI install where tf2_msgs is
not packaged. The recorder writes /tf_static (from /robot_description) into every bag with it;
foxglove_node serves /tf_static and /tf with it."""
from __future__ import annotations

from typing import Iterable

from flap_common.rig_model import FrameTransform
from flap_common.timeutil import NS

TF_T = 'tf2_msgs/msg/TFMessage'
ROBOT_DESCRIPTION_T = 'std_msgs/msg/String'
JOINT_STATE_T = 'sensor_msgs/msg/JointState'


def tf_message_cdr(store, transforms: Iterable[FrameTransform], stamp_ns: int) -> bytes:
    """The CDR of a TFMessage holding ``transforms``, all stamped ``stamp_ns``."""
    t = store.types
    Time, Header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
    V3, Q = t['geometry_msgs/msg/Vector3'], t['geometry_msgs/msg/Quaternion']
    Tr, TS = t['geometry_msgs/msg/Transform'], t['geometry_msgs/msg/TransformStamped']
    stamp = Time(sec=int(stamp_ns // NS), nanosec=int(stamp_ns % NS))
    msgs = [TS(header=Header(stamp=stamp, frame_id=f.parent), child_frame_id=f.child,
               transform=Tr(translation=V3(*(float(v) for v in f.translation)),
                            rotation=Q(*(float(v) for v in f.rotation))))
            for f in transforms]
    return bytes(store.serialize_cdr(t[TF_T](transforms=msgs), TF_T))


def string_data(store, cdr: bytes) -> str:
    """The text of a std_msgs/String's CDR."""
    return store.deserialize_cdr(bytes(cdr), ROBOT_DESCRIPTION_T).data


def joint_state_positions(store, cdr: bytes) -> tuple[int, dict[str, float]]:
    """(stamp [ns], {joint: position}) of a sensor_msgs/JointState's CDR."""
    msg = store.deserialize_cdr(bytes(cdr), JOINT_STATE_T)
    stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
    return stamp, {n: float(p) for n, p in zip(msg.name, msg.position)}
