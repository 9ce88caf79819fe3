"""Where a campaign's data came from: the DAQ backend, sensor and calibration, the actuators'
backends and the wind-speed source, per trial, read from what every bag holds.

Sources (a light pass over the bags, only these topics):

* ``/ft/status`` (flap_msgs/DaqStatus): ``backend`` (sim | nidaqmx | netft) and ``sensor_serial``.
* ``/diagnostics``: the daq node's status (``backend``, ``sensor_serial``, ``cal_file``), the
  motor node's (``backend`` of the wingbeat motor, ``pitch_backend``) and the tunnel node's
  (``backend`` of the fan, ``wind_source``), each the latest one published before the trial ended.
* the trial's own ``/tunnel/state`` messages (the assembler keeps their ``wind_speed_source``):
  ``pitot``, ``operator`` (a speed the operator read off the tunnel's display), ``sim``,
  ``setpoint`` and ``operator_setpoint`` (the operator confirmed without giving a reading: the
  commanded speed). The last two are NOT measurements and are flagged.

A campaign is *simulated* when any trial's DAQ backend, motor, pitch or fan backend or wind source
is ``sim``; summary.md says so at the top and every figure carries a banner.
"""
from __future__ import annotations

import bisect
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Optional, Sequence, Union

from flap_common import topics
from flap_common.timeutil import stamp_to_ns

DAQ_STATUS_T = 'flap_msgs/msg/DaqStatus'
DIAG_T = 'diagnostic_msgs/msg/DiagnosticArray'
NOT_MEASURED_SOURCES = ('setpoint', 'operator_setpoint')
FIELDS = ('daq_backend', 'sensor_serial', 'cal_file', 'motor_backend', 'pitch_backend',
          'fan_backend', 'wind_source_node')
UNKNOWN = 'unknown'


def _stamp(header) -> int:
    return stamp_to_ns(header.stamp)


@dataclass
class Timeline:
    """Values of one provenance field over time: the latest at or before t."""

    stamps: list[int] = field(default_factory=list)
    values: list[str] = field(default_factory=list)

    def add(self, t: int, v: str) -> None:
        i = bisect.bisect_right(self.stamps, t)
        self.stamps.insert(i, t)
        self.values.insert(i, v)

    def at(self, t: int) -> str:
        i = bisect.bisect_right(self.stamps, t)
        if i:
            return self.values[i - 1]
        return self.values[0] if self.values else UNKNOWN   # a status published just after the start

    def distinct(self) -> list[str]:
        return sorted(set(self.values))


@dataclass
class Provenance:
    """Timelines per field, per bag; ``for_trial`` gives one trial's record."""

    by_bag: dict[str, dict[str, Timeline]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def _lines(self, source: str) -> dict[str, Timeline]:
        if source in self.by_bag:
            return self.by_bag[source]
        for bag, lines in self.by_bag.items():        # a row's source names its bag or a segment of it
            if source and (source.startswith(bag) or bag.startswith(source)):
                return lines
        merged: dict[str, Timeline] = defaultdict(Timeline)
        for lines in self.by_bag.values():
            for k, tl in lines.items():
                for t, v in zip(tl.stamps, tl.values):
                    merged[k].add(t, v)
        return merged

    def for_trial(self, source: str, end_ns: int, wind_sources: str = '') -> dict[str, str]:
        lines = self._lines(source)
        rec = {k: (lines[k].at(end_ns) if k in lines and lines[k].values else UNKNOWN) for k in FIELDS}
        rec['wind_speed_source'] = wind_sources or UNKNOWN
        return rec


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _messages(reader, conns: list, fast: bool = True) -> Iterator[tuple]:
    """(connection, raw CDR) of ``conns`` in log-time order. An indexed MCAP is read through its
    chunk index (flap_bag.mcapfast: only these channels' records are cut out of each chunk),
    since rosbags' per-message reader walks every /ft/wrench record to find a status a second
    (two thirds of flap-analyze's time on the demo's bag); other bags message by message."""
    from flap_bag import rosbags_adapter
    from flap_bag.mcapfast import eligible_chunks, read_chunk
    plan = []
    if fast:
        wanted = {(c.topic, c.msgtype) for c in conns}
        for st in rosbags_adapter.reader_storages(reader):
            chunks = eligible_chunks(st)
            if chunks is None:
                plan = []
                break
            ids = {c.id: c for c in rosbags_adapter.storage_connections(st) if (c.topic, c.msgtype) in wanted}
            plan.append((st, chunks, ids))
    if not plan:
        for conn, _, raw in reader.messages(connections=conns):
            yield conn, raw
        return
    by_key = {(c.topic, c.msgtype): c for c in conns}
    for st, chunks, ids in plan:
        for chunk in chunks:
            if not any(cid in ids for cid in chunk.message_index_offsets):
                continue
            for _, cid, raw in read_chunk(st, chunk, set(), set(ids)).others:
                c = ids[cid]
                yield by_key[(c.topic, c.msgtype)], raw


def read_provenance(paths: Iterable[Union[str, Path]], fast: bool = True) -> Provenance:
    """Read /ft/status and /diagnostics of the bags (see the module doc); ``fast=False``: through
    rosbags message by message (the same records)."""
    from rosbags.rosbag2 import Reader

    from flap_bag.msgdefs import build_typestore

    from .drift_correction import _bag_paths
    prov = Provenance()
    for path in _bag_paths(paths):
        lines: dict[str, Timeline] = defaultdict(Timeline)
        try:
            with Reader(path) as reader:
                conns = [c for c in reader.connections
                         if (c.topic == topics.FT_STATUS and c.msgtype == DAQ_STATUS_T)
                         or (c.topic == topics.DIAGNOSTICS and c.msgtype == DIAG_T)]
                if not conns:
                    prov.notes.append(f'{path}: no /ft/status or /diagnostics recorded: the DAQ and '
                                      'actuator backends are unknown')
                    prov.by_bag[str(path)] = lines
                    continue
                store, _ = build_typestore(conns)
                for conn, raw in _messages(reader, conns, fast):
                    m = store.deserialize_cdr(raw, conn.msgtype)
                    if conn.msgtype == DAQ_STATUS_T:
                        t = _stamp(m.header)
                        lines['daq_backend'].add(t, str(m.backend) or UNKNOWN)
                        if m.sensor_serial:
                            lines['sensor_serial'].add(t, str(m.sensor_serial))
                        continue
                    t = _stamp(m.header)
                    for st in m.status:
                        v = _values(st)
                        name = str(st.name)
                        if 'F/T acquisition' in name or 'daq' in name:
                            if v.get('backend'):
                                lines['daq_backend'].add(t, v['backend'])
                            if v.get('sensor_serial'):
                                lines['sensor_serial'].add(t, v['sensor_serial'])
                            if 'cal_file' in v:
                                lines['cal_file'].add(t, v['cal_file'] or 'none (rated ranges of the sim)')
                        elif 'wingbeat motor' in name:
                            if v.get('backend'):
                                lines['motor_backend'].add(t, v['backend'])
                            if v.get('pitch_backend'):
                                lines['pitch_backend'].add(t, v['pitch_backend'])
                        elif 'tunnel fan' in name:
                            if v.get('backend'):
                                lines['fan_backend'].add(t, v['backend'])
                            if v.get('wind_source'):
                                lines['wind_source_node'].add(t, v['wind_source'])
        except Exception as exc:  # rosbags raises several types for a bad file
            prov.notes.append(f'{path}: provenance not read ({type(exc).__name__}: {exc})')
        prov.by_bag[str(path)] = lines
    return prov


def attach(rows: Sequence, prov: Provenance) -> list:
    """Rows with ``provenance`` filled (a new TrialRow each; nothing else changes)."""
    from dataclasses import replace
    out = []
    for r in rows:
        rec = prov.for_trial(r.source, int(r.start_ns), getattr(r, 'wind_speed_source', ''))
        out.append(replace(r, provenance=rec))
    return out


def simulated(rec: dict) -> bool:
    """True when any part of a trial's chain was simulated."""
    keys = ('daq_backend', 'motor_backend', 'pitch_backend', 'fan_backend', 'wind_source_node')
    return any(rec.get(k) == 'sim' for k in keys) or 'sim' in rec.get('wind_speed_source', '').split(',')


def not_measured(rec: dict) -> bool:
    return any(s in NOT_MEASURED_SOURCES for s in rec.get('wind_speed_source', '').split(','))


@dataclass(frozen=True)
class CampaignProvenance:
    """What the whole campaign ran on: distinct values per field and the trial counts."""

    values: dict[str, list[str]]
    n_simulated: int
    n_not_measured: int
    n_trials: int
    notes: tuple = ()

    @property
    def simulated(self) -> bool:
        return self.n_simulated > 0

    def banner(self) -> Optional[str]:
        """The line every figure of simulated data carries (None for real data)."""
        if not self.simulated:
            return None
        what = ', '.join(f'{k.replace("_", " ")} {"/".join(v)}' for k, v in self.values.items()
                         if 'sim' in v or any('sim' in x.split(',') for x in v))
        return f'SIMULATED DATA ({self.n_simulated} of {self.n_trials} trials: {what})'


def summarise(rows: Sequence, notes: Sequence[str] = ()) -> CampaignProvenance:
    vals: dict[str, set] = defaultdict(set)
    n_sim = n_nm = 0
    for r in rows:
        rec = getattr(r, 'provenance', None) or {}
        for k, v in rec.items():
            vals[k].add(v)
        n_sim += simulated(rec)
        n_nm += not_measured(rec)
    order = list(FIELDS) + ['wind_speed_source']
    return CampaignProvenance({k: sorted(vals[k]) for k in order if k in vals}, n_sim, n_nm, len(rows),
                              tuple(notes))
