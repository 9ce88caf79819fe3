"""The validated plan: dataclasses in SI units and radians (the grammar lives in grammar.py)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

# The paper's rig limits (Table 1), re-exported for the plan's validator: nothing outside them
# is ever commanded.
from flap_common.limits import MAX_ABS_PITCH_DEG, MAX_FREQUENCY_HZ, MAX_WIND_SPEED_MPS  # noqa: F401
from flap_common.rig import Rig

# Bounds on what a plan may ask for, checked before anything is expanded: the paper's whole
# matrix is 14112 trials (several nights); a plan is a page of YAML.
MAX_TRIALS = 100_000
MAX_PLAN_BYTES = 1_000_000
MAX_PLAN_VALUES = 100_000     # YAML values after aliases are followed (an alias bomb is refused)

LOOPS = ('body_config', 'wings', 'wind_speed', 'angle', 'frequency')
DEFAULT_ORDER = ('body_config', 'wings', 'wind_speed', 'angle', 'frequency')
TARE_WHEN = ('new_angle', 'every_trial', 'once', 'never', 'model')
MODEL_SCOPES = ('set', 'wind_speed')
DRIFT_OFFSETS = ('wind_off', 'wind_on')
DRIFT_POLICIES = ('mark', 'repeat')
DRIFT_CORRECTIONS = ('none', 'linear')
DUPLICATE_ANGLES = ('error', 'repeat')


class PlanError(ValueError):
    """A plan that cannot run; ``problems`` lists every problem as 'key.path: what is wrong'."""

    def __init__(self, problems: list[str], source: str = 'plan') -> None:
        self.problems = list(problems)
        self.source = source
        lines = '\n'.join(f'  - {p}' for p in self.problems)
        super().__init__(f'{source}: {len(self.problems)} problem(s), nothing was moved:\n{lines}')


@dataclass(frozen=True)
class Settle:
    """Waits after each move before the next step [s]."""
    wind_s: float = 5.0          # after the tunnel reports its setpoint
    pitch_s: float = 2.0         # after the pitch arm reaches its angle
    wingbeat_s: float = 3.0      # after the wingbeat reaches its frequency, before the window
    tare_s: float = 1.0          # wings still, before a tare
    resume_s: float = 5.0        # after a suspender clears, before the trial is redone
    rig_change_s: float = 2.0    # after a rig change (wings on/off, body config)
    # wings still after a spin-down, before the wind-on after-offsets; not given in a plan: tare_s
    # (the lab's protocol waits its offset time, run_trials.m)
    wings_s: float = 1.0


@dataclass(frozen=True)
class TarePolicy:
    """When the F/T sensor is tared (always wings still and wind off: a tare in the wind would
    subtract the very load being measured; at each angle, since gravity's share changes).

    ``when``: ``new_angle`` (the paper: at each new angle / rig change), ``every_trial``,
    ``once`` (before the first trial of this run only: a wind-off mounting calibration keeps one
    gravity reference), ``never`` or ``model`` (issue 27: one tare per set, at the rig
    configuration's reference angle, its first; the gravity change with alpha is not tared
    away but subtracted offline from a gravity/mounting model fitted on the configuration's
    wind-off still sweep, flap_analysis.gravity_model). ``post_trial``: tare again after every trial (wind off) so the offsets before
    and after each trial bracket it and can be checked for drift. ``drift_offsets``: where the
    before/after offsets come from: ``wind_off`` (those tares) or ``wind_on`` (the lab's
    run_trials.m: the mean load with the wind on and the wings parked, just before spin-up and
    just after spin-down; no tare, no fan ramp per trial).
    """
    when: str = 'new_angle'
    post_trial: bool = True
    drift_offsets: str = 'wind_off'
    # issue 27: 'set' (a model tare per set) or 'wind_speed' (per rig and wind speed: the fan
    # leaves a speed only for the next one; the drift is then followed by the offsets' chain)
    model_scope: str = 'set'
    # wind-on offsets only: a trial's before-offsets are the previous trial's after-offsets when
    # nothing moved in between (same rig, U, alpha; wings parked): one offset, both roles
    share_offsets: bool = False

    @property
    def brackets_trials(self) -> bool:
        """True when every trial gets offsets before and after (a drift check is possible)."""
        return self.post_trial or self.drift_offsets == 'wind_on'


@dataclass(frozen=True)
class DriftPolicy:
    """Offsets after vs before a trial beyond a threshold mark the trial; ``repeat`` redoes it.

    Thresholds in N / N m always; in coefficient units (``max_dcm``: pitch moment about the
    leading edge, ``max_dcl``: lift, both at the trial's q) when given and the trial has wind.
    ``correct: linear``: the offline analysis removes the drift linearly in time between the
    before and the after offsets (flap_analysis.drift_correction).
    """
    max_force_n: float = 0.05
    max_torque_nm: float = 0.005
    max_dcm: Optional[float] = None
    max_dcl: Optional[float] = None
    policy: str = 'repeat'
    max_repeats: int = 1
    correct: str = 'none'


@dataclass(frozen=True)
class Suspenders:
    """Conditions that pause the sweep and make the rig safe until they clear."""
    wind_band_mps: float = 0.3       # |U - setpoint| beyond this while a trial holds the wind
    sensor_stale_s: float = 3.0      # no /ft/status (or not ok) for this long
    max_trips_per_trial: int = 3     # then the trial is given up as failed


@dataclass(frozen=True)
class Estimate:
    """Rig speeds used only to estimate the duration (the nodes' own ramps rule the real run)."""
    wind_ramp_mps_per_s: float = 0.5
    pitch_rate_deg_per_s: float = 5.0
    wingbeat_ramp_hz_per_s: float = 1.0
    tare_s: float = 1.0
    rig_change_s: float = 60.0       # an operator swapping wings / bodies (sim: ~1 s)
    overhead_s: float = 0.5          # service calls and messaging per step




@dataclass(frozen=True)
class PhaseCalibration:
    """A wind-off flapping trial (wings on) run first, tagged as the phase calibration: its
    inertial load gives the offset of the true top of stroke (flap-analyze --phase-calibration)."""
    wingbeat_hz: float = 4.0
    wingbeats: int = 40
    angle_rad: float = 0.0
    body_config: Optional[str] = None    # None: the plan's first body config


@dataclass(frozen=True)
class StopRule:
    """Stop a trial's window when its answer is known (issue 27; flap_analysis.stopping).

    The live reduction ends the window at the first whole wingbeat, from ``min_wingbeats`` on,
    where the SE of the running cycle-averaged C_M_LE (serial correlation accounted for) is at
    most ``se_cm``, and at ``max_wingbeats`` at the latest. ``se_moment_nm`` is the same target
    in N m (wind-off sets have no coefficient). The match keys (None: any) pick the sets a rule
    holds for; the first matching rule wins.
    """
    se_cm: Optional[float] = None
    se_moment_nm: Optional[float] = None
    min_wingbeats: int = 30
    max_wingbeats: int = 180
    body_config: Optional[str] = None
    wings: Optional[bool] = None
    wind_speed_mps: Optional[float] = None
    frequency_hz: Optional[float] = None

    def matches(self, spec) -> bool:
        return ((self.body_config is None or self.body_config == spec.body_config)
                and (self.wings is None or self.wings == spec.wings_attached)
                and (self.wind_speed_mps is None or self.wind_speed_mps == spec.wind_speed_mps)
                and (self.frequency_hz is None or self.frequency_hz == spec.frequency_hz))


@dataclass(frozen=True)
class Exclusion:
    """Trials matching every given condition are left out of the matrix (None: any value)."""
    body_config: Optional[str] = None
    wings: Optional[bool] = None
    wind_speed_mps: Optional[float] = None
    frequency_hz: Optional[float] = None
    angle_rad: Optional[float] = None
    reason: str = ''
    replicate: Optional[int] = None      # 1 = a frequency's first run, 2 = its repeat (-v2), ...

    def matches(self, body_config: str, wings: bool, wind_speed_mps: float, frequency_hz: float,
                pitch_rad: float, replicate: int = 1) -> bool:
        return ((self.replicate is None or self.replicate == replicate)
                and (self.body_config is None or self.body_config == body_config)
                and (self.wings is None or self.wings == wings)
                and (self.wind_speed_mps is None or self.wind_speed_mps == wind_speed_mps)
                and (self.frequency_hz is None or self.frequency_hz == frequency_hz)
                and (self.angle_rad is None or abs(self.angle_rad - pitch_rad) < 1e-9))


@dataclass(frozen=True)
class Plan:
    """A validated plan (SI units, radians)."""
    name: str
    body_configs: tuple[str, ...]
    wings: tuple[bool, ...]
    wind_speeds_mps: tuple[float, ...]
    frequencies_hz: tuple[float, ...]
    angles_rad: tuple[float, ...]        # run order; an angle listed twice is run twice (duplicate_angles: repeat)
    n_wingbeats: int = 180               # the default count; per frequency: n_wingbeats_at(f)
    gliding_window_s: float = 10.0
    order: tuple[str, ...] = DEFAULT_ORDER
    settle: Settle = field(default_factory=Settle)
    tare: TarePolicy = field(default_factory=TarePolicy)
    drift: DriftPolicy = field(default_factory=DriftPolicy)
    suspenders: Suspenders = field(default_factory=Suspenders)
    estimate: Estimate = field(default_factory=Estimate)
    rig: Optional[Rig] = None            # None: the paper defaults
    rig_sets_mounting: bool = False      # the plan's rig: gives sensor_rpy_rad (overrides the rig's config)
    early_stop: bool = False             # skip remaining angles once /analysis/stability says so
    spin_down_between_trials: bool = True
    serpentine: bool = False             # reverse the inner loops on every other pass
    wind_off_at_end: bool = True
    digest: str = ''                     # sha256 of the normalised plan, for the journal
    wingbeats_by_hz: tuple[tuple[float, int], ...] = ()   # (frequency, count) overriding n_wingbeats
    exclude: tuple[Exclusion, ...] = ()
    duplicate_angles: str = 'error'
    duplicate_frequencies: str = 'error'   # 'repeat': a frequency listed again is a replicate set (-v2)
    phase_calibration: Optional[PhaseCalibration] = None   # a calibration trial before the matrix
    stop: tuple[StopRule, ...] = ()        # stopping rules (issue 27); none: every window runs its count

    def stop_rule_for(self, spec) -> Optional[StopRule]:
        """The stopping rule of a flapping trial (None: gliding, or no rule matches)."""
        if spec.gliding:
            return None
        for rule in self.stop:
            if rule.matches(spec):
                return rule
        return None

    @property
    def rig_or_default(self) -> Rig:
        return self.rig or Rig()

    def n_wingbeats_at(self, frequency_hz: float) -> int:
        """Wingbeats to average at ``frequency_hz`` (0 for gliding)."""
        if frequency_hz == 0.0:
            return 0
        for f, n in self.wingbeats_by_hz:
            if f == frequency_hz:
                return n
        return self.n_wingbeats
