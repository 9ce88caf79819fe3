"""What the recorder records beyond the contract list: the rig's frames and ``extra_topics``.

- /tf_static: where tf2_msgs is importable it is subscribed like any latched topic. On the PyPI
  install (no tf2_msgs) nothing can subscribe to it, so the recorder derives it from each
  /robot_description it records (the URDF's fixed joints, flap_common.rig_model) and writes it
  with the contract typestore, re-recorded at the start of every segment like every latched topic.
- extra_topics: any topic of any installed message type ('/topic:pkg/msg/Name', or '/topic' when
  a publisher names the type at start), its definition taken from the installed package's .msg
  file (flap_bag.installed_types) and stored in the bag; the QoS follows the publishers'.
"""
from __future__ import annotations

from typing import Callable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flap_bag.installed_types import register_installed
from flap_bag.msgdefs import MessageTypeError
from flap_bag.tf_cdr import string_data, tf_message_cdr
from flap_common import rig_model
from flap_common import topics as T
from flap_common.ros.params import ParameterError

try:
    import tf2_msgs.msg  # noqa: F401  (only whether it is there)
    HAVE_TF2 = True
except ImportError:      # pragma: no cover - depends on the install
    HAVE_TF2 = False


def tf_static_from_description(node, bag, write_description: Callable[[bytes], None]):
    """A /robot_description callback that records it and, derived from it, /tf_static."""
    store = bag.typestore
    said = {'bad': False}

    def on_description(data: bytes) -> None:
        write_description(data)
        try:
            joints = rig_model.parse_joints(string_data(store, data))
            record = tf_message_cdr(store, rig_model.fixed_transforms(joints), bag.clock_ns())
        except (ValueError, KeyError) as exc:
            if not said['bad']:
                said['bad'] = True
                node.get_logger().error(f'{T.ROBOT_DESCRIPTION}: no /tf_static derived from it: {exc}')
            return
        bag.write(T.TF_STATIC, record)
    return on_description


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
