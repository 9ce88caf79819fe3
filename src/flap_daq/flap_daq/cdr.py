"""Serialise blocks of WrenchStamped messages straight to CDR bytes with numpy.

Publishing pre-serialised bytes skips the per-message Python -> C conversion; at 9 kHz that
is most of the cost. Layout (little-endian CDR, as rclpy's serialize_message writes it):
encapsulation 00 01 00 00, int32 sec, uint32 nanosec, uint32 len(frame_id)+1, frame_id, NUL,
padding to 8-byte alignment (counted from after the encapsulation), six float64.
"""
from __future__ import annotations

import numpy as np

NS_PER_S = 1_000_000_000


class WrenchStampedEncoder:
    """Encodes (stamps, (n, 6) wrench) into one bytes object per sample for a fixed frame_id."""

    def __init__(self, frame_id: str) -> None:
        name = frame_id.encode('utf-8') + b'\x00'
        head = 4 + 4 + 4 + len(name)               # body offsets after encapsulation
        pad = (-head) % 8
        self._prefix_frame = np.frombuffer(len(name).to_bytes(4, 'little') + name + b'\x00' * pad,
                                           dtype=np.uint8)
        self.data_offset = 4 + head + pad           # absolute offset of the first float64
        self.size = self.data_offset + 48
        self._template = np.zeros(self.size, dtype=np.uint8)
        self._template[:4] = (0, 1, 0, 0)
        self._template[12:self.data_offset] = self._prefix_frame

    def encode(self, stamps_ns: np.ndarray, wrench: np.ndarray) -> list[bytes]:
        n = int(wrench.shape[0])
        buf = np.tile(self._template, (n, 1))
        stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
        buf[:, 4:8] = (stamps_ns // NS_PER_S).astype('<i4').view(np.uint8).reshape(n, 4)
        buf[:, 8:12] = (stamps_ns % NS_PER_S).astype('<u4').view(np.uint8).reshape(n, 4)
        buf[:, self.data_offset:] = np.ascontiguousarray(wrench, dtype='<f8').view(np.uint8).reshape(n, 48)
        raw = buf.tobytes()
        s = self.size
        return [raw[i * s:(i + 1) * s] for i in range(n)]


def decode_wrench_stamped(raw: bytes) -> tuple[int, np.ndarray]:
    """(stamp ns, 6 values) from one serialised WrenchStamped (any frame_id)."""
    sec = int.from_bytes(raw[4:8], 'little', signed=True)
    nsec = int.from_bytes(raw[8:12], 'little')
    length = int.from_bytes(raw[12:16], 'little')
    head = 12 + length
    off = 4 + head + ((-head) % 8)
    return sec * NS_PER_S + nsec, np.frombuffer(raw, dtype='<f8', count=6, offset=off)
