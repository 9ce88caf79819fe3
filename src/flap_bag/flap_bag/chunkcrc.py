"""CRC32 of every MCAP chunk written through rosbags (which writes 0: "no checksum").

An MCAP Chunk record holds ``uncompressed_crc``, the CRC32 of its uncompressed records; a reader
that finds it non-zero checks it (rosbags' ``decompress`` does, so ``ros2 bag``, flap-analyze
and mcapfast do), and a flipped bit on disk becomes a named error instead of wrong numbers.
rosbags 0.11's ``McapWriter.close_chunk`` writes 0 there; ``install`` wraps it to write the CRC
into the record it has just written (offset 9 + 24 of the record: opcode, length, start and
end time, uncompressed size).
"""
from __future__ import annotations

from binascii import crc32

from flap_bag import rosbags_adapter

CRC_OFFSET = 9 + 8 + 8 + 8      # opcode + record length, message start/end time, uncompressed size


def install(writer) -> bool:
    """Make ``writer`` (an open rosbags MCAP Writer) write chunk CRCs; False if it cannot
    (another storage, or a rosbags whose MCAP writer looks different)."""
    hooks = rosbags_adapter.mcap_chunk_hooks(writer)
    if hooks is None:
        return False
    storage, close_chunk = hooks
    if getattr(close_chunk, 'flap_crc', False):
        return True

    def close_chunk_with_crc() -> None:
        bio = storage.bio
        crc = crc32(storage.chunk.bio.getbuffer())
        start = bio.tell()
        close_chunk()
        end = bio.tell()
        bio.seek(start + CRC_OFFSET)
        bio.write(crc.to_bytes(4, 'little'))
        bio.seek(end)

    close_chunk_with_crc.flap_crc = True
    storage.close_chunk = close_chunk_with_crc
    return True
