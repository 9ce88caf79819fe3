"""What the recorder records beyond the contract list: the rig's frames and ``extra_topics``.

- /tf_static: where tf2_msgs is importable it is subscribed like any latched topic. On the PyPI
  install (no tf2_msgs) nothing can subscribe to it, so the recorder derives it from each
  /robot_description it records (the URDF's fixed joints, flap_common.rig_model) and writes it
  with the contract typestore, re-recorded at the start of every segment like every latched topic;
  /tf likewise from each /joint_states (the moving joints), so a bag replays the rig moving.
- extra_topics: any topic of any installed message type ('/topic:pkg/msg/Name', or '/topic' when
  a publisher names the type at start), its definition taken from the installed package's .msg
  file (flap_bag.installed_types) and stored in the bag; the QoS follows the publishers'.
"""
from __future__ import annotations

from typing import Callable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flap_bag.installed_types import register_installed
from flap_bag.msgdefs import MessageTypeError
from flap_bag.tf_cdr import joint_state_positions, string_data, tf_message_cdr
from flap_common import rig_model
from flap_common import topics as T
from flap_common.ros.params import ParameterError

try:
    import tf2_msgs.msg  # noqa: F401  (only whether it is there)
    HAVE_TF2 = True
except ImportError:      # pragma: no cover - depends on the install
    HAVE_TF2 = False


class DerivedFrames:
    """Without tf2_msgs: /tf_static from each /robot_description (its fixed joints) and /tf from
    each /joint_states (its moving joints, at the joint state's stamp), written beside them."""

    def __init__(self, node, bag) -> None:
        self._node, self._bag, self._store = node, bag, bag.typestore
        self._joints: list = []
        self._said_bad = False

    def description(self, write: Callable[[bytes], None]) -> Callable[[bytes], None]:
        def on_description(data: bytes) -> None:
            write(data)
            try:
                joints = rig_model.parse_joints(string_data(self._store, data))
                record = tf_message_cdr(self._store, rig_model.fixed_transforms(joints), self._bag.clock_ns())
            except (ValueError, KeyError) as exc:
                if not self._said_bad:
                    self._said_bad = True
                    self._node.get_logger().error(f'{T.ROBOT_DESCRIPTION}: no /tf_static derived from it: {exc}')
                return
            self._joints = joints
            self._bag.write(T.TF_STATIC, record)
        return on_description

    def joint_states(self, write: Callable[[bytes], None], record_tf: bool) -> Callable[[bytes], None]:
        def on_joint_states(data: bytes) -> None:
            write(data)     # checked there first: a bad message raises before anything is derived
            if not (record_tf and self._joints):
                return
            stamp, positions = joint_state_positions(self._store, data)
            transforms = rig_model.joint_transforms(self._joints, positions)
            if transforms:
                self._bag.write(T.TF, tf_message_cdr(self._store, transforms, stamp))
        return on_joint_states


def _offered_qos(node, name: str) -> QoSProfile:
    """A reader QoS that matches every current publisher of ``name`` (reliable volatile if none)."""
    infos = node.get_publishers_info_by_topic(T.relative(name))
    best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                  for i in infos)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000 if best_effort else 100,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def resolve_extra(node, entries, parse) -> list[tuple[str, str]]:
    """``extra_topics`` as (topic, type), types from the entries or the graph's publishers."""
    graph = {}
    for name, types in node.get_topic_names_and_types():
        if types:
            graph[T.contract_name(name, node.get_namespace())] = types[0]
    try:
        return parse(entries, graph)
    except ValueError as exc:
        raise ParameterError(f'recorder_node: parameter extra_topics: {exc}') from exc


def register_extra(node, bag, extras: list[tuple[str, str]]) -> None:
    """Put each extra topic's type (and what it uses) into the bag's typestore and the bag."""
    for name, msgtype in extras:
        try:
            register_installed(bag.typestore, msgtype)
        except MessageTypeError as exc:
            raise ParameterError(f'recorder_node: extra_topics {name}: {exc}') from exc
        bag.register(name, msgtype)


def subscribe_extra(node, inbox, extras, callback_for, import_msg) -> list:
    """Raw subscriptions of the extra topics, each with a QoS its publishers match."""
    subs = []
    for name, msgtype in extras:
        try:
            msg_class = import_msg(msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            raise ParameterError(f'recorder_node: extra_topics {name}: type {msgtype} is not '
                                 f'importable here ({exc}): install its package or source its setup') from exc
        profile = _offered_qos(node, name)
        subs.append(inbox.subscribe(msg_class, T.relative(name), callback_for(name, msgtype), profile,
                                    raw=True))
        node.get_logger().info(f'extra topic {name} ({msgtype}), '
                               f'{"best effort" if profile.reliability == ReliabilityPolicy.BEST_EFFORT else "reliable"}')
    return subs
