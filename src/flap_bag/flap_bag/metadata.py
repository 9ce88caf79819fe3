"""rosbag2 (version 9) ``metadata.yaml`` of a bag made of several storage files.

``ros2 bag`` and rosbags read a bag directory through this file: it lists the storage
files and per-topic counts. The recorder rewrites it atomically (write a temporary file,
then rename) every time a segment file is closed, so it only ever names complete files.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Optional

import yaml

from flap_bag.durable import fsync_dir

METADATA = 'metadata.yaml'
VERSION = 9


@dataclass
class TopicCount:
    """One topic (name, type) of a bag with its message count and offered QoS (v9 dict form)."""

    name: str
    msgtype: str
    type_hash: str
    offered_qos: list[dict]
    count: int = 0
    serialization_format: str = 'cdr'


@dataclass
class FileInfo:
    """One closed storage file of the bag."""

    path: str                  # relative to the bag directory
    start_ns: int
    end_ns: int                # last message timestamp
    count: int
    topics: list[TopicCount] = field(default_factory=list)


def _merge_topics(files: Iterable[FileInfo], base: Iterable[TopicCount] = ()) -> list[TopicCount]:
    merged: dict[tuple[str, str], TopicCount] = {}
    for topic in list(base) + [t for f in files for t in f.topics]:
        key = (topic.name, topic.msgtype)
        if key in merged:
            merged[key].count += topic.count
        else:
            merged[key] = TopicCount(topic.name, topic.msgtype, topic.type_hash,
                                     list(topic.offered_qos), topic.count,
                                     topic.serialization_format)
    return list(merged.values())


def render(files: list[FileInfo], storage: str, custom_data: Optional[dict[str, str]] = None,
           base_topics: Iterable[TopicCount] = ()) -> dict[str, Any]:
    """The metadata mapping for ``files`` (``base_topics``: counts carried over from a resumed bag)."""
    counted = [f for f in files if f.count]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.end_ns for f in counted), default=0)
    topics = _merge_topics([f for f in files if f.topics], base_topics)
    return {'rosbag2_bagfile_information': {
        'version': VERSION,
        'storage_identifier': storage,
        'relative_file_paths': [f.path for f in files],
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f.count for f in files),
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                'serialization_format': t.serialization_format,
                                'offered_qos_profiles': t.offered_qos,
                                'type_description_hash': t.type_hash},
             'message_count': t.count}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': f.path,
                   'starting_time': {'nanoseconds_since_epoch': f.start_ns},
                   'duration': {'nanoseconds': max(0, f.end_ns - f.start_ns)},
                   'message_count': f.count} for f in files],
        'custom_data': dict(custom_data or {}) or None,
        'ros_distro': 'jazzy',
    }}


def write_atomic(bag_dir: Path, data: dict[str, Any], fsync: bool = True) -> None:
    """Write ``bag_dir/metadata.yaml`` so that readers see either the old or the new file.

    With ``fsync`` the new file is on disk when this returns (file fsync, rename, directory
    fsync). A write that fails (a full disk) leaves the old file as it was.
    """
    tmp = bag_dir / (METADATA + '.tmp')
    try:
        with open(tmp, 'w', encoding='utf-8') as fh:
            yaml.safe_dump(data, fh, sort_keys=False)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    os.replace(tmp, bag_dir / METADATA)
    if fsync:
        fsync_dir(bag_dir)


def custom_data(bag_dir: Path) -> dict[str, str]:
    """The custom_data of ``bag_dir/metadata.yaml`` ({} when there is none)."""
    try:
        with open(bag_dir / METADATA, encoding='utf-8') as fh:
            info = (yaml.safe_load(fh) or {}).get('rosbag2_bagfile_information') or {}
    except (OSError, yaml.YAMLError):
        return {}
    return {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}


def load(bag_dir: Path) -> tuple[list[FileInfo], list[TopicCount], str]:
    """Files, per-topic totals and storage id of an existing bag (to resume recording into it).

    Per-file topic counts are not in rosbag2 metadata, so the totals come back separately.
    """
    with open(bag_dir / METADATA, encoding='utf-8') as fh:
        info = (yaml.safe_load(fh) or {}).get('rosbag2_bagfile_information')
    if not info:
        raise ValueError(f'{bag_dir / METADATA} is not rosbag2 metadata')
    files = [FileInfo(f['path'], f['starting_time']['nanoseconds_since_epoch'],
                      f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds'],
                      f['message_count']) for f in info.get('files') or []]
    topics = []
    for t in info.get('topics_with_message_count') or []:
        md = t['topic_metadata']
        qos = md.get('offered_qos_profiles') or []
        if isinstance(qos, str):   # version 8 stored them as a YAML string
            qos = yaml.safe_load(qos) or []
        topics.append(TopicCount(md['name'], md['type'], md.get('type_description_hash', ''),
                                 qos, t['message_count'], md.get('serialization_format', 'cdr')))
    return files, topics, info['storage_identifier']
