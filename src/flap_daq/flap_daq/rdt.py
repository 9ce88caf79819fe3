"""ATI Net F/T "RDT" (raw data transfer) UDP protocol: packing and parsing.

Request (8 bytes, big-endian): uint16 header 0x1234, uint16 command, uint32 sample count
(0 = stream until stopped). Response records (36 bytes, big-endian): uint32 rdt_sequence,
uint32 ft_sequence, uint32 status, int32 Fx Fy Fz Tx Ty Tz in counts. Forces are
counts / counts_per_force, torques counts / counts_per_torque (both set on the Net F/T,
read from its configuration page; ATI's typical values 1,000,000 counts per N / per N m).
"""
from __future__ import annotations

import struct

import numpy as np

RDT_PORT = 49152
HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_RESET_THRESHOLD_LATCH = 0x0041
CMD_SET_SOFTWARE_BIAS = 0x0042
INFINITE = 0
REQUEST = struct.Struct('>HHI')
RECORD_SIZE = 36
RECORD_DTYPE = np.dtype([('rdt_sequence', '>u4'), ('ft_sequence', '>u4'), ('status', '>u4'),
                         ('counts', '>i4', (6,))])
MAX_RATE_HZ = 7000.0


def request(command: int, sample_count: int = INFINITE) -> bytes:
    return REQUEST.pack(HEADER, command, sample_count)


def parse_records(payload: bytes) -> np.ndarray:
    """Structured array of the records in one UDP datagram (a multiple of 36 bytes)."""
    if len(payload) == 0 or len(payload) % RECORD_SIZE:
        raise ValueError(f'RDT datagram of {len(payload)} bytes is not a multiple of {RECORD_SIZE}')
    return np.frombuffer(payload, dtype=RECORD_DTYPE)


def counts_to_si(counts: np.ndarray, counts_per_force: float, counts_per_torque: float) -> np.ndarray:
    """(n, 6) counts -> (n, 6) N and N m."""
    scale = np.array([counts_per_force] * 3 + [counts_per_torque] * 3, dtype=np.float64)
    return counts.astype(np.float64) / scale


def sequence_gap(previous: int, current: int) -> int:
    """Records missing between two rdt_sequence values (uint32 wrap-around aware)."""
    return ((current - previous) & 0xFFFFFFFF) - 1
