"""A rosbags typestore that knows the ROS 2 Jazzy standard types plus flap_msgs.

The flap_msgs definitions are read from the ``.msg`` files (installed
``share/flap_msgs/msg`` found through AMENT_PREFIX_PATH, else the source tree), so a bag
written with this store carries the exact message definitions and RIHS01 type hashes
that ``ros2 bag``, Foxglove and PlotJuggler expect.

If ``flap_analysis.msgdefs`` (the analysis package's equivalent) is importable it is
not used here on purpose: the recorder must not depend on the analysis package.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Optional

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

_SRC_MSG_DIR = Path(__file__).resolve().parents[2] / 'flap_msgs' / 'msg'


def flap_msg_dir() -> Path:
    """Directory holding flap_msgs' ``.msg`` files (installed first, else the source tree)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidate = Path(prefix) / 'share' / 'flap_msgs' / 'msg'
            if candidate.is_dir():
                return candidate
    if _SRC_MSG_DIR.is_dir():
        return _SRC_MSG_DIR
    raise FileNotFoundError(
        'flap_msgs .msg files not found: source tools/env.sh (or install/setup.bash) first')


@functools.lru_cache(maxsize=4)
def flap_typestore(msg_dir: Optional[str] = None) -> Typestore:
    """Jazzy typestore extended with every ``flap_msgs/msg/*`` type (cached)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    directory = Path(msg_dir) if msg_dir else flap_msg_dir()
    types: dict = {}
    for path in sorted(directory.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(encoding='utf-8'),
                                        f'flap_msgs/msg/{path.stem}'))
    if not types:
        raise FileNotFoundError(f'no .msg files in {directory}')
    store.register(types)
    return store
