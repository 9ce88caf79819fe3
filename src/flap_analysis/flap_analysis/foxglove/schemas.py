"""ros2msg schemas as foxglove_bridge sends them: the type's definition followed by each
dependency as ``====...`` / ``MSG: pkg/Name`` sections (the rosbag2/MCAP layout).

The definitions come from the one contract typestore (Jazzy types + flap_msgs .msg files).
"""
from __future__ import annotations

from typing import Iterable

# The only import of the bag typestore in the Foxglove view (it moves with the bag code).
from flap_bag.msgdefs import build_typestore

SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'


class SchemaError(ValueError):
    """A served type has no definition (flap_msgs .msg files not found or type unknown)."""


class Ros2MsgSchemas:
    """Builds and caches full ros2msg definitions for ROS 2 type names."""

    def __init__(self, store=None) -> None:
        self.store = store if store is not None else build_typestore()[0]
        self._cache: dict[str, str] = {}

    def definition(self, msgtype: str) -> str:
        """Concatenated definition of ``msgtype`` (``pkg/msg/Name``) with its dependencies."""
        if msgtype not in self._cache:
            if msgtype not in self.store.fielddefs:
                raise SchemaError(f'no message definition for {msgtype}: build the workspace '
                                  '(make setup) or set FLAP_MSGS_DIR to the flap_msgs/msg folder')
            text, _ = self.store.generate_msgdef(msgtype, ros_version=2)
            self._cache[msgtype] = text
        return self._cache[msgtype]

    def all(self, msgtypes: Iterable[str]) -> dict[str, str]:
        return {t: self.definition(t) for t in msgtypes}

