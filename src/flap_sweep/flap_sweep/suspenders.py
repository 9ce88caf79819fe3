"""Suspenders: the conditions that hold the sweep and make the rig safe until they clear.

Modelled on Bluesky's suspenders: each is a ``Suspender`` object with a name, a predicate over
a ``RigSnapshot`` (the rig view's latest messages and their ages, flap_sweep.rig_view), its safe
action (``wind_off``: the MAKE_SAFE also stops the tunnel), its resume delay and why it exists.
``check`` asks every suspender of ``SUSPENDERS`` and returns the ``Trip``s: each a sentence
naming the problem (a ``str``, so journals and /sweep/status carry it as it is) that also knows
its suspender, so the state machine picks the safe action and the resume delay from the object.

A new suspender: write its predicate (snapshot, limits) -> reason or None, and add one
``Suspender(...)`` line to ``SUSPENDERS``. A reason must begin with the suspender's name.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable, Iterable, Optional

from flap_common.codes import WingMode
from flap_sweep.plan import Suspenders

MOTOR_FAULT = WingMode.FAULT
MOTOR_ESTOP = WingMode.ESTOP


@dataclass(frozen=True)
class RigSnapshot:
    """The rig as the sweep saw it at one instant (ages in seconds, None: nothing arrived yet)."""
    ft_status_age_s: Optional[float] = None
    ft_ok: bool = True
    ft_saturated: bool = False
    ft_message: str = ''
    tunnel_age_s: Optional[float] = None
    wind_speed_mps: float = 0.0
    tunnel_fault: str = ''                     # TunnelState.fault: why the speed is NaN or the fan stopped
    motor_age_s: Optional[float] = None
    motor_mode: int = 0
    motor_fault: str = ''
    wind_hold_mps: Optional[float] = None      # the wind the trial holds now, None = no check
    wingbeat_gap_s: Optional[float] = None     # while a flapping window is open: since the last wingbeat
    wingbeat_period_s: float = 0.0


@dataclass(frozen=True)
class Limits:
    """What the predicates compare against: the plan's ``suspenders`` and the node's own."""
    plan: Suspenders = Suspenders()
    state_stale_s: float = 2.0                 # motor / tunnel state older than this is stale
    wingbeat_timeout_periods: float = 3.0      # no wingbeat for this many periods while recording


Predicate = Callable[[RigSnapshot, Limits], Optional[str]]


@dataclass(frozen=True)
class Suspender:
    """One condition that suspends the sweep.

    ``check`` returns the reason (beginning with ``name``) while the condition holds, None when
    clear; None for a suspender the node trips on an event (a restart) rather than a snapshot.
    ``wind_off``: the safe state also stops the tunnel. ``resume_s``: how long to wait after it
    clears before the trial is redone (None: the plan's ``settle.resume_s``).
    """
    name: str
    check: Optional[Predicate]
    wind_off: bool
    resume_s: Optional[float]
    justification: str

    def resume_delay_s(self, plan_resume_s: float) -> float:
        return plan_resume_s if self.resume_s is None else self.resume_s

    def trip(self, reason: str) -> 'Trip':
        return Trip(reason, self)


class Trip(str):
    """A tripped suspender's reason: the sentence itself (a str) and ``suspender``."""
    suspender: Suspender

    def __new__(cls, reason: str, suspender: Suspender) -> 'Trip':
        obj = super().__new__(cls, reason)
        obj.suspender = suspender
        return obj

    def __reduce__(self):
        return (Trip, (str(self), self.suspender))


# ----------------------------------------------------------------------------- predicates
def _sensor_stale(s: RigSnapshot, lim: Limits) -> Optional[str]:
    if s.ft_status_age_s is None or s.ft_status_age_s > lim.plan.sensor_stale_s:
        age = 'never' if s.ft_status_age_s is None else f'{s.ft_status_age_s:.1f} s ago'
        return f'sensor stale: last /ft/status {age}'
    if not s.ft_ok:
        return f'sensor stale: the DAQ reports a fault ({s.ft_message or "no message"})'
    return None


def _sensor_saturated(s: RigSnapshot, lim: Limits) -> Optional[str]:
    return 'sensor saturated: an axis is above its saturation fraction' if s.ft_saturated else None


def _motor_stale(s: RigSnapshot, lim: Limits) -> Optional[str]:
    if s.motor_age_s is None or s.motor_age_s > lim.state_stale_s:
        return 'motor state stale: no /motor/state'
    return None


def _motor_mode(mode: int, label: str) -> Predicate:
    def check(s: RigSnapshot, lim: Limits) -> Optional[str]:
        if _motor_stale(s, lim) is None and s.motor_mode == mode:
            return f'motor {label}: {s.motor_fault or "no reason given"} (clear it with /motor/reset)'
        return None
    return check


def _wind_out_of_band(s: RigSnapshot, lim: Limits) -> Optional[str]:
    if s.wind_hold_mps is None:
        return None
    if s.tunnel_age_s is None or s.tunnel_age_s > lim.state_stale_s:
        return 'wind out of band: no /tunnel/state'
    if not math.isfinite(s.wind_speed_mps):
        why = s.tunnel_fault or 'a stale measurement or a fan fault: see /tunnel/state, /diagnostics'
        return f'wind out of band: the tunnel reports no valid wind speed ({why})'
    band = lim.plan.wind_band_mps
    if abs(s.wind_speed_mps - s.wind_hold_mps) > band:
        return (f'wind out of band: {s.wind_speed_mps:.2f} m/s vs the trial\'s {s.wind_hold_mps:.2f} m/s '
                f'(band {band:g} m/s)')
    return None


_NO_MEASUREMENT = ('no wind measurement yet', 'wind measurement stale')
_WHO_PUBLISHES = {
    'dynamic_pressure': 'the pressure transducer (daq_node pitot.channel) or its node',
    'measured_speed': "the tunnel program's bridge (docs/rig.md: the measured-speed topic)",
}


def _wind_not_measured(s: RigSnapshot, lim: Limits) -> Optional[str]:
    """The tunnel measures its wind (wind_source pitot or speed) and nothing publishes it: no
    step can finish (not even wind off: the tunnel cannot confirm 0 m/s), so hold, naming it."""
    if s.tunnel_age_s is None or s.tunnel_age_s > lim.state_stale_s or math.isfinite(s.wind_speed_mps):
        return None
    fault = s.tunnel_fault
    if not fault.startswith(_NO_MEASUREMENT):
        return None
    m = re.search(r'(/\S*(dynamic_pressure|measured_speed))', fault)
    topic, kind = (m.group(1), m.group(2)) if m else ('the wind measurement topic', '')
    who = _WHO_PUBLISHES.get(kind, 'the node that measures the wind')
    return (f'wind not measured: {fault.split(" (")[0]}: start {who} publishing {topic}, '
            'or restart tunnel_node with wind_source:=operator (an operator confirms each speed)')


def _wingbeats_stopped(s: RigSnapshot, lim: Limits) -> Optional[str]:
    if s.wingbeat_gap_s is not None and s.wingbeat_period_s > 0:
        if s.wingbeat_gap_s > max(1.0, lim.wingbeat_timeout_periods * s.wingbeat_period_s):
            return f'wingbeats stopped: none for {s.wingbeat_gap_s:.1f} s while recording'
    return None


# ----------------------------------------------------------------------------- the suspenders
SENSOR_STALE = Suspender(
    'sensor stale', _sensor_stale, wind_off=False, resume_s=None,
    justification='no /ft/status within suspenders.sensor_stale_s, or the DAQ reports a fault: '
                  'nothing recorded now could be trusted')
SENSOR_SATURATED = Suspender(
    'sensor saturated', _sensor_saturated, wind_off=True, resume_s=None,
    justification='an F/T axis near its range: the wind load must come off the sensor, so the '
                  'safe state stops the tunnel too')
MOTOR_STALE = Suspender(
    'motor state stale', _motor_stale, wind_off=False, resume_s=None,
    justification='no /motor/state within state_stale_s: the wings cannot be watched')
MOTOR_FAULTED = Suspender(
    'motor FAULT', _motor_mode(MOTOR_FAULT, 'FAULT'), wind_off=False, resume_s=None,
    justification='the motor latched a fault; it resumes once /motor/reset clears it')
MOTOR_ESTOPPED = Suspender(
    'motor ESTOP', _motor_mode(MOTOR_ESTOP, 'ESTOP'), wind_off=False, resume_s=None,
    justification='the motor is e-stopped; it resumes once /motor/reset clears it')
WIND_OUT_OF_BAND = Suspender(
    'wind out of band', _wind_out_of_band, wind_off=False, resume_s=None,
    justification='while a trial holds the wind, its speed must stay within suspenders.wind_band_mps '
                  '(no /tunnel/state or no valid speed counts as out of band)')
WIND_NOT_MEASURED = Suspender(
    'wind not measured', _wind_not_measured, wind_off=False, resume_s=None,
    justification='wind_source pitot or speed with nothing publishing the measurement: the tunnel '
                  'reports no speed, so no trial (wind off included) can confirm its wind; repeating '
                  'MAKE_SAFE / SET_WIND would only wear the rig: hold until the measurement arrives')
WINGBEATS_STOPPED = Suspender(
    'wingbeats stopped', _wingbeats_stopped, wind_off=False, resume_s=None,
    justification='an open flapping window without wingbeats for 3 periods (at least 1 s) never closes')
NODE_RESTARTED = Suspender(
    'node restarted', None, wind_off=False, resume_s=None,
    justification='a rig node came back with a new publisher and lost its state (the DAQ its tare, '
                  'the motor its pitch): make safe once, re-command and re-tare')
UNKNOWN = Suspender(
    'suspended', None, wind_off=False, resume_s=None,
    justification='a reason given as a plain sentence that names no suspender')

# checked in this order; the reasons come out in it
SUSPENDERS: tuple[Suspender, ...] = (SENSOR_STALE, SENSOR_SATURATED, MOTOR_STALE, MOTOR_FAULTED,
                                     MOTOR_ESTOPPED, WIND_NOT_MEASURED, WIND_OUT_OF_BAND, WINGBEATS_STOPPED)


def check(s: RigSnapshot, limits: Limits, suspenders: Iterable[Suspender] = SUSPENDERS) -> tuple[Trip, ...]:
    """Every suspender tripped by ``s`` (empty: all clear)."""
    trips = []
    for sus in suspenders:
        if sus.check is not None:
            reason = sus.check(s, limits)
            if reason is not None:
                trips.append(sus.trip(reason))
    return tuple(trips)


def tripped(s: RigSnapshot, limits: Suspenders, state_stale_s: float = 2.0,
            wingbeat_timeout_periods: float = 3.0) -> tuple[Trip, ...]:
    """``check`` with the plan's limits and the node's ``state_stale_s`` given apart."""
    return check(s, Limits(limits, state_stale_s, wingbeat_timeout_periods))


def restarted(node_name: str) -> Trip:
    """The reason a restarted rig node suspends the sweep (tripped by the node, not a snapshot)."""
    return NODE_RESTARTED.trip(f'{node_name} restarted: re-commanding the rig and re-taring')


def suspender_of(reason: str) -> Suspender:
    """The suspender of a reason: a ``Trip`` knows it; a plain sentence is matched by the name
    it begins with (a caller that built its own string), else ``UNKNOWN``."""
    if isinstance(reason, Trip):
        return reason.suspender
    for sus in (*SUSPENDERS, NODE_RESTARTED):
        if reason.startswith(sus.name):
            return sus
    return UNKNOWN
