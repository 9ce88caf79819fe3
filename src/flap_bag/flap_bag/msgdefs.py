"""Typestore for contract bags: ROS 2 Jazzy types plus the flap_msgs definitions.

flap_msgs definitions come, in order of preference, from the bag's own stored definitions
(rosbag2/mcap keep the full concatenated ``.msg`` text per connection), else from the package's
``.msg`` files: ``$FLAP_MSGS_DIR`` (when set, the only place looked at), ``src/flap_msgs/msg`` next to this source tree, or an
installed ``share/flap_msgs/msg`` on ``$AMENT_PREFIX_PATH``. No rclpy, no built workspace needed.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Optional

from rosbags.interfaces import MessageDefinitionFormat
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

FLAP_PACKAGE = 'flap_msgs'


class MessageTypeError(ValueError):
    """A message type cannot be resolved or a definition cannot be parsed."""


def find_msg_dir() -> Optional[Path]:
    """Directory holding flap_msgs' ``.msg`` files, or None when none is found."""
    if os.environ.get('FLAP_MSGS_DIR'):      # explicit: only there
        cand = Path(os.environ['FLAP_MSGS_DIR'])
        return cand if cand.is_dir() and any(cand.glob('*.msg')) else None
    candidates: list[Path] = []
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidates.append(parent / 'src' / FLAP_PACKAGE / 'msg')
        candidates.append(parent / FLAP_PACKAGE / 'msg')
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / FLAP_PACKAGE / 'msg')
    for cand in candidates:
        if cand.is_dir() and any(cand.glob('*.msg')):
            return cand
    return None


def package_types(msg_dir: Optional[Path] = None) -> dict:
    """Parse every ``flap_msgs/msg/*.msg`` file into a rosbags typesdict."""
    msg_dir = msg_dir or find_msg_dir()
    if msg_dir is None:
        return {}
    types: dict = {}
    for path in sorted(Path(msg_dir).glob('*.msg')):
        name = f'{FLAP_PACKAGE}/msg/{path.stem}'
        try:
            types.update(get_types_from_msg(path.read_text(encoding='utf-8'), name))
        except Exception as exc:  # rosbags raises its own parse errors
            raise MessageTypeError(f'{path}: cannot parse the message definition: {exc}') from exc
    return types


def connection_types(connection) -> dict:
    """Types carried by one rosbags Connection's stored definition ({} when it has none)."""
    msgdef = connection.msgdef
    if msgdef.format == MessageDefinitionFormat.NONE or not msgdef.data:
        return {}
    try:
        if msgdef.format == MessageDefinitionFormat.MSG:
            return get_types_from_msg(msgdef.data, connection.msgtype)
        sep = '=' * 80 + '\n'
        types: dict = {}
        if msgdef.data.startswith(f'{sep}IDL: '):
            for part in msgdef.data.split(sep)[1:]:
                _, idl = part.split('\n', 1)
                types.update(get_types_from_idl(idl))
        else:
            types.update(get_types_from_idl(msgdef.data))
        return types
    except Exception as exc:
        raise MessageTypeError(
            f'topic {connection.topic}: the bag\'s stored definition of {connection.msgtype} '
            f'cannot be parsed: {exc}') from exc


def build_typestore(connections: Iterable = (), msg_dir: Optional[Path] = None
                    ) -> tuple[Typestore, dict[str, str]]:
    """Jazzy typestore + flap_msgs (bag definitions first, then the package's .msg files).

    Returns the typestore and, per added type name, where its definition came from
    ('bag' or the .msg directory). Standard Jazzy types always keep Jazzy's definition.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    added: dict = {}
    origin: dict[str, str] = {}
    for conn in connections:
        for name, spec in connection_types(conn).items():
            if name not in store.fielddefs and name not in added:
                added[name] = spec
                origin[name] = 'bag'
    pkg_dir = msg_dir or find_msg_dir()
    for name, spec in package_types(pkg_dir).items():
        if name not in store.fielddefs and name not in added:
            added[name] = spec
            origin[name] = str(pkg_dir)
    if added:
        store.register(added)
    return store, origin


def has_type(store: Typestore, msgtype: str) -> bool:
    return msgtype in store.fielddefs
