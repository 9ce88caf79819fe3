"""The rosbags typestore the recorder writes with: ROS 2 Jazzy types plus flap_msgs.

Built by ``flap_bag.msgdefs`` (one definition of "the contract typestore" for the
writer and the analyzer) from flap_msgs' ``.msg`` files, so a bag carries the exact
message definitions and RIHS01 type hashes that ``ros2 bag``, Foxglove and PlotJuggler
expect (test_bag_segments checks the hashes against rosidl's generated JSON).
"""
from __future__ import annotations

import functools

from rosbags.typesys.store import Typestore

from flap_bag.msgdefs import build_typestore


@functools.lru_cache(maxsize=1)
def flap_typestore() -> Typestore:
    """Jazzy typestore extended with every ``flap_msgs/msg/*`` type (cached)."""
    store, _origin = build_typestore()
    if 'flap_msgs/msg/TrialEvent' not in store.fielddefs:
        raise FileNotFoundError('flap_msgs .msg files not found: source tools/env.sh '
                                '(or install/setup.bash) first')
    return store
