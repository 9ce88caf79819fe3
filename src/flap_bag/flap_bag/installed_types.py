"""Message types of any installed ROS 2 interface package, for topics outside the contract.

The definition is the package's own ``share/<pkg>/msg/<Name>.msg`` (found on
``$AMENT_PREFIX_PATH`` and under the Python prefix, where the PyPI wheels install it), with the
types it uses, so a bag stores the full definition and ``ros2 bag`` / rosbags read it back.
"""
from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Iterable, Optional

from rosbags.typesys import get_types_from_msg

from flap_bag.msgdefs import MessageTypeError

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
_TYPE_RE = re.compile(r'^([A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*)?)')


def share_dirs() -> list[Path]:
    """Where installed interface packages keep their ``share/<pkg>`` folders."""
    out: list[Path] = []
    for prefix in [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), sys.prefix]:
        if prefix and (Path(prefix) / 'share').is_dir() and Path(prefix) / 'share' not in out:
            out.append(Path(prefix) / 'share')
    return out


def msg_file(msgtype: str, dirs: Optional[Iterable[Path]] = None) -> Path:
    """The ``.msg`` file of ``pkg/msg/Name`` (MessageTypeError saying where it looked)."""
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise MessageTypeError(f'{msgtype!r} is not a message type: give it as pkg/msg/Name, '
                               'e.g. sensor_msgs/msg/Temperature')
    looked = list(dirs) if dirs is not None else share_dirs()
    for share in looked:
        path = share / parts[0] / 'msg' / f'{parts[2]}.msg'
        if path.is_file():
            return path
    raise MessageTypeError(f'no definition of {msgtype}: {parts[0]}/msg/{parts[2]}.msg is not in '
                           f'{[str(d) for d in looked]}; install the package (or source its setup)')


def _dependencies(text: str, package: str) -> set[str]:
    """The message types a ``.msg`` text's fields use (constants are always primitive)."""
    deps = set()
    for line in text.splitlines():
        tokens = line.split('#', 1)[0].split()
        m = _TYPE_RE.match(tokens[0]) if len(tokens) >= 2 else None
        if not m or m.group(1) in PRIMITIVES:
            continue
        name = m.group(1)
        if name == 'Header':
            deps.add('std_msgs/msg/Header')
        elif '/' in name:
            pkg, base = name.split('/')
            deps.add(f'{pkg}/msg/{base}')
        else:
            deps.add(f'{package}/msg/{name}')
    return deps


def register_installed(store, msgtype: str, dirs: Optional[Iterable[Path]] = None) -> list[str]:
    """Add ``msgtype`` and every type it uses that ``store`` lacks, from the installed ``.msg``
    files; returns the type names added (none if the store knows it already)."""
    dirs = list(dirs) if dirs is not None else share_dirs()
    pending, types, seen = [msgtype], {}, set()
    while pending:
        name = pending.pop()
        if name in seen or name in store.fielddefs:
            continue
        seen.add(name)
        path = msg_file(name, dirs)
        text = path.read_text(encoding='utf-8')
        try:
            types.update(get_types_from_msg(text, name))
        except Exception as exc:      # rosbags' own parse errors
            raise MessageTypeError(f'{path}: cannot parse the definition of {name}: {exc}') from exc
        pending.extend(_dependencies(text, name.split('/')[0]))
    if types:
        store.register(types)
    return sorted(types)
