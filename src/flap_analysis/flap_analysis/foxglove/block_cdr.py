"""Read a flap_msgs/WrenchBlock straight from its CDR bytes into numpy (no rclpy message).

Layout after the 4-byte encapsulation header (alignment relative to the byte after it):
``stamp sec:int32 nanosec:uint32, frame_id:(uint32 len incl. NUL, chars), pad to 8,
sample_rate_hz:float64, first_index:uint64``, then six ``float64[]`` (fx fy fz tx ty tz):
each ``uint32 count`` (aligned 4) and, when count > 0, the doubles aligned 8; then
``device_rate_hz:float64`` (aligned 8; absent in records written before it existed: 0.0).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from flap_common.timeutil import NS

AXES = ('fx', 'fy', 'fz', 'tx', 'ty', 'tz')


class BlockCdrError(ValueError):
    """The bytes are not a valid WrenchBlock CDR serialization."""


@dataclass
class Block:
    stamp_ns: int            # time of the first sample
    sample_rate_hz: float
    first_index: int
    frame_id: str
    wrench: np.ndarray       # (n, 6) [fx fy fz tx ty tz]
    device_rate_hz: float = 0.0   # the device's nominal rate (0.0: the record predates the field)


def _align(pos: int, n: int) -> int:
    return (pos + n - 1) // n * n


def decode_block(data: bytes) -> Block:
    """Decode one WrenchBlock record; raises BlockCdrError naming what is wrong."""
    buf = memoryview(data)
    if len(buf) < 4 + 12 or buf[0] != 0 or buf[1] > 1:
        raise BlockCdrError(f'not a CDR record (header {bytes(buf[:4]).hex()}, {len(buf)} bytes)')
    o = '<' if buf[1] == 1 else '>'
    body = buf[4:]
    try:
        sec, nsec, flen = struct.unpack_from(o + 'iII', body, 0)
        pos = 12 + flen
        frame = bytes(body[12:pos - 1]).decode('utf-8') if flen else ''
        pos = _align(pos, 8)
        rate, first = struct.unpack_from(o + 'dQ', body, pos)
        pos += 16
        cols = []
        for axis in AXES:
            pos = _align(pos, 4)
            (count,) = struct.unpack_from(o + 'I', body, pos)
            pos += 4
            if count:
                pos = _align(pos, 8)
            end = pos + 8 * count
            if end > len(body):
                raise BlockCdrError(f'{axis}: {count} samples run past the end of the record')
            cols.append(np.frombuffer(body, dtype=o + 'f8', count=count, offset=pos))
            pos = end
        device_rate = 0.0
        pos = _align(pos, 8)
        if pos + 8 <= len(body):
            (device_rate,) = struct.unpack_from(o + 'd', body, pos)
    except struct.error as exc:
        raise BlockCdrError(f'truncated WrenchBlock record: {exc}') from exc
    n = len(cols[0])
    if any(len(c) != n for c in cols):
        raise BlockCdrError(f'axes of unequal length {[len(c) for c in cols]}')
    return Block(sec * NS + nsec, rate, first, frame, np.column_stack(cols).astype(np.float64),
                 device_rate)
