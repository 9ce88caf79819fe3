"""Bulk numpy encode/decode of geometry_msgs/msg/WrenchStamped CDR records.

One codec for the three places that handle raw /ft/wrench bytes: the DAQ publishes
pre-serialised samples (skipping rclpy's per-message conversion, most of the cost at 9 kHz),
the recorder and bag reader decode them in bulk, and the live analysis decodes its raw
subscription with the very same function as the offline reader.

Layout (CDR, 4-byte encapsulation header, alignment relative to the byte after it):
``enc(4) sec:int32 nanosec:uint32 frame_id:(uint32 len incl. NUL, chars) pad wrench:6*float64``.
Only frame_id's length varies; records are grouped by it and each group is read through one
structured numpy dtype, so a batch costs a few numpy calls instead of one deserialize per message.
"""
from __future__ import annotations

from typing import Optional, Sequence, Union

import numpy as np

from flap_common.timeutil import NS

Record = Union[bytes, bytearray, memoryview]


class CdrError(ValueError):
    """A record is not a valid WrenchStamped CDR serialization."""


def _layout(frame_len: int) -> tuple[int, int]:
    """(offset of the wrench doubles, total record size) for a frame_id length incl. NUL."""
    body = 12 + frame_len                      # sec, nanosec, strlen, chars (relative to +4)
    wrench = 4 + ((body + 7) // 8) * 8
    return wrench, wrench + 48


def _group_dtype(frame_len: int, big_endian: bool) -> np.dtype:
    order = '>' if big_endian else '<'
    wrench, size = _layout(frame_len)
    return np.dtype({'names': ['sec', 'nsec', 'flen', 'w'],
                     'formats': [order + 'i4', order + 'u4', order + 'u4', (order + 'f8', (6,))],
                     'offsets': [4, 8, 12, wrench], 'itemsize': size})


def decode_wrench_stamped(records: Sequence[Record]) -> tuple[np.ndarray, np.ndarray]:
    """Decode CDR WrenchStamped records.

    Returns ``(t_ns, w)``: int64 header stamps in ns and an (n, 6) float64 array of
    [fx fy fz tx ty tz], in input order. Raises CdrError naming the first bad record.
    """
    n = len(records)
    if n == 0:
        return np.empty(0, np.int64), np.empty((0, 6), np.float64)
    sizes = np.fromiter((len(r) for r in records), dtype=np.int64, count=n)
    t_out = np.empty(n, np.int64)
    w_out = np.empty((n, 6), np.float64)
    for size in np.unique(sizes):
        idx = np.flatnonzero(sizes == size)
        buf = b''.join(records[i] for i in idx) if len(idx) < n else b''.join(records)
        raw = np.frombuffer(buf, np.uint8).reshape(len(idx), int(size))
        t_out[idx], w_out[idx] = decode_wrench_matrix(raw, idx)
    return t_out, w_out


def decode_wrench_matrix(raw: np.ndarray, index: Optional[np.ndarray] = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Decode equal-length records given as an (n, size) uint8 array (one record per row).

    ``index`` maps rows to record numbers for error messages (default: the row number).
    """
    n, size = raw.shape
    idx = np.arange(n) if index is None else np.asarray(index)
    if n == 0:
        return np.empty(0, np.int64), np.empty((0, 6), np.float64)
    if size < 64:
        raise CdrError(f'record {int(idx[0])}: {size} bytes is too short for a WrenchStamped')
    enc0, enc1 = raw[:, 0], raw[:, 1]
    bad = (enc0 != 0) | (enc1 > 1)
    if bad.any():
        k = int(np.argmax(bad))
        raise CdrError(f'record {int(idx[k])}: unsupported CDR encapsulation {bytes(raw[k, :4]).hex()}')
    t_out = np.empty(n, np.int64)
    w_out = np.empty((n, 6), np.float64)
    for big in (False, True):
        sel_e = enc1 == (0 if big else 1)
        if not sel_e.any():
            continue
        flen_all = raw[:, 12:16].copy().view('>u4' if big else '<u4').ravel()
        for fl in np.unique(flen_all[sel_e]):
            sel = sel_e & (flen_all == fl)
            if _layout(int(fl))[1] != size:
                k = int(np.argmax(sel))
                raise CdrError(f'record {int(idx[k])}: {size} bytes does not match a frame_id of '
                               f'{int(fl)} bytes (truncated or not a WrenchStamped)')
            block = raw if sel.all() and raw.flags.c_contiguous else np.ascontiguousarray(raw[sel])
            rec = block.reshape(-1).view(_group_dtype(int(fl), big))
            t_out[sel] = rec['sec'].astype(np.int64) * NS + rec['nsec']
            w_out[sel] = rec['w']
    return t_out, w_out


def encode_wrench_stamped(t_ns: np.ndarray, w: np.ndarray, frame_id: str = 'ft_sensor') -> list[bytes]:
    """Bulk CDR (little-endian) serialization of WrenchStamped samples: the inverse of decode."""
    t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
    w = np.asarray(w, dtype=np.float64).reshape(-1, 6)
    if t.size != w.shape[0]:
        raise ValueError(f'encode_wrench_stamped: {t.size} stamps for {w.shape[0]} wrenches')
    if np.any(t < 0):
        raise ValueError('encode_wrench_stamped: stamps must be >= 0 ns')
    fid = frame_id.encode('utf-8') + b'\x00'
    dt = _group_dtype(len(fid), False)
    rec = np.zeros(t.size, dtype=dt)
    rec['sec'] = t // NS
    rec['nsec'] = t % NS
    rec['flen'] = len(fid)
    rec['w'] = w
    raw = rec.view(np.uint8).reshape(t.size, dt.itemsize)
    raw[:, 1] = 1                          # CDR_LE encapsulation 00 01 00 00
    raw[:, 16:16 + len(fid)] = np.frombuffer(fid, np.uint8)
    blob = raw.tobytes()
    size = dt.itemsize
    return [blob[i * size:(i + 1) * size] for i in range(t.size)]


def decode_one(record: Record) -> tuple[int, np.ndarray]:
    """(stamp ns, the six values) of one record."""
    t, w = decode_wrench_stamped([record])
    return int(t[0]), w[0]


class WrenchStampedEncoder:
    """``encode_wrench_stamped`` bound to one frame_id, with the record layout exposed."""

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        self.data_offset, self.size = _layout(len(frame_id.encode('utf-8')) + 1)

    def encode(self, stamps_ns: np.ndarray, wrench: np.ndarray) -> list[bytes]:
        return encode_wrench_stamped(stamps_ns, wrench, self.frame_id)
