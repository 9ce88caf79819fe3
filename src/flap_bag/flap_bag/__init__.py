"""flap_bag: rosbag2 I/O for flap, with no rclpy.

The contract typestore and message definitions (``msgdefs``, ``typestore``), the contract topic
types (``contract``), the segmented crash-safe writer (``segments``, ``metadata``, ``recovery``,
``salvage``) and the fast ``/ft/wrench`` chunk decoder (``mcapfast``). The recorder and the
offline analyzer both build on it; neither imports the other.

The public names are below (``from flap_bag import SegmentedBag``); each is imported when first
used, so ``import flap_bag`` stays cheap. Submodules not listed are the implementation; rosbags'
internals are reached only through ``flap_bag.rosbags_adapter``.
"""
from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    # contract typestore and topic types
    'build_typestore': 'msgdefs', 'MessageTypeError': 'msgdefs', 'flap_typestore': 'typestore',
    'CONTRACT_TYPES': 'contract',
    # the segmented crash-safe writer and its recovery
    'SegmentedBag': 'segments', 'BagError': 'segments', 'TrialClosed': 'segments',
    'recover': 'segments', 'header_stamp_ns': 'segments', 'recover_segment': 'recovery',
    'segment_info': 'recovery', 'salvage_copy': 'salvage', 'FileInfo': 'metadata',
    'TopicCount': 'metadata',
    # the fast /ft/wrench chunk reader
    'CorruptChunk': 'mcapfast', 'eligible_chunks': 'mcapfast', 'first_message': 'mcapfast',
    'read_chunk': 'mcapfast',
    # the rosbags version flap was checked against
    'RosbagsInternalsError': 'rosbags_adapter', 'TESTED_VERSION': 'rosbags_adapter',
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(f'{__name__}.{module}'), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
