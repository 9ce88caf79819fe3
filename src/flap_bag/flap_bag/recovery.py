"""Turn the segment a crashed recorder was writing into a complete, indexed storage file.

Why this is needed: rosbags' MCAP writer keeps the open chunk in memory and writes the
summary and footer only on close, and its reader refuses a file without the footer
("File end magic is invalid"). The recorder therefore writes out the open chunk every
``flush_period_s`` (one complete MCAP Chunk record + its MessageIndex records at a time),
so after a kill -9 the file on disk is a valid MCAP *prefix*: complete records followed
by at most one torn record. Recovery

1. (``flap_bag.salvage``, the analyzer's reader of torn files) keeps the complete
   top-level records (the torn tail is dropped) and appends a DataEnd record, an empty-summary Footer and the closing magic — an unindexed
   but valid MCAP, which rosbags reads by a linear scan (messages are in time order,
   the recorder guarantees it),
3. rewrites that into a properly indexed MCAP with the rosbags writer (so ``ros2 bag``,
   Foxglove and PlotJuggler get a normal file), moves it next to the other segments and
   returns its FileInfo for ``metadata.yaml``.

Durable before the original goes: the recovered file is fsync'ed, renamed into the bag and the
bag directory fsync'ed before the torn original is removed.

SQLite3 segments are committed every ``flush_period_s``; SQLite's journal already makes
a killed writer's file consistent, so recovery only counts what is in it.
"""
from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path
from typing import Optional

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys.store import Typestore

from flap_bag import chunkcrc, rosbags_adapter
from flap_bag.durable import replace_durably
from flap_bag.metadata import FileInfo, TopicCount
from flap_bag.salvage import salvage_copy, torn_before_header


def _rewrite_indexed(unindexed: Path, out_dir: Path, typestore: Typestore) -> Optional[FileInfo]:
    """Copy every message of ``unindexed`` into a new indexed MCAP bag at ``out_dir``."""
    reader = rosbags_adapter.mcap_reader(unindexed)
    reader.open()
    try:
        conns = list(reader.connections)
        if not conns:
            return None
        writer = Writer(out_dir, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        chunkcrc.install(writer)
        new_conn = {}
        try:
            for conn in conns:
                rihs01 = conn.digest or typestore.hash_rihs01(conn.msgtype)
                new_conn[conn.id] = writer.add_connection(
                    conn.topic, conn.msgtype, msgdef=conn.msgdef.data, rihs01=rihs01,
                    offered_qos_profiles=conn.ext.offered_qos_profiles)
            start, end, count = 2**63 - 1, 0, 0
            for conn, t_ns, data in reader.messages(conns):
                writer.write(new_conn[conn.id], t_ns, data)
                start, end, count = min(start, t_ns), max(end, t_ns), count + 1
        except BaseException:
            writer.abort()
            raise
        topics = [TopicCount(c.topic, c.msgtype, c.digest,
                             dump_qos_v9(list(c.ext.offered_qos_profiles)), writer.counts[c.id])
                  for c in writer.connections]
        writer.close()
    finally:
        reader.close()
    if count == 0:
        return None
    return FileInfo('', start, end, count, topics)


def _sqlite_info(db: Path) -> Optional[FileInfo]:
    con = sqlite3.connect(f'file:{db}?mode=ro', uri=True)
    try:
        rows = con.execute('SELECT id, name, type, serialization_format, offered_qos_profiles, '
                           'type_description_hash FROM topics').fetchall()
        counts = dict(con.execute('SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id'))
        start, end, count = con.execute(
            'SELECT MIN(timestamp), MAX(timestamp), COUNT(*) FROM messages').fetchone()
    finally:
        con.close()
    if not count:
        return None
    import yaml
    topics = [TopicCount(name, typ, digest, yaml.safe_load(qos) if qos else [],
                         counts.get(tid, 0), fmt) for tid, name, typ, fmt, qos, digest in rows]
    return FileInfo('', start, end, count, topics)


def recover_segment(partial_dir: Path, bag_dir: Path, typestore: Typestore) -> Optional[FileInfo]:
    """Recover the storage file in ``partial_dir`` into ``bag_dir``; remove ``partial_dir``.

    Returns the recovered file's FileInfo (path relative to ``bag_dir``), or None if the
    segment held no complete message.
    """
    name = partial_dir.name
    info: Optional[FileInfo] = None
    mcap, db3 = partial_dir / f'{name}.mcap', partial_dir / f'{name}.db3'
    if mcap.exists() and torn_before_header(mcap):
        pass                                   # opened, killed before its first byte reached disk
    elif db3.exists() and db3.stat().st_size == 0:
        pass
    elif mcap.exists():
        work = partial_dir / 'recovery'
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir()
        repaired = work / 'repaired.mcap'
        salvage_copy(mcap, repaired)
        info = _rewrite_indexed(repaired, work / name, typestore)
        if info is not None:
            info.path = f'{name}.mcap'
            replace_durably(work / name / f'{name}.mcap', bag_dir / info.path)
    elif db3.exists():
        info = _sqlite_info(db3)
        if info is not None:
            info.path = f'{name}.db3'
            replace_durably(db3, bag_dir / info.path)
    shutil.rmtree(partial_dir, ignore_errors=True)    # the recovered file is on disk by now
    return info


def segment_info(path: Path, typestore: Typestore) -> Optional[FileInfo]:
    """The FileInfo of a finished segment file (``path`` relative to its bag), read from the file:
    for a segment metadata.yaml does not list. Raises if the file cannot be read."""
    if path.suffix == '.db3':
        info = _sqlite_info(path)
    else:
        reader = rosbags_adapter.mcap_reader(path)
        reader.open()
        try:
            counts: dict[int, int] = {}
            start, end = 2**63 - 1, 0
            for conn, t_ns, _ in reader.messages(list(reader.connections)):
                counts[conn.id] = counts.get(conn.id, 0) + 1
                start, end = min(start, t_ns), max(end, t_ns)
            topics = [TopicCount(c.topic, c.msgtype, c.digest or typestore.hash_rihs01(c.msgtype),
                                 dump_qos_v9(list(c.ext.offered_qos_profiles)), counts.get(c.id, 0))
                      for c in reader.connections]
        finally:
            reader.close()
        n = sum(counts.values())
        info = FileInfo('', start, end, n, topics) if n else None
    if info is not None:
        info.path = path.name
    return info
