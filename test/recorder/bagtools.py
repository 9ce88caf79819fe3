"""Helpers for the recorder tests: build messages with rosbags and read bags back."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rosbags.rosbag2 import Reader
from rosbags.rosbag2.storage_mcap import McapReader

from flap_bag.typestore import flap_typestore

TS = flap_typestore()
WRENCH = 'geometry_msgs/msg/WrenchStamped'
EVENT = 'flap_msgs/msg/TrialEvent'
RIG = 'flap_msgs/msg/RigDescription'


def _time(stamp_ns: int):
    return TS.types['builtin_interfaces/msg/Time'](stamp_ns // 10**9, stamp_ns % 10**9)


def wrench_cdr(k: int, stamp_ns: int = 0) -> bytes:
    """Sample ``k`` (force.x = k) stamped ``stamp_ns``."""
    t = TS.types
    msg = t[WRENCH](t['std_msgs/msg/Header'](_time(stamp_ns), 'ft_sensor'),
                    t['geometry_msgs/msg/Wrench'](t['geometry_msgs/msg/Vector3'](float(k), 0.0, 0.0),
                                                  t['geometry_msgs/msg/Vector3'](0.0, 0.0, 0.0)))
    return bytes(TS.serialize_cdr(msg, WRENCH))


def event_cdr(event: int, trial_id: str, stamp_ns: int = 0) -> bytes:
    t = TS.types
    spec = t['flap_msgs/msg/TrialSpec'](trial_id, 'full', True, 4.0, 2.0, 0.0, 180, 0.0, 0.0, 0.0, 0, 0)
    msg = t[EVENT](t['std_msgs/msg/Header'](_time(stamp_ns), ''),
                   event, 'sweep', spec, '', 0)
    return bytes(TS.serialize_cdr(msg, EVENT))


def rig_cdr(serial: str = 'TEST') -> bytes:
    return bytes(TS.serialize_cdr(TS.types[RIG](0.1, 0.25, 0.313, 0.5236, 0.05, 0.063, serial,
                                                np.zeros(3)), RIG))


def read_bag(bag: Path) -> dict[str, list]:
    """topic -> list of (bag timestamp, deserialized message), whole bag via metadata.yaml."""
    out: dict[str, list] = {}
    with Reader(bag) as reader:
        for conn, t_ns, data in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, TS.deserialize_cdr(data, conn.msgtype)))
    return out


def read_segment(path: Path) -> dict[str, list]:
    """topic -> messages of one storage file opened alone (as Foxglove/PlotJuggler would)."""
    reader = McapReader(path)
    reader.open()
    try:
        out: dict[str, list] = {}
        for conn, t_ns, data in reader.messages(reader.connections):
            out.setdefault(conn.topic, []).append((t_ns, TS.deserialize_cdr(data, conn.msgtype)))
        return out
    finally:
        reader.close()


def wrench_indices(messages: dict[str, list]) -> list[int]:
    return [int(m.wrench.force.x) for _, m in messages.get('/ft/wrench', [])]
