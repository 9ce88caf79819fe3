"""The procedure of one trial as a list of rig steps, and what each step costs in time.

A step is a command the sweep driver carries out and reports back as done or failed:
``SetWind`` returns once the tunnel reports the setpoint, ``SetWingbeat`` once the motor runs
at the frequency (0: stopped at midstroke), ``Offsets`` once the mean load with the wind on
and the wings parked is taken, ``Record`` once the averaging window is closed.
The state machine only sequences steps; it never waits or talks to hardware itself.

``apply`` is the one rule for what a step does to the sweep's record of the rig (``RigState``):
the step list (``trial_steps``), the estimates (``steps_time_s``, plan.estimate) and the state
machine (as each step is done) all go through it, so they cannot disagree.

A new step kind: its dataclass here (with ``state`` and ``time_s``), its case in ``apply`` if it
changes the rig, its place in ``trial_steps`` and its runner in ``rig_steps.RUNNERS``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional, Union

from flap_common.window import wingbeats_needed, window_margin_s

from flap_sweep.plan import Plan
from flap_sweep.spec import TrialSpec


@dataclass(frozen=True)
class SetRig:
    """Change the rig: wings on/off and body config (sim: DAQ params; real rig: the operator)."""
    body_config: str
    wings_attached: bool

    state = 'RIG_CHANGE'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        return plan.estimate.overhead_s + plan.estimate.rig_change_s


@dataclass(frozen=True)
class SetWind:
    wind_speed_mps: float

    state = 'SET_WIND'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        e = plan.estimate
        return e.overhead_s + abs(self.wind_speed_mps - (rig.wind_speed_mps or 0.0)) / e.wind_ramp_mps_per_s


@dataclass(frozen=True)
class SetPitch:
    pitch_rad: float

    state = 'SET_PITCH'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        e = plan.estimate
        return e.overhead_s + abs(math.degrees(self.pitch_rad - (rig.pitch_rad or 0.0))) / e.pitch_rate_deg_per_s


@dataclass(frozen=True)
class SetWingbeat:
    frequency_hz: float      # 0 = stop at midstroke

    @property
    def state(self) -> str:
        return 'SPIN_DOWN' if self.frequency_hz == 0.0 else 'SPIN_UP'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        e = plan.estimate
        return e.overhead_s + abs(self.frequency_hz - (rig.frequency_hz or 0.0)) / e.wingbeat_ramp_hz_per_s


@dataclass(frozen=True)
class Settle:
    seconds: float
    what: str

    @property
    def state(self) -> str:
        return f'SETTLE_{self.what.upper()}'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        return self.seconds


@dataclass(frozen=True)
class Tare:
    when: str                # 'pre' | 'post'; done carries the offsets (6 floats) or None

    @property
    def state(self) -> str:
        return 'POST_TARE' if self.when == 'post' else 'TARE'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        return plan.estimate.overhead_s + plan.estimate.tare_s


@dataclass(frozen=True)
class Offsets:
    """Mean load over ``seconds`` with the wind on and the wings parked, before or after a
    trial's window (tare.drift_offsets: wind_on); done carries {'offsets', 'stamp_ns'}."""
    when: str                # 'before' | 'after'
    seconds: float

    @property
    def state(self) -> str:
        return f'OFFSETS_{self.when.upper()}'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        return plan.estimate.overhead_s + self.seconds


@dataclass(frozen=True)
class Record:
    """Open the window (START), close it (END) after the wingbeats / gliding duration."""
    spec: TrialSpec

    state = 'RECORD'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        return plan.estimate.overhead_s + record_time_s(self.spec)


@dataclass(frozen=True)
class MakeSafe:
    """Wings to zero now; the tunnel to 0 m/s too when ``wind_off``."""
    wind_off: bool
    reason: str

    state = 'MAKE_SAFE'

    def time_s(self, plan: Plan, rig: 'RigState') -> float:
        return plan.estimate.overhead_s


Step = Union[SetRig, SetWind, SetPitch, SetWingbeat, Settle, Tare, Offsets, Record, MakeSafe]
STEP_KINDS = (SetRig, SetWind, SetPitch, SetWingbeat, Settle, Tare, Offsets, Record, MakeSafe)


def state_name(step: Step) -> str:
    """The SweepStatus state string of a step (spin up / down and post-tare told apart)."""
    return step.state


@dataclass(frozen=True)
class RigState:
    """What the sweep knows the rig is set to; None = unknown (forces the step)."""
    body_config: Optional[str] = None
    wings_attached: Optional[bool] = None
    wind_speed_mps: Optional[float] = None
    pitch_rad: Optional[float] = None
    frequency_hz: Optional[float] = None
    tare_key: Optional[tuple] = None     # conditions of the last tare
    tared: bool = False                  # the tare is in force (tare.when: once; a suspend clears it)
    once_pitch_rad: Optional[float] = None   # where the once-tare was taken: a re-tare goes back there
    offsets_key: Optional[tuple] = None      # the last after-offsets still hold (nothing moved since)


UNKNOWN = RigState()


def tare_key(spec: TrialSpec) -> tuple:
    """The conditions a tare holds for: the rig and the angle (always wind off, wings still)."""
    return (spec.body_config, spec.wings_attached, spec.pitch_rad)


def model_tare_key(spec: TrialSpec, plan: Optional[Plan] = None) -> tuple:
    """tare.when model: a tare holds for one set, or with model_scope wind_speed for one
    (rig, U) block (the reference angle is the rig's own)."""
    if plan is not None and plan.tare.model_scope == 'wind_speed':
        return ('model', spec.body_config, spec.wings_attached, spec.wind_speed_mps)
    return ('model',) + tuple(spec.set_key())


def offsets_key(spec: TrialSpec) -> tuple:
    """The conditions a wind-on offset holds for (tare.share_offsets)."""
    return (spec.body_config, spec.wings_attached, spec.wind_speed_mps, spec.pitch_rad)


def trial_steps(plan: Plan, spec: TrialSpec, rig: RigState) -> tuple[list[Step], RigState]:
    """The steps of ``spec`` from rig state ``rig``, and the rig state after them (``apply``).

    Order: (rig change) -> set wind -> set pitch -> (tare) -> spin up -> settle -> record ->
    spin down -> (post-tare). A tare (always wind off) sets the pitch first, tares with the
    tunnel at 0 m/s, then brings the wind up. With tare.drift_offsets wind_on, offsets with the
    wind on and the wings parked are taken just before spin-up and after spin-down instead of a
    post-tare. A U = 0 trial never turns the fan on (no wind step, no wind settle once the fan
    is off). Steps whose target the rig already holds are left out.
    """
    steps: list[Step] = []
    s = plan.settle
    rig_change = rig.body_config != spec.body_config or rig.wings_attached != spec.wings_attached
    model = plan.tare.when == 'model'
    tare_needed = (plan.tare.when == 'every_trial'
                   or (plan.tare.when == 'new_angle' and rig.tare_key != tare_key(spec))
                   or (plan.tare.when == 'once' and not rig.tared)
                   # model: one tare per set, always at the rig configuration's reference angle
                   or (model and (not rig.tared or rig_change or rig.tare_key != model_tare_key(spec, plan))))

    def add(*new: Step) -> None:
        nonlocal rig
        for step in new:
            steps.append(step)
            rig = apply(rig, step, spec=spec, plan=plan)

    def wind(target: float) -> None:
        if rig.wind_speed_mps != target:
            add(SetWind(target), Settle(s.wind_s, 'wind'))

    def pitch(target: float) -> None:
        if rig.pitch_rad != target:
            add(SetPitch(target), Settle(s.pitch_s, 'pitch'))

    def wingbeat(target: float, settle: bool) -> None:
        if rig.frequency_hz != target:
            add(SetWingbeat(target))
            if settle:
                add(Settle(s.wingbeat_s, 'wingbeat'))

    if rig_change or tare_needed:
        wingbeat(0.0, settle=False)          # wings still before any swap or tare
    if rig_change:
        add(SetRig(spec.body_config, spec.wings_attached), Settle(s.rig_change_s, 'rig'))
    if tare_needed:
        wind(0.0)
        # tare.when once: a re-tare (after a suspend: the DAQ may have restarted and lost its
        # offsets) is taken where the first one was, so every trial keeps the same reference
        again = plan.tare.when in ('once', 'model') and rig.once_pitch_rad is not None
        pitch(rig.once_pitch_rad if again else spec.pitch_rad)
        add(Settle(s.tare_s, 'tare'), Tare('pre'))
    wind(spec.wind_speed_mps)
    pitch(spec.pitch_rad)
    wind_on_offsets = plan.tare.drift_offsets == 'wind_on'
    if wind_on_offsets:
        wingbeat(0.0, settle=False)
        if not (plan.tare.share_offsets and rig.offsets_key == offsets_key(spec)):
            add(Offsets('before', s.tare_s))
    wingbeat(spec.frequency_hz, settle=True)
    add(Record(spec))
    if wind_on_offsets:
        if rig.frequency_hz != 0.0:
            wingbeat(0.0, settle=False)
            add(Settle(s.wings_s, 'wings'))
        add(Offsets('after', s.tare_s))
    elif plan.tare.post_trial:
        wingbeat(0.0, settle=False)
        wind(0.0)
        add(Settle(s.tare_s, 'tare'), Tare('post'))
    elif plan.spin_down_between_trials:
        wingbeat(0.0, settle=False)
    return steps, rig


def final_steps(plan: Plan, rig: RigState) -> list[Step]:
    """After the last trial: wings still, and the wind off if the plan says so."""
    steps: list[Step] = []
    if rig.frequency_hz != 0.0:
        steps.append(SetWingbeat(0.0))
    if plan.wind_off_at_end and rig.wind_speed_mps != 0.0:
        steps.append(SetWind(0.0))
    return steps


def record_time_s(spec: TrialSpec) -> float:
    """Expected window length: up to one period to the first wingbeat, n more, and the margin."""
    if spec.gliding:
        return spec.duration_s
    return wingbeats_needed(spec.n_wingbeats) / spec.frequency_hz + window_margin_s(spec.frequency_hz)


def step_time_s(plan: Plan, step: Step, rig: RigState) -> float:
    """Estimated duration of ``step`` starting from ``rig`` (unknown values count from zero)."""
    return step.time_s(plan, rig)


def apply(rig: RigState, step: Step, spec: Optional[TrialSpec] = None,
          plan: Optional[Plan] = None) -> RigState:
    """The sweep's record of the rig after ``step`` is done, in trial ``spec`` of ``plan``.

    The one rule: the step list, the estimates and the state machine all use it. A tare holds
    for ``spec``'s conditions when taken at its angle (a once plan's re-tare is at its first
    tare's angle, not necessarily this trial's). A MAKE_SAFE forgets the pitch, the tare and
    (unless it turned the fan off) the wind: a suspend may mean a node restarted with its state
    lost, so they are commanded and tared again.
    """
    if rig.offsets_key is not None and not isinstance(step, (Offsets, Settle)) \
            and not (isinstance(step, SetWingbeat) and step.frequency_hz == 0.0):
        rig = replace(rig, offsets_key=None)     # anything that moves, tares or records
    if isinstance(step, Offsets) and step.when == 'after' and spec is not None:
        return replace(rig, offsets_key=offsets_key(spec))
    if isinstance(step, SetWind):
        return replace(rig, wind_speed_mps=step.wind_speed_mps)
    if isinstance(step, SetPitch):
        return replace(rig, pitch_rad=step.pitch_rad)
    if isinstance(step, SetWingbeat):
        return replace(rig, frequency_hz=step.frequency_hz)
    if isinstance(step, SetRig):
        model = plan is not None and plan.tare.when == 'model'
        return replace(rig, body_config=step.body_config, wings_attached=step.wings_attached, tare_key=None,
                       # a model tare's reference angle belongs to one rig configuration
                       **({'tared': False, 'once_pitch_rad': None} if model else {}))
    if isinstance(step, Tare):
        if plan is not None and plan.tare.when == 'model':
            ref = rig.once_pitch_rad if rig.once_pitch_rad is not None else rig.pitch_rad
            return replace(rig, tare_key=model_tare_key(spec, plan) if spec is not None and rig.pitch_rad == ref else None,
                           tared=True, once_pitch_rad=ref)
        at_spec = spec is not None and rig.pitch_rad == spec.pitch_rad
        once = plan is not None and plan.tare.when == 'once'
        return replace(rig, tare_key=tare_key(spec) if at_spec else None, tared=True,
                       once_pitch_rad=rig.pitch_rad if once else None)
    if isinstance(step, MakeSafe):
        return replace(rig, frequency_hz=0.0, wind_speed_mps=0.0 if step.wind_off else None,
                       pitch_rad=None, tare_key=None, tared=False)
    return rig


def steps_time_s(plan: Plan, steps: list[Step], rig: RigState, spec: Optional[TrialSpec] = None) -> float:
    """Estimated duration of ``steps`` run in order from ``rig`` [s]."""
    total = 0.0
    for step in steps:
        total += step.time_s(plan, rig)
        rig = apply(rig, step, spec=spec, plan=plan)
    return total


def estimate_duration_s(plan: Plan, trials: list[TrialSpec], rig: RigState = UNKNOWN,
                        include_final: bool = True) -> float:
    """Estimated time to run ``trials`` in order from ``rig`` [s]."""
    total = 0.0
    for spec in trials:
        steps, after = trial_steps(plan, spec, rig)
        total += steps_time_s(plan, steps, rig)
        rig = after
    if include_final:
        total += steps_time_s(plan, final_steps(plan, rig), rig)
    return total


def count_steps(plan: Plan, trials: list[TrialSpec], rig: RigState = UNKNOWN) -> dict[str, int]:
    """How many wind changes, pitch moves, wingbeat changes, tares and rig changes the run takes."""
    counts = {'SetWind': 0, 'SetPitch': 0, 'SetWingbeat': 0, 'Tare': 0, 'SetRig': 0, 'Record': 0}
    for spec in trials:
        steps, rig = trial_steps(plan, spec, rig)
        for step in steps:
            name = type(step).__name__
            if name in counts:
                counts[name] += 1
    for step in final_steps(plan, rig):
        counts[type(step).__name__] += 1
    return counts
