"""ContractBagWriter: write self-describing contract bags (rosbag2 mcap or sqlite3) with rosbags.

The flap_msgs definitions are stored with each connection, so a reader needs no workspace.
Test-only: the synthetic campaigns of the tests and benchmarks. The product writes bags with
``flap_bag.segments``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from flap_common import topics
from flap_common.rig import Rig
from flap_common.wrench_cdr import encode_wrench_stamped
from flap_bag.contract import CONTRACT_TYPES, EVENT_T, RIG_T, TUNNEL_T, WINGBEAT_T
from flap_bag.msgdefs import build_typestore
from flap_analysis.trialspec import to_spec


class ContractBagWriter:
    """Write contract topics; ``log_ns`` defaults to the header stamp. Use as a context manager.

    ``path`` is the rosbag2 directory to create (it must not exist). ``topics_`` limits which
    contract topics get a connection (to make bags with a topic missing). For tests of bad bags,
    ``types`` overrides a topic's message type name and ``without_definitions`` lists topics
    whose connection is stored without a message definition.
    """

    def __init__(self, path: Union[str, Path], storage: str = 'mcap',
                 topics_: Optional[list[str]] = None, types: Optional[dict[str, str]] = None,
                 without_definitions: tuple = (), drift_offsets: bool = False) -> None:
        plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}.get(storage)
        if plugin is None:
            raise ValueError(f'storage must be "mcap" or "sqlite3", got {storage!r}')
        self.path = Path(path)
        self.store, _ = build_typestore()
        for name in (WINGBEAT_T, TUNNEL_T, EVENT_T, RIG_T):
            if name not in self.store.fielddefs:
                raise RuntimeError(f'{name} definition not found: set FLAP_MSGS_DIR to flap_msgs/msg')
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        self._wanted = list(topics_) if topics_ is not None else list(CONTRACT_TYPES)
        self._conns: dict[str, Any] = {}
        self._types = {**CONTRACT_TYPES, **(types or {})}
        self._bare = set(without_definitions)
        self._drift = drift_offsets      # also open /sweep/drift_offsets (flap_msgs/DriftOffsets)

    def __enter__(self) -> 'ContractBagWriter':
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> None:
        self._writer.open()
        for topic in self._wanted:
            msgtype = self._types[topic]
            if topic in self._bare or msgtype != CONTRACT_TYPES[topic]:
                self._conns[topic] = self._writer.add_connection(topic, msgtype, msgdef='',
                                                                 rihs01='RIHS01_' + '0' * 64)
            else:
                self._conns[topic] = self._writer.add_connection(topic, msgtype, typestore=self.store)
        if self._drift:
            self._conns[topics.SWEEP_DRIFT_OFFSETS] = self._writer.add_connection(
                topics.SWEEP_DRIFT_OFFSETS, 'flap_msgs/msg/DriftOffsets', typestore=self.store)

    def close(self) -> None:
        self._writer.close()

    # ----- helpers ----------------------------------------------------------------------------
    def _header(self, t_ns: int, frame_id: str = ''):
        T = self.store.types['builtin_interfaces/msg/Time']
        H = self.store.types['std_msgs/msg/Header']
        return H(stamp=T(sec=int(t_ns) // 1_000_000_000, nanosec=int(t_ns) % 1_000_000_000),
                 frame_id=frame_id)

    def _write(self, topic: str, msg: Any, t_ns: int, log_ns: Optional[int]) -> None:
        if topic not in self._conns:
            return
        raw = self.store.serialize_cdr(msg, CONTRACT_TYPES[topic])
        self._writer.write(self._conns[topic], int(t_ns if log_ns is None else log_ns), bytes(raw))

    def write_raw(self, topic: str, log_ns: int, raw: bytes) -> None:
        """Write an already serialized message (no-op for a topic left out)."""
        if topic in self._conns:
            self._writer.write(self._conns[topic], int(log_ns), raw)

    # ----- contract topics ----------------------------------------------------------------------
    def wrench(self, t_ns: np.ndarray, w: np.ndarray, log_ns: Optional[np.ndarray] = None,
               frame_id: str = topics.FT_FRAME) -> None:
        """Write samples (n,) stamps, (n, 6) wrenches, via the bulk CDR encoder."""
        if topics.FT_WRENCH not in self._conns:
            return
        t = np.asarray(t_ns, np.int64)
        logs = t if log_ns is None else np.asarray(log_ns, np.int64)
        conn = self._conns[topics.FT_WRENCH]
        for lt, raw in zip(logs.tolist(), encode_wrench_stamped(t, w, frame_id)):
            self._writer.write(conn, lt, raw)

    def wingbeat(self, t_ns: int, index: int, period_s: float = 0.0,
                 log_ns: Optional[int] = None) -> None:
        msg = self.store.types[WINGBEAT_T](header=self._header(t_ns), index=int(index),
                                           period_s=float(period_s))
        self._write(topics.MOTOR_WINGBEAT, msg, t_ns, log_ns)

    def tunnel(self, t_ns: int, wind_speed_mps: float, air_density_kgpm3: float = 1.204,
               log_ns: Optional[int] = None, **extra: Any) -> None:
        cls = self.store.types[TUNNEL_T]
        fields = {'wind_speed_setpoint_mps': wind_speed_mps, 'temperature_k': 293.15,
                  'pressure_pa': 101325.0, 'at_setpoint': True, 'wind_speed_source': 'sim',
                  'air_density_source': 'parameters', 'fault': '', **extra}
        names = set(cls.__dataclass_fields__)
        msg = cls(header=self._header(t_ns), wind_speed_mps=float(wind_speed_mps),
                  air_density_kgpm3=float(air_density_kgpm3),
                  **{k: v for k, v in fields.items() if k in names})
        self._write(topics.TUNNEL_STATE, msg, t_ns, log_ns)

    def event(self, t_ns: int, event: int, sweep_id: str, spec: Any,
              log_ns: Optional[int] = None, end_reason: str = '', end_wingbeats: int = 0) -> None:
        """One /sweep/events record; a stopping rule's fields (stop_*) are taken from ``spec``
        when it has them, ``end_reason``/``end_wingbeats`` from the arguments (issue 27)."""
        s = to_spec(spec)
        S = self.store.types['flap_msgs/msg/TrialSpec']
        rule = {k: getattr(spec, k) for k in ('stop_se_cm', 'stop_se_moment_nm', 'stop_min_wingbeats',
                                              'stop_max_wingbeats') if hasattr(spec, k)}
        spec_msg = S(trial_id=s.trial_id, body_config=s.body_config, wings_attached=s.wings_attached,
                     wind_speed_mps=s.wind_speed_mps, frequency_hz=s.frequency_hz,
                     pitch_rad=s.pitch_rad, n_wingbeats=s.n_wingbeats, duration_s=s.duration_s,
                     **{**dict(stop_se_cm=0.0, stop_se_moment_nm=0.0, stop_min_wingbeats=0,
                               stop_max_wingbeats=0), **rule})
        msg = self.store.types[EVENT_T](header=self._header(t_ns), event=int(event),
                                        sweep_id=str(sweep_id), spec=spec_msg, end_reason=str(end_reason),
                                        end_wingbeats=int(end_wingbeats))
        self._write(topics.SWEEP_EVENTS, msg, t_ns, log_ns)

    def rig(self, t_ns: int, rig: Rig, log_ns: Optional[int] = None) -> None:
        fields = rig.to_dict()
        fields['sensor_rpy_rad'] = np.asarray(rig.sensor_rpy_rad, dtype=np.float64)
        msg = self.store.types[RIG_T](**fields)
        self._write(topics.RIG_DESCRIPTION, msg, t_ns, log_ns)

    def drift_offsets(self, t_ns: int, sweep_id: str, trial_id: str, before_ns: int, before, after_ns: int,
                      after, correct: str = 'linear', method: str = 'wind_on', accepted: bool = True) -> None:
        """One /sweep/drift_offsets record (needs ``drift_offsets=True``)."""
        msg = self.store.types['flap_msgs/msg/DriftOffsets'](
            header=self._header(t_ns, topics.FT_FRAME), sweep_id=sweep_id, trial_id=trial_id,
            method=method, correct=correct, accepted=accepted, before_ns=int(before_ns),
            before=np.asarray(before, np.float64), after_ns=int(after_ns), after=np.asarray(after, np.float64))
        raw = self.store.serialize_cdr(msg, 'flap_msgs/msg/DriftOffsets')
        self._writer.write(self._conns[topics.SWEEP_DRIFT_OFFSETS], int(t_ns), bytes(raw))
