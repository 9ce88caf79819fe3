"""What the recorder checks before a message goes into the bag (issue 24).

A message that is not a message of its topic's type is of no use to anyone reading the bag,
and a recorder that parses it (the sweep's events, the wingbeat and sample stamps) would fail
on it, or on the next START that replays it. So each message is checked first: /ft/wrench
(9 kHz) by its layout (a few integer operations), every other topic by decoding it with the
contract typestore. A message that fails is dropped, counted and reported
(flap_common.ros.inbox), never written.
"""
from __future__ import annotations

from typing import Callable

from flap_common.topics import FT_WRENCH
from flap_common.wrench_cdr import CdrError


def check_wrench_stamped(cdr: bytes) -> None:
    """Raise CdrError unless ``cdr`` is laid out as a serialized WrenchStamped."""
    n = len(cdr)
    if n < 16 or cdr[0] != 0 or cdr[1] not in (0, 1):
        raise CdrError(f'not a CDR WrenchStamped ({n} bytes)')
    frame_len = int.from_bytes(cdr[12:16], 'little' if cdr[1] & 1 else 'big')
    body = 12 + frame_len
    size = 4 + ((body + 7) // 8) * 8 + 48
    if frame_len < 1 or n < size or cdr[16 + frame_len - 1] != 0:
        raise CdrError(f'a WrenchStamped of {n} bytes whose frame_id says {size}: truncated or corrupt')


def checker(typestore, topic: str, msgtype: str) -> Callable[[bytes], None]:
    """The check for ``topic``: raises (a ValueError) when the bytes are not a ``msgtype``."""
    if topic == FT_WRENCH and msgtype == 'geometry_msgs/msg/WrenchStamped':
        known = {'size': -1, 'head': b''}     # the layout of the last good record (9 kHz: all alike)

        def check_sample(cdr: bytes) -> None:
            if len(cdr) == known['size'] and cdr[:2] == known['head'][:2] and cdr[12:16] == known['head'][2:]:
                return
            check_wrench_stamped(cdr)
            known['size'], known['head'] = len(cdr), bytes(cdr[:2]) + bytes(cdr[12:16])
        return check_sample

    def check(cdr: bytes) -> None:
        try:
            typestore.deserialize_cdr(bytes(cdr), msgtype)
        except Exception as exc:     # rosbags raises whatever the bad bytes lead it to
            raise CdrError(f'not a {msgtype}: {type(exc).__name__}: {exc}') from exc
    return check
