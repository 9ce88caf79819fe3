"""Read what is complete in a truncated MCAP file (a recorder killed mid-write).

rosbags refuses an MCAP without its footer. An MCAP *prefix* is a run of complete top-level
records followed by a torn one; ``salvage_copy`` writes the complete records plus a DataEnd,
an empty-summary Footer and the closing magic to a temporary file, which rosbags then reads
by a linear scan.
"""
from __future__ import annotations

import struct
from pathlib import Path

MAGIC = b'\x89MCAP0\r\n'
OP_FOOTER, OP_DATA_END = 0x02, 0x0F


class SalvageError(ValueError):
    """Nothing salvageable (not an MCAP file)."""


def torn_before_header(path: Path) -> bool:
    """True if ``path`` ends before its MCAP magic was complete (a kill -9 right after the
    segment was opened, before the first flush): it holds no message at all."""
    data = path.read_bytes()[:len(MAGIC)]
    return len(data) < len(MAGIC) and MAGIC.startswith(data)


def complete_records_end(path: Path) -> int:
    """Byte offset just past the last complete top-level record (before any DataEnd/Footer)."""
    size = path.stat().st_size
    with open(path, 'rb') as fh:
        if fh.read(8) != MAGIC:
            raise SalvageError(f'{path}: not an MCAP file (bad magic)')
        pos = 8
        while pos + 9 <= size:
            fh.seek(pos)
            op, length = struct.unpack('<BQ', fh.read(9))
            if op in (OP_DATA_END, OP_FOOTER) or op == 0 or pos + 9 + length > size:
                break
            pos += 9 + length
    return pos


def salvage_copy(path: Path, out_path: Path) -> int:
    """Write the readable prefix of ``path`` as a valid unindexed MCAP; returns bytes dropped."""
    end = complete_records_end(path)
    with open(path, 'rb') as src, open(out_path, 'wb') as dst:
        left = end
        while left > 0:
            block = src.read(min(left, 1 << 20))
            if not block:
                break
            dst.write(block)
            left -= len(block)
        dst.write(struct.pack('<BQI', OP_DATA_END, 4, 0))
        dst.write(struct.pack('<BQ', OP_FOOTER, 20) + bytes(20))
        dst.write(MAGIC)
    return path.stat().st_size - end
