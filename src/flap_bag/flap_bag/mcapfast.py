"""Chunk-at-a-time MCAP reading: /ft/wrench gathered with numpy through the chunk's message index.

rosbags yields one Python tuple per message (about 0.5 M msg/s). Here a chunk is read and
decompressed once (rosbags' own decompressor), the MessageIndex records give the offset of every
message of a channel inside it, and the wrench CDR payloads are gathered into an (n, size) array
with one fancy-indexing step and decoded by cdr.decode_wrench_matrix. Other channels (a few
messages per chunk) are cut out one by one. Used only for indexed chunks of an MCAP that rosbags
opened; anything else stays on the per-message path.

Checked when read: every chunk's CRC32 is verified when the chunk carries one (the recorder writes
them, flap_bag.chunkcrc), and an offset or length that cannot be (a uint64 >= 2^63, a place past
the end of the file or of its chunk) raises ``CorruptChunk`` instead of wrapping to a wrong place.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import BinaryIO, Iterator, Optional

import numpy as np

from flap_bag import rosbags_adapter
from flap_common.timeutil import NS
from flap_common.wrench_cdr import _group_dtype, _layout, decode_wrench_matrix


def _layout_size(frame_len: int) -> int:
    return _layout(frame_len)[1]

MSG_HEADER = 9 + 22      # opcode, record length, channel id, sequence, log time, publish time


@dataclass
class ChunkItems:
    """One chunk's content, ordered by log time within each part."""

    start_ns: int                       # chunk message_start_time
    wrench_log_ns: np.ndarray           # (n,) bag timestamps of the wrench samples
    wrench_t_ns: np.ndarray             # (n,) header stamps
    wrench: np.ndarray                  # (n, 6)
    others: list                        # [(log_ns, channel_id, raw bytes)]


def eligible_chunks(storage) -> Optional[list]:
    """The storage's chunks when every one is indexed per channel (else None: use rosbags)."""
    chunks = rosbags_adapter.mcap_chunks(storage)
    if not chunks:
        return None
    for c in chunks:
        if set(c.channel_count) - set(c.message_index_offsets):
            return None
        if not c.message_index_offsets:
            return None
    return sorted(chunks, key=lambda c: (c.message_start_time, c.chunk_start_offset))


class CorruptChunk(ValueError):
    """A chunk or its index that cannot be right (bad CRC, impossible offset)."""


def _file_size(bio: BinaryIO) -> int:
    import os
    try:
        return os.fstat(bio.fileno()).st_size
    except (AttributeError, OSError, ValueError):
        here = bio.tell()
        size = bio.seek(0, 2)
        bio.seek(here)
        return size


def _read(bio: BinaryIO, offset: int, size: int) -> bytes:
    offset, size = int(offset), int(size)
    end = _file_size(bio)
    if offset < 0 or size < 0 or offset >= 2**63 or size >= 2**63 or offset + size > end:
        raise CorruptChunk(f'impossible offset: {size} bytes at byte {offset} of a {end}-byte file')
    bio.seek(offset)
    data = bio.read(size)
    if len(data) != size:
        raise EOFError(f'unexpected end of file at byte {offset + len(data)}')
    return data


def _index(bio: BinaryIO, offset: int) -> np.ndarray:
    """(k, 2) uint64 [log_time, offset] of one MessageIndex record."""
    head = _read(bio, offset, 9 + 2 + 4)
    if head[0] != 0x07:
        raise ValueError(f'expected a MessageIndex record at byte {offset}')
    n_bytes = int.from_bytes(head[11:15], 'little')
    body = _read(bio, offset + 15, n_bytes)
    return np.frombuffer(body, dtype='<u8').reshape(-1, 2)


def _decode_wrench_runs(buf: bytes, u8: np.ndarray, off: np.ndarray, lens: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Decode wrench records at chunk offsets ``off`` (record lengths ``lens``).

    Back-to-back records of equal length (the usual case: a run of samples between two other
    messages) are read through one strided structured view, no copy; anything else is gathered.
    """
    n = off.size
    t_out = np.empty(n, np.int64)
    w_out = np.empty((n, 6), np.float64)
    in_order = n < 2 or bool(np.all(off[1:] > off[:-1]))
    order = None if in_order else np.argsort(off, kind='stable')
    o, ln = (off, lens) if in_order else (off[order], lens[order])
    brk = np.flatnonzero((o[1:] != o[:-1] + 9 + ln[:-1]) | (ln[1:] != ln[:-1])) + 1
    bounds = np.concatenate([[0], brk, [n]])
    for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
        size = int(ln[a]) - 22
        start = int(o[a]) + MSG_HEADER
        head = u8[start:start + 16]
        fl = int.from_bytes(bytes(head[12:16]), 'big' if head[1] == 0 else 'little')
        view = None
        if size >= 64 and head[0] == 0 and head[1] in (0, 1) and _layout_size(fl) == size:
            stride = size + MSG_HEADER
            check = np.ndarray((b - a,), dtype=np.dtype({'names': ['e0', 'e1', 'flen'],
                                                          'formats': ['u1', 'u1', ('>u4' if head[1] == 0 else '<u4')],
                                                          'offsets': [0, 1, 12], 'itemsize': size}),
                               buffer=buf, offset=start, strides=(stride,))
            if np.all(check['e0'] == 0) and np.all(check['e1'] == head[1]) and np.all(check['flen'] == fl):
                view = np.ndarray((b - a,), dtype=_group_dtype(fl, head[1] == 0), buffer=buf,
                                  offset=start, strides=(stride,))
        rows = slice(a, b) if in_order else order[a:b]
        if view is not None:
            t_out[rows] = view['sec'].astype(np.int64) * NS + view['nsec']
            w_out[rows] = view['w']
        else:
            starts = o[a:b] + MSG_HEADER
            t_out[rows], w_out[rows] = decode_wrench_matrix(u8[starts[:, None] + np.arange(size)])
    return t_out, w_out


def _chunk_data(storage, chunk) -> bytes:
    """The chunk's records, decompressed (rosbags' decompressor, CRC checked)."""
    bio = rosbags_adapter.mcap_file(storage)
    crc = int.from_bytes(_read(bio, chunk.chunk_start_offset + 9 + 24, 4), 'little')
    data = _read(bio, chunk.chunk_start_offset + 9 + 40 + len(chunk.compression), chunk.compressed_size)
    try:
        return rosbags_adapter.decompress(data, chunk.compression, chunk.uncompressed_size, crc)
    except Exception as exc:         # rosbags' ReaderError: checksum or size mismatch
        raise CorruptChunk(str(exc)) from exc


def _offsets_in(idx: np.ndarray, size: int) -> np.ndarray:
    """The message offsets of a MessageIndex (uint64) as int64, refused if any lies outside a
    chunk of ``size`` bytes (a value >= 2^63 would wrap negative in the cast)."""
    raw = idx[:, 1]
    if raw.size and int(raw.max()) + MSG_HEADER > size:
        raise CorruptChunk(f'message index points past the end of its chunk (offset '
                           f'{int(raw.max())}, chunk of {size} bytes)')
    return raw.astype(np.int64)


def _lengths_in(u64: np.ndarray, off: np.ndarray, size: int) -> np.ndarray:
    raw = u64[off + 1]
    if raw.size and int(raw.max()) > size:
        raise CorruptChunk(f'a message record longer than its chunk ({int(raw.max())} bytes)')
    return raw.astype(np.int64)


def _u64_at(buf: bytes, size: int) -> np.ndarray:
    """A view whose element i is the little-endian uint64 at byte i of ``buf`` (overlapping,
    read-only): one fancy index then reads a header field of every record."""
    return np.ndarray((max(size - 7, 0),), dtype='<u8', buffer=buf, strides=(1,))


def first_message(storage, chunks: list, channel_ids: set) -> Optional[bytes]:
    """The first (by log time) message of ``channel_ids`` in the first chunk holding one."""
    for chunk in chunks:
        wanted = [cid for cid in chunk.message_index_offsets if cid in channel_ids]
        if not wanted:
            continue
        firsts = [idx[0] for idx in (_index(rosbags_adapter.mcap_file(storage), chunk.message_index_offsets[c]) for c in wanted)
                  if idx.size]
        if not firsts:
            continue
        off = int(min(firsts, key=lambda row: (int(row[0]), int(row[1])))[1])
        buf = _chunk_data(storage, chunk)
        if off + MSG_HEADER > len(buf) or buf[off] != 0x05:
            raise CorruptChunk('message index does not match the chunk records')
        length = int.from_bytes(buf[off + 1:off + 9], 'little')
        if off + 9 + length > len(buf):
            raise CorruptChunk('a message record longer than its chunk')
        return bytes(buf[off + MSG_HEADER:off + 9 + length])
    return None


def read_chunk(storage, chunk, wrench_ids: set, other_ids: set) -> ChunkItems:
    """Decode one chunk: wrench channels in bulk, the other wanted channels as raw bytes."""
    bio = rosbags_adapter.mcap_file(storage)
    buf = _chunk_data(storage, chunk)
    u8 = np.frombuffer(buf, np.uint8)
    u64 = _u64_at(buf, u8.size)
    logs, ts, ws = [], [], []
    others: list = []
    for cid, where in chunk.message_index_offsets.items():
        if cid not in wrench_ids and cid not in other_ids:
            continue
        idx = _index(bio, where)
        if idx.size == 0:
            continue
        off = _offsets_in(idx, u8.size)
        lens = _lengths_in(u64, off, u8.size)
        if np.any(u8[off] != 0x05) or np.any(off + 9 + lens > u8.size):
            raise CorruptChunk('message index does not match the chunk records')
        log = u64[off + 9 + 2 + 4].astype(np.int64)
        if cid in wrench_ids:
            t, w = _decode_wrench_runs(buf, u8, off, lens)
            logs.append(log)
            ts.append(t)
            ws.append(w)
        else:
            for o, ln, lg in zip(off.tolist(), lens.tolist(), log.tolist()):
                others.append((lg, cid, bytes(buf[o + MSG_HEADER:o + 9 + ln])))
    if logs:
        log, t, w = (logs[0], ts[0], ws[0]) if len(logs) == 1 else \
            (np.concatenate(logs), np.concatenate(ts), np.concatenate(ws))
        if log.size > 1 and not bool(np.all(log[1:] >= log[:-1])):     # usually in order already
            order = np.argsort(log, kind='stable')
            log, t, w = log[order], t[order], w[order]
    else:
        log, t, w = np.empty(0, np.int64), np.empty(0, np.int64), np.empty((0, 6))
    others.sort(key=lambda m: m[0])
    return ChunkItems(int(chunk.message_start_time), log, t, w, others)


def iter_chunks(storage, chunks: list, wrench_ids: set, other_ids: set) -> Iterator[ChunkItems]:
    for chunk in chunks:
        yield read_chunk(storage, chunk, wrench_ids, other_ids)
