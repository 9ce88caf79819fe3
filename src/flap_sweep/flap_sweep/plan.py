"""Sweep plan: the YAML file an experimenter writes, parsed and validated as a whole.

Angles are degrees in the file (as the paper reports them) and radians everywhere after
``load_plan``. Validation collects every problem with its key path before anything moves:
``PlanError.problems`` is the full list.

A minimal plan (everything else has the paper's defaults)::

    name: my_sweep
    wind_speeds_mps: [4.0]
    frequencies_hz: [0, 2.0]         # 0 = gliding (wings held at midstroke)
    angles_deg: {from: -16, to: 16, count: 49}
"""
from __future__ import annotations

import difflib
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import yaml

from flap_common.rig import Rig

# Limits of the paper's rig (Table 1): nothing outside them is ever commanded.
MAX_WIND_SPEED_MPS = 6.0
MAX_FREQUENCY_HZ = 5.0
MAX_ABS_PITCH_DEG = 16.0

LOOPS = ('body_config', 'wings', 'wind_speed', 'angle', 'frequency')
DEFAULT_ORDER = ('body_config', 'wings', 'wind_speed', 'angle', 'frequency')
TARE_WHEN = ('new_angle', 'every_trial', 'never')
DRIFT_POLICIES = ('mark', 'repeat')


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


@dataclass(frozen=True)
class TarePolicy:
    """When the F/T sensor is tared (always wings still and wind off: a tare in the wind would
    subtract the very load being measured; at each angle, since gravity's share changes).

    ``when``: ``new_angle`` (the paper: at each new angle / rig change), ``every_trial`` or
    ``never``. ``post_trial``: tare again after every trial (wind off) so the offsets before
    and after each trial bracket it and can be checked for drift (the paper's protocol).
    """
    when: str = 'new_angle'
    post_trial: bool = True


@dataclass(frozen=True)
class DriftPolicy:
    """Offsets after vs before a trial beyond a threshold mark the trial; ``repeat`` redoes it."""
    max_force_n: float = 0.05
    max_torque_nm: float = 0.005
    policy: str = 'repeat'
    max_repeats: int = 1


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
class Plan:
    """A validated plan (SI units, radians)."""
    name: str
    body_configs: tuple[str, ...]
    wings: tuple[bool, ...]
    wind_speeds_mps: tuple[float, ...]
    frequencies_hz: tuple[float, ...]
    angles_rad: tuple[float, ...]
    n_wingbeats: int = 180
    gliding_window_s: float = 10.0
    order: tuple[str, ...] = DEFAULT_ORDER
    settle: Settle = field(default_factory=Settle)
    tare: TarePolicy = field(default_factory=TarePolicy)
    drift: DriftPolicy = field(default_factory=DriftPolicy)
    suspenders: Suspenders = field(default_factory=Suspenders)
    estimate: Estimate = field(default_factory=Estimate)
    rig: Optional[Rig] = None            # None: the paper defaults
    early_stop: bool = False             # skip remaining angles once /analysis/stability says so
    spin_down_between_trials: bool = True
    serpentine: bool = False             # reverse the inner loops on every other pass
    wind_off_at_end: bool = True
    digest: str = ''                     # sha256 of the normalised plan, for the journal

    @property
    def rig_or_default(self) -> Rig:
        return self.rig or Rig()


# ----------------------------------------------------------------------------- parsing

_TOP_KEYS = {
    'name', 'body_configs', 'wings', 'wind_speeds_mps', 'frequencies_hz', 'angles_deg',
    'n_wingbeats', 'gliding_window_s', 'order', 'settle', 'tare', 'drift', 'suspenders',
    'estimate', 'rig', 'early_stop', 'spin_down_between_trials', 'serpentine', 'wind_off_at_end',
}


class _Checker:
    """Collects problems with key paths instead of stopping at the first."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, path: str, message: str) -> None:
        self.problems.append(f'{path}: {message}')

    def number(self, data: Mapping, key: str, default: float, path: str, *, lo: float = -math.inf,
               hi: float = math.inf, lo_open: bool = False, integer: bool = False) -> float:
        p = f'{path}{key}'
        if key not in data:
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.add(p, f'must be a number, got {value!r}')
            return default
        if integer and int(value) != value:
            self.add(p, f'must be a whole number, got {value!r}')
            return default
        if not math.isfinite(value):
            self.add(p, f'must be finite, got {value!r}')
            return default
        if value < lo or value > hi or (lo_open and value == lo):
            lo_s = f'({lo}' if lo_open else f'[{lo}'
            self.add(p, f'{value!r} is outside {lo_s}, {hi}]')
            return default
        return int(value) if integer else float(value)

    def boolean(self, data: Mapping, key: str, default: bool, path: str) -> bool:
        if key not in data:
            return default
        value = data[key]
        if not isinstance(value, bool):
            self.add(f'{path}{key}', f'must be true or false, got {value!r}')
            return default
        return value

    def choice(self, data: Mapping, key: str, default: str, choices: tuple[str, ...], path: str) -> str:
        if key not in data:
            return default
        value = data[key]
        if value not in choices:
            self.add(f'{path}{key}', f'{value!r} is not one of {list(choices)}')
            return default
        return value

    def section(self, data: Mapping, key: str, known: set[str]) -> Mapping:
        value = data.get(key, {})
        if value is None:
            return {}
        if not isinstance(value, Mapping):
            self.add(key, f'must be a mapping of {sorted(known)}, got {value!r}')
            return {}
        for unknown in sorted(set(value) - known, key=str):
            close = difflib.get_close_matches(str(unknown), sorted(known), n=1)
            hint = f'did you mean {close[0]!r}? ' if close else ''
            self.add(f'{key}.{unknown}', f'unknown key; {hint}known keys are {sorted(known)}')
        return value

    def number_list(self, data: Mapping, key: str, path: str, lo: float, hi: float,
                    unit: str) -> list[float]:
        if key not in data:
            self.add(path, f'missing: give a list of values in {unit}')
            return []
        value = data[key]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value]
        if not isinstance(value, list) or not value:
            self.add(path, f'must be a non-empty list of numbers in {unit}, got {value!r}')
            return []
        out: list[float] = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                self.add(f'{path}[{i}]', f'must be a finite number in {unit}, got {v!r}')
            elif not lo <= v <= hi:
                self.add(f'{path}[{i}]', f'{v!r} {unit} is outside the rig limits [{lo}, {hi}] {unit}')
            else:
                out.append(float(v))
        self.unique(out, path, unit)
        return out

    def unique(self, values: list, path: str, unit: str = '') -> None:
        seen = set()
        for v in values:
            if v in seen:
                self.add(path, f'{v!r} {unit} is listed twice'.replace('  ', ' '))
            seen.add(v)


def _angles(c: _Checker, data: Mapping) -> list[float]:
    """angles_deg: a list, or {from, to, count} (inclusive, evenly spaced)."""
    value = data.get('angles_deg')
    if isinstance(value, Mapping):
        known = {'from', 'to', 'count'}
        for unknown in sorted(set(value) - known, key=str):
            c.add(f'angles_deg.{unknown}', f'unknown key; a range is {{from, to, count}}')
        missing = [k for k in ('from', 'to', 'count') if k not in value]
        if missing:
            c.add('angles_deg', f'a range needs from, to and count; missing {missing}')
            return []
        n_before = len(c.problems)
        lo = c.number(value, 'from', 0.0, 'angles_deg.', lo=-MAX_ABS_PITCH_DEG, hi=MAX_ABS_PITCH_DEG)
        hi = c.number(value, 'to', 0.0, 'angles_deg.', lo=-MAX_ABS_PITCH_DEG, hi=MAX_ABS_PITCH_DEG)
        count = c.number(value, 'count', 1, 'angles_deg.', lo=1, hi=10000, integer=True)
        if len(c.problems) > n_before:
            return []
        if count == 1:
            if lo != hi:
                c.add('angles_deg.count', 'count 1 needs from == to')
                return []
            return [lo]
        if lo == hi:
            c.add('angles_deg', 'from == to with count > 1 repeats one angle')
            return []
        return [round(lo + (hi - lo) * i / (count - 1), 9) for i in range(int(count))]
    return c.number_list(data, 'angles_deg', 'angles_deg', -MAX_ABS_PITCH_DEG, MAX_ABS_PITCH_DEG, 'deg')


def _digest(data: Mapping) -> str:
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def parse_plan(data: Any, source: str = 'plan') -> Plan:
    """Validate a plan mapping (parsed YAML); raise PlanError listing every problem."""
    c = _Checker()
    if not isinstance(data, Mapping):
        raise PlanError([f'(top level): a plan must be a YAML mapping, got {type(data).__name__}'], source)
    for unknown in sorted(set(data) - _TOP_KEYS, key=str):
        close = difflib.get_close_matches(str(unknown), sorted(_TOP_KEYS), n=1)
        hint = f'did you mean {close[0]!r}? ' if close else ''
        c.add(str(unknown), f'unknown key; {hint}known keys are {sorted(_TOP_KEYS)}')

    name = data.get('name', 'sweep')
    if not isinstance(name, str) or not name or not all(ch.isalnum() or ch in '-_.' for ch in name):
        c.add('name', f'must be a non-empty word of letters, digits, - _ . (it names the journal), got {name!r}')
        name = 'sweep'

    bodies = data.get('body_configs', ['half'])
    if isinstance(bodies, str):
        bodies = [bodies]
    if not isinstance(bodies, list) or not bodies:
        c.add('body_configs', f'must be a non-empty list of names like [half, full, tail], got {bodies!r}')
        bodies = []
    else:
        for i, b in enumerate(bodies):
            if not isinstance(b, str) or not b or not all(ch.isalnum() or ch in '-_' for ch in b):
                c.add(f'body_configs[{i}]', f'must be a word like half, full, tail; got {b!r}')
        bodies = [b for b in bodies if isinstance(b, str)]
        c.unique(bodies, 'body_configs')

    wings = data.get('wings', [True, False])
    if isinstance(wings, bool):
        wings = [wings]
    if not isinstance(wings, list) or not wings or not all(isinstance(w, bool) for w in wings):
        c.add('wings', f'must be a list of true (wings attached) / false (body-only replicate), got {wings!r}')
        wings = []
    else:
        c.unique(wings, 'wings')

    winds = c.number_list(data, 'wind_speeds_mps', 'wind_speeds_mps', 0.0, MAX_WIND_SPEED_MPS, 'm/s')
    freqs = c.number_list(data, 'frequencies_hz', 'frequencies_hz', 0.0, MAX_FREQUENCY_HZ, 'Hz')
    angles_deg = _angles(c, data)
    c.unique(angles_deg, 'angles_deg', 'deg')

    n_wingbeats = c.number(data, 'n_wingbeats', 180, '', lo=1, hi=100000, integer=True)
    gliding_s = c.number(data, 'gliding_window_s', 10.0, '', lo=0.0, hi=3600.0, lo_open=True)

    order = data.get('order', list(DEFAULT_ORDER))
    if not isinstance(order, list) or sorted(map(str, order)) != sorted(LOOPS):
        c.add('order', f'must list each loop exactly once, outermost first: {list(LOOPS)}; got {order!r}')
        order = list(DEFAULT_ORDER)

    s = c.section(data, 'settle', set(Settle.__dataclass_fields__))
    settle = Settle(**{k: c.number(s, k, getattr(Settle(), k), 'settle.', lo=0.0, hi=3600.0)
                       for k in Settle.__dataclass_fields__})

    t = c.section(data, 'tare', set(TarePolicy.__dataclass_fields__))
    when = c.choice(t, 'when', 'new_angle', TARE_WHEN, 'tare.')
    tare = TarePolicy(when=when, post_trial=c.boolean(t, 'post_trial', when != 'never', 'tare.'))
    if when == 'never' and tare.post_trial:
        c.add('tare.post_trial', 'tare.when: never means no tare at all; remove post_trial or pick another tare.when')

    d = c.section(data, 'drift', set(DriftPolicy.__dataclass_fields__))
    drift = DriftPolicy(max_force_n=c.number(d, 'max_force_n', 0.05, 'drift.', lo=0.0, hi=1e4, lo_open=True),
                        max_torque_nm=c.number(d, 'max_torque_nm', 0.005, 'drift.', lo=0.0, hi=1e3, lo_open=True),
                        policy=c.choice(d, 'policy', 'repeat', DRIFT_POLICIES, 'drift.'),
                        max_repeats=c.number(d, 'max_repeats', 1, 'drift.', lo=0, hi=100, integer=True))
    if d and not tare.post_trial:
        c.add('drift', 'a drift check needs offsets before and after each trial: '
                       'set tare.post_trial: true, or remove the drift section')

    u = c.section(data, 'suspenders', set(Suspenders.__dataclass_fields__))
    suspenders = Suspenders(
        wind_band_mps=c.number(u, 'wind_band_mps', 0.3, 'suspenders.', lo=0.0, hi=MAX_WIND_SPEED_MPS, lo_open=True),
        sensor_stale_s=c.number(u, 'sensor_stale_s', 3.0, 'suspenders.', lo=0.0, hi=600.0, lo_open=True),
        max_trips_per_trial=c.number(u, 'max_trips_per_trial', 3, 'suspenders.', lo=1, hi=1000, integer=True))

    e = c.section(data, 'estimate', set(Estimate.__dataclass_fields__))
    est_default = Estimate()
    estimate = Estimate(**{k: c.number(e, k, getattr(est_default, k), 'estimate.', lo=0.0, hi=1e5,
                                       lo_open=k.endswith('_per_s'))
                           for k in Estimate.__dataclass_fields__})

    rig = None
    if data.get('rig') is not None:
        r = data['rig']
        if not isinstance(r, Mapping):
            c.add('rig', 'must be a mapping of rig fields (chord_m, span_m, ...)')
        else:
            try:
                rig = Rig.from_mapping(r)
            except (TypeError, ValueError) as exc:
                c.add('rig', str(exc))

    early_stop = c.boolean(data, 'early_stop', False, '')
    spin_down = c.boolean(data, 'spin_down_between_trials', True, '')
    serpentine = c.boolean(data, 'serpentine', False, '')
    wind_off_at_end = c.boolean(data, 'wind_off_at_end', True, '')

    if c.problems:
        raise PlanError(c.problems, source)
    return Plan(name=name, body_configs=tuple(bodies), wings=tuple(wings),
                wind_speeds_mps=tuple(winds), frequencies_hz=tuple(freqs),
                angles_rad=tuple(math.radians(a) for a in angles_deg),
                n_wingbeats=int(n_wingbeats), gliding_window_s=gliding_s, order=tuple(order),
                settle=settle, tare=tare, drift=drift, suspenders=suspenders, estimate=estimate,
                rig=rig, early_stop=early_stop, spin_down_between_trials=spin_down, serpentine=serpentine,
                wind_off_at_end=wind_off_at_end, digest=_digest(data))


def parse_plan_text(text: str, source: str = 'plan') -> Plan:
    """Parse YAML text, then validate (a YAML syntax error is a PlanError too)."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise PlanError([f'(YAML): {exc}'.replace('\n', ' ')], source) from exc
    return parse_plan(data, source)


def load_plan(path: str) -> Plan:
    """Read and validate a plan file."""
    try:
        with open(path, encoding='utf-8') as fh:
            text = fh.read()
    except OSError as exc:
        raise PlanError([f'(file): cannot read {path}: {exc.strerror}'], path) from exc
    return parse_plan_text(text, path)
