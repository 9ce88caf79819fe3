"""TrialSpec as a plain dataclass (mirror of flap_msgs/TrialSpec), built from a message, dict or dataclass."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any, Mapping

from flap_common.window import stopped_wingbeats


@dataclass(frozen=True)
class TrialSpec:
    """What the rig is set to while a trial window is recorded (SI units, radians)."""

    trial_id: str = ''
    body_config: str = ''
    wings_attached: bool = True
    wind_speed_mps: float = 0.0
    frequency_hz: float = 0.0
    pitch_rad: float = 0.0
    n_wingbeats: int = 0
    duration_s: float = 0.0

    @property
    def gliding(self) -> bool:
        return self.frequency_hz <= 0.0


def to_spec(obj: Any) -> TrialSpec:
    """TrialSpec from a TrialSpec, a mapping, a dataclass or a message with the same fields.

    Missing fields keep their defaults; extra fields (added to the message later) are ignored.
    """
    if isinstance(obj, TrialSpec):
        return obj
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)
    names = [f.name for f in fields(TrialSpec)]
    if isinstance(obj, Mapping):
        values = {k: obj[k] for k in names if k in obj}
    else:
        values = {k: getattr(obj, k) for k in names if hasattr(obj, k)}
    casts = {'trial_id': str, 'body_config': str, 'wings_attached': bool, 'wind_speed_mps': float,
             'frequency_hz': float, 'pitch_rad': float, 'n_wingbeats': int, 'duration_s': float}
    try:
        return TrialSpec(**{k: casts[k](v) for k, v in values.items()})
    except (TypeError, ValueError) as exc:
        raise ValueError(f'trial spec {values.get("trial_id", "?")!r}: bad field value: {exc}') from exc



END_EVENT = 1


def reduced_spec(spec: Any, event: int, end_reason: str = '', end_wingbeats: int = 0) -> TrialSpec:
    """The spec a TrialEvent's window is reduced with. An END whose ``end_reason`` says its
    stopping rule ended it (issue 27: 'stopped: ...') holds ``end_wingbeats`` whole wingbeats,
    and those are averaged instead of the planned ``n_wingbeats`` (the reduction averages whole
    wingbeats, whatever their number); any other event keeps its spec (older bags included)."""
    spec = to_spec(spec)
    n = stopped_wingbeats(end_reason, end_wingbeats)
    if int(event) == END_EVENT and n:
        spec = dataclasses.replace(spec, n_wingbeats=n)
    return spec


def event_spec(msg: Any) -> TrialSpec:
    """``reduced_spec`` of a TrialEvent message (one without the END fields: its own spec)."""
    return reduced_spec(msg.spec, int(msg.event), getattr(msg, 'end_reason', ''), getattr(msg, 'end_wingbeats', 0))
