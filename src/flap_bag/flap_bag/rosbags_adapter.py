"""Every use of rosbags' internals, in one place, checked against the rosbags it was read from.

rosbags' public API (``Reader``, ``Writer``, the typestore) is all flap needs to be correct. Four
things go below it, for speed and for crash safety, and they live here only:

- reading: the MCAP storage's open file (``storage.bio``) and chunk index (``storage.chunks``),
  and ``storage_mcap.decompress``, which mcapfast uses to decode /ft/wrench a chunk at a time;
- reading: ``storage_mcap.get_qos``, wrapped in a cache (rosbags parses each channel's QoS YAML
  again for every file it opens);
- writing: the MCAP writer's open chunk (``storage.chunk``, ``close_chunk``, ``bio``), which the
  segmented writer flushes to disk and chunkcrc stamps with a CRC32; the sqlite3 writer's
  ``storage.conn``;
- recovery: ``storage_mcap.McapReader`` on a single unindexed file.

They were read from rosbags ``TESTED_VERSION`` (the pin in requirements.txt;
test/recorder/test_rosbags_adapter.py fails when the installed rosbags is another). On another
version the fast paths are off (``FAST``): reads go through rosbags' per-message ``Reader``
(slower, same numbers), the QoS cache and chunk CRCs are skipped (bags as rosbags writes them).
Flushing an open segment has no public equivalent: it still uses the writer's internals when
they are there, and raises ``RosbagsInternalsError`` naming the pin when they are not, so a
recorder never silently loses its crash safety.
"""
from __future__ import annotations

import functools
import os
from importlib import metadata
from typing import Any, BinaryIO, Optional

TESTED_VERSION = '0.11.9'


class RosbagsInternalsError(RuntimeError):
    """The installed rosbags lacks an internal flap relies on (the message says what to pin)."""


def rosbags_version() -> str:
    """The installed rosbags' version ('' when it is not installed)."""
    try:
        return metadata.version('rosbags')
    except metadata.PackageNotFoundError:       # pragma: no cover - a requirement
        return ''


VERSION = rosbags_version()
FAST = VERSION == TESTED_VERSION       # the internals below are as they were read


def _missing(what: str) -> RosbagsInternalsError:
    return RosbagsInternalsError(
        f'rosbags {VERSION or "(not installed)"} has no {what}; flap was checked against rosbags '
        f'{TESTED_VERSION}: install that (pip install rosbags=={TESTED_VERSION}, the pin in '
        'requirements.txt)')


# ----- reading -----------------------------------------------------------------------------
def reader_storages(reader: Any) -> list:
    """The storage objects of an open rosbags ``Reader`` (one per storage file)."""
    storage = getattr(reader, 'storage', None)
    if storage is None:
        return []
    return list(getattr(storage, 'storages', None) or [storage])


def storage_connections(storage: Any) -> list:
    """The connections one storage file holds (ids as in its chunk indexes)."""
    return list(getattr(storage, 'connections', []) or [])


def storage_path(storage: Any) -> str:
    return str(getattr(storage, 'path', '') or '')


def mcap_file(storage: Any) -> BinaryIO:
    """The open MCAP file of a storage that ``mcap_chunks`` accepted."""
    return storage.bio


def mcap_chunks(storage: Any) -> Optional[list]:
    """The chunk index of an MCAP storage, or None: read it with rosbags message by message
    (another storage, an unindexed file, or a rosbags whose internals were not checked)."""
    if not FAST:
        return None
    chunks = getattr(storage, 'chunks', None)
    if not chunks or not hasattr(storage, 'bio'):
        return None
    return chunks


def decompress(data: bytes, compression: str, size: int, crc: int) -> bytes:
    """A chunk's records, decompressed and CRC-checked by rosbags (raises its ReaderError)."""
    from rosbags.rosbag2 import storage_mcap
    return storage_mcap.decompress(data, compression, size, crc)


def cache_qos_parsing() -> bool:
    """Remember rosbags' parse of a channel's QoS YAML for the same bytes (about 3 ms a file,
    a sixth of a small segment's reduction). False when not installed (another rosbags)."""
    if not FAST:
        return False
    from rosbags.rosbag2 import storage_mcap
    parse = getattr(storage_mcap, 'get_qos', None)
    if parse is None:
        return False
    if getattr(parse, 'flap_cached', False):
        return True
    cached = functools.lru_cache(maxsize=512)(parse)

    def get_qos(metadata):
        try:
            return list(cached(bytes(metadata)))
        except TypeError:     # pragma: no cover - unhashable: as rosbags does it
            return parse(metadata)
    get_qos.flap_cached = True
    storage_mcap.get_qos = get_qos
    return True


def mcap_reader(path: Any):
    """rosbags' reader of one (possibly unindexed) MCAP file, for recovery."""
    from rosbags.rosbag2 import storage_mcap
    cls = getattr(storage_mcap, 'McapReader', None)
    if cls is None:
        raise _missing('rosbags.rosbag2.storage_mcap.McapReader (used to recover a crashed segment)')
    return cls(path)


# ----- writing -----------------------------------------------------------------------------
def mcap_chunk_hooks(writer: Any) -> Optional[tuple[Any, Any]]:
    """(storage, close_chunk) of an open MCAP ``Writer`` whose chunk flap may stamp, or None."""
    if not FAST:
        return None
    storage = getattr(writer, 'storage', None)
    close_chunk = getattr(storage, 'close_chunk', None)
    if close_chunk is None or not hasattr(storage, 'chunk') or not hasattr(storage, 'bio'):
        return None
    return storage, close_chunk


def can_flush(writer: Any, storage_plugin: str) -> bool:
    """Whether ``flush_writer`` can flush this open writer (checked when a segment opens)."""
    storage = getattr(writer, 'storage', None)
    if storage_plugin == 'mcap':
        return all(hasattr(storage, a) for a in ('close_chunk', 'chunk', 'bio'))
    return hasattr(storage, 'conn')


def flush_writer(writer: Any, storage_plugin: str, fsync: bool) -> None:
    """Put everything written through ``writer`` into its file now (and fsync it if asked)."""
    storage = getattr(writer, 'storage', None)
    if storage is None:
        return
    if storage_plugin == 'mcap':
        chunk, bio = getattr(storage, 'chunk', None), getattr(storage, 'bio', None)
        if chunk is None or bio is None or not hasattr(storage, 'close_chunk'):
            raise _missing('MCAP writer chunk (storage.chunk / close_chunk / bio) to flush a segment')
        if chunk.msgs:
            storage.close_chunk()
        bio.flush()
        if fsync:
            os.fsync(bio.fileno())
    else:
        conn = getattr(storage, 'conn', None)
        if conn is None:
            raise _missing('sqlite3 writer connection (storage.conn) to flush a segment')
        conn.commit()
