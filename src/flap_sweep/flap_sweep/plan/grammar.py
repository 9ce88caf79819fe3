"""Sweep plan: the YAML file an experimenter writes, parsed and validated as a whole.

Angles are degrees in the file (as the paper reports them) and radians everywhere after
``load_plan``. Validation collects every problem with its key path before anything moves:
``PlanError.problems`` is the full list. The matrix keys (angle lists, per-frequency
``n_wingbeats``, ``exclude``) are described in matrix.py; src/flap_sweep/README.md has the
whole grammar.

A minimal plan (everything else has the paper's defaults)::

    name: my_sweep
    wind_speeds_mps: [0, 4.0]        # 0 = wind off (fan stays off; coefficients undefined)
    frequencies_hz: [0, 2.0]         # 0 = gliding (wings held at midstroke)
    angles_deg: {from: -16, to: 16, count: 49}
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
from typing import Any, Mapping

import yaml

from flap_common.rig import Rig

from . import matrix
from .checker import Checker
from .model import (DEFAULT_ORDER, DRIFT_CORRECTIONS, DRIFT_OFFSETS, DRIFT_POLICIES,
                    DUPLICATE_ANGLES, LOOPS, MAX_ABS_PITCH_DEG, MAX_FREQUENCY_HZ, MAX_PLAN_BYTES,
                    MAX_PLAN_VALUES, MAX_TRIALS, MAX_WIND_SPEED_MPS, MODEL_SCOPES, TARE_WHEN,
                    DriftPolicy, Estimate, PhaseCalibration, Plan, PlanError, Settle, StopRule,
                    Suspenders, TarePolicy)

_TOP_KEYS = {
    'name', 'body_configs', 'wings', 'wind_speeds_mps', 'frequencies_hz', 'angles_deg',
    'n_wingbeats', 'gliding_window_s', 'order', 'settle', 'tare', 'drift', 'suspenders',
    'estimate', 'rig', 'early_stop', 'spin_down_between_trials', 'serpentine', 'wind_off_at_end',
    'exclude', 'duplicate_angles', 'duplicate_frequencies', 'phase_calibration', 'stop',
}
PHASE_CALIBRATION_KEYS = {'wingbeat_hz', 'wingbeats', 'angle_deg', 'body_config'}


def _phase_calibration(c: Checker, data: Mapping, bodies: list) -> 'PhaseCalibration | None':
    """``phase_calibration: {wingbeat_hz, wingbeats, angle_deg, body_config}`` (all optional;
    ``true`` takes the defaults): one wind-off flapping trial with the wings on, run first."""
    value = data.get('phase_calibration')
    if value is None or value is False:
        return None
    if value is True:
        value = {}
    if not isinstance(value, Mapping):
        c.add('phase_calibration', f'must be true or a mapping of {sorted(PHASE_CALIBRATION_KEYS)}, got {value!r}')
        return None
    c.unknown_keys(value, PHASE_CALIBRATION_KEYS, 'phase_calibration.')
    d = PhaseCalibration()
    f = c.number(value, 'wingbeat_hz', d.wingbeat_hz, 'phase_calibration.', lo=0.0, hi=MAX_FREQUENCY_HZ,
                 lo_open=True)
    n = c.number(value, 'wingbeats', d.wingbeats, 'phase_calibration.', lo=8, hi=100000, integer=True)
    a = c.number(value, 'angle_deg', 0.0, 'phase_calibration.', lo=-MAX_ABS_PITCH_DEG, hi=MAX_ABS_PITCH_DEG)
    body = value.get('body_config')
    if body is not None and body not in bodies:
        c.add('phase_calibration.body_config', f'{body!r} is not one of the plan\'s body_configs {bodies}')
        body = None
    return PhaseCalibration(wingbeat_hz=float(f), wingbeats=int(n), angle_rad=math.radians(a), body_config=body)
_STOP_KEYS = {'se_cm', 'se_moment_nm', 'min_wingbeats', 'max_wingbeats', 'body_config', 'wings',
              'wind_speed_mps', 'frequency_hz'}


def _keys_as_text(value: Any) -> Any:
    """Mapping keys as text (n_wingbeats mixes 'default' with frequencies) so they sort."""
    if isinstance(value, Mapping):
        return {str(k): _keys_as_text(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_keys_as_text(v) for v in value]
    return value


def _digest(data: Mapping) -> str:
    text = json.dumps(_keys_as_text(data), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _tare(c: Checker, data: Mapping) -> TarePolicy:
    t = c.section(data, 'tare', set(TarePolicy.__dataclass_fields__))
    when = c.choice(t, 'when', 'new_angle', TARE_WHEN, 'tare.')
    offsets = c.choice(t, 'drift_offsets', 'wind_off', DRIFT_OFFSETS, 'tare.')
    # wind-on offsets replace the post-trial tare (that is their point: no fan ramp per trial)
    post = c.boolean(t, 'post_trial', when not in ('never', 'once') and offsets == 'wind_off', 'tare.')
    if when == 'never' and post:
        c.add('tare.post_trial', 'tare.when: never means no tare at all; remove post_trial or pick another tare.when')
    if when == 'model' and post:
        c.add('tare.post_trial', 'tare.when: model keeps one tare per set (the gravity model does the rest); '
                                 'a post-trial tare would replace it: remove post_trial')
    if when == 'once' and post:
        c.add('tare.post_trial', 'tare.when: once keeps the first tare for the whole run; a post-trial '
                                 'tare would replace it: remove post_trial or pick another tare.when')
    if offsets == 'wind_on' and post:
        c.add('tare.post_trial', 'drift_offsets: wind_on takes the after-trial offsets with the wind on; '
                                 'a post-trial tare (wind off) on top would ramp the fan twice per trial: '
                                 'set post_trial: false')
    scope = c.choice(t, 'model_scope', 'set', MODEL_SCOPES, 'tare.')
    if 'model_scope' in t and when != 'model':
        c.add('tare.model_scope', 'only with tare.when: model')
    share = c.boolean(t, 'share_offsets', False, 'tare.')
    if share and offsets != 'wind_on':
        c.add('tare.share_offsets', 'shares wind-on offsets between trials: needs tare.drift_offsets: wind_on')
    return TarePolicy(when=when, post_trial=post, drift_offsets=offsets, model_scope=scope, share_offsets=share)


def _drift(c: Checker, data: Mapping, tare: TarePolicy) -> DriftPolicy:
    d = c.section(data, 'drift', set(DriftPolicy.__dataclass_fields__))

    def optional(key: str):
        return c.number(d, key, None, 'drift.', lo=0.0, hi=1e3, lo_open=True) if key in d else None
    drift = DriftPolicy(max_force_n=c.number(d, 'max_force_n', 0.05, 'drift.', lo=0.0, hi=1e4, lo_open=True),
                        max_torque_nm=c.number(d, 'max_torque_nm', 0.005, 'drift.', lo=0.0, hi=1e3, lo_open=True),
                        max_dcm=optional('max_dcm'), max_dcl=optional('max_dcl'),
                        policy=c.choice(d, 'policy', 'repeat', DRIFT_POLICIES, 'drift.'),
                        max_repeats=c.number(d, 'max_repeats', 1, 'drift.', lo=0, hi=100, integer=True),
                        correct=c.choice(d, 'correct', 'none', DRIFT_CORRECTIONS, 'drift.'))
    if d and not tare.brackets_trials:
        c.add('drift', 'a drift check needs offsets before and after each trial: set '
                       'tare.post_trial: true or tare.drift_offsets: wind_on, or remove the drift section')
    return drift


def _stop(c: Checker, data: Mapping) -> tuple[StopRule, ...]:
    """``stop``: a rule mapping, or a list of them (the first matching a set wins)."""
    raw = data.get('stop')
    if raw is None:
        return ()
    items = [raw] if isinstance(raw, Mapping) else raw
    if not isinstance(items, list) or not items:
        c.add('stop', 'must be a mapping {se_cm, min_wingbeats, max_wingbeats} or a list of them')
        return ()
    rules = []
    for i, item in enumerate(items):
        path = 'stop.' if isinstance(raw, Mapping) else f'stop[{i}].'
        if not isinstance(item, Mapping):
            c.add(path.rstrip('.'), f'must be a mapping like {{se_cm: 0.002, min_wingbeats: 30, max_wingbeats: 180}}, got {item!r}')
            continue
        c.unknown_keys(item, _STOP_KEYS, path)
        se_cm = c.number(item, 'se_cm', 0.0, path, lo=0.0, hi=10.0, lo_open=True) if 'se_cm' in item else None
        se_m = (c.number(item, 'se_moment_nm', 0.0, path, lo=0.0, hi=100.0, lo_open=True)
                if 'se_moment_nm' in item else None)
        if se_cm is None and se_m is None:
            c.add(path + 'se_cm', 'a stopping rule needs its target: se_cm (C_M_LE) or se_moment_nm (N m)')
        lo = c.number(item, 'min_wingbeats', 30, path, lo=3, hi=100000, integer=True)
        hi = c.number(item, 'max_wingbeats', 180, path, lo=3, hi=100000, integer=True)
        if lo > hi:
            c.add(path + 'min_wingbeats', f'{lo} is more than max_wingbeats {hi}')
        wings = item.get('wings')
        if wings is not None and not isinstance(wings, bool):
            c.add(path + 'wings', f'must be true or false, got {wings!r}')
            wings = None
        body = item.get('body_config')
        if body is not None and not isinstance(body, str):
            c.add(path + 'body_config', f'must be a body config name, got {body!r}')
            body = None
        u = c.number(item, 'wind_speed_mps', 0.0, path, lo=0.0, hi=MAX_WIND_SPEED_MPS) if 'wind_speed_mps' in item else None
        f = c.number(item, 'frequency_hz', 0.0, path, lo=0.0, hi=MAX_FREQUENCY_HZ) if 'frequency_hz' in item else None
        rules.append(StopRule(se_cm=se_cm, se_moment_nm=se_m, min_wingbeats=int(lo), max_wingbeats=int(hi),
                              body_config=body, wings=wings, wind_speed_mps=u, frequency_hz=f))
    return tuple(rules)


def _check_model_tare(c: Checker, plan: Plan) -> None:
    """tare.when: model needs, per rig configuration, a wind-off still sweep to fit the model on."""
    if plan.tare.when != 'model':
        return
    from flap_sweep.trials import expand
    try:
        trials = expand(plan)
    except PlanError as exc:
        c.problems.extend(exc.problems)
        return
    sweeps: dict = {}
    for t in trials:
        if t.wind_off and t.gliding:
            sweeps.setdefault((t.body_config, t.wings_attached), set()).add(round(t.pitch_deg, 6))
    for body in plan.body_configs:
        for wings in plan.wings:
            angles = sweeps.get((body, wings), set())
            if len(angles) < 5 or max(angles) - min(angles) < 4.0:
                c.add('tare.when', f'model: {body} {"wings" if wings else "body-only"} needs a wind-off still '
                                   f'sweep (U = 0, f = 0) of at least 5 angles over >= 4 deg for its gravity '
                                   f'model, has {len(angles)}; add 0 to wind_speeds_mps and frequencies_hz '
                                   'or pick another tare.when')


def parse_plan(data: Any, source: str = 'plan') -> Plan:
    """Validate a plan mapping (parsed YAML); raise PlanError listing every problem."""
    c = Checker()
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
    dup_freqs = c.choice(data, 'duplicate_frequencies', 'error', DUPLICATE_ANGLES, '')
    freqs = c.number_list(data, 'frequencies_hz', 'frequencies_hz', 0.0, MAX_FREQUENCY_HZ, 'Hz',
                          unique=dup_freqs == 'error')
    duplicates = c.choice(data, 'duplicate_angles', 'error', DUPLICATE_ANGLES, '')
    angles_deg = matrix.angles(c, data, duplicates)
    n_wingbeats, by_hz = matrix.wingbeats(c, data, freqs)
    exclude = matrix.exclusions(c, data)
    gliding_s = c.number(data, 'gliding_window_s', 10.0, '', lo=0.0, hi=3600.0, lo_open=True)
    n_matrix = len(bodies) * len(wings) * len(winds) * len(freqs) * len(angles_deg)
    if n_matrix > MAX_TRIALS:    # counted from the loops' lengths, never by expanding them
        c.add('(matrix)', f'{len(bodies)} body configs x {len(wings)} wings x {len(winds)} wind speeds x '
                          f'{len(freqs)} frequencies x {len(angles_deg)} angles = {n_matrix} trials: '
                          f'more than {MAX_TRIALS}; split the sweep into several plans')

    order = data.get('order', list(DEFAULT_ORDER))
    if not isinstance(order, list) or sorted(map(str, order)) != sorted(LOOPS):
        c.add('order', f'must list each loop exactly once, outermost first: {list(LOOPS)}; got {order!r}')
        order = list(DEFAULT_ORDER)

    s = c.section(data, 'settle', set(Settle.__dataclass_fields__))
    settle = Settle(**{k: c.number(s, k, getattr(Settle(), k), 'settle.', lo=0.0, hi=3600.0)
                       for k in Settle.__dataclass_fields__})
    if 'wings_s' not in s:         # plans from before wings_s: the spin-down settle was tare_s
        settle = dataclasses.replace(settle, wings_s=settle.tare_s)
    tare = _tare(c, data)
    drift = _drift(c, data, tare)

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
    phase_cal = _phase_calibration(c, data, bodies)
    stop = _stop(c, data)

    if c.problems:
        raise PlanError(c.problems, source)
    plan = Plan(name=name, body_configs=tuple(bodies), wings=tuple(wings),
                wind_speeds_mps=tuple(winds), frequencies_hz=tuple(freqs),
                angles_rad=tuple(math.radians(a) for a in angles_deg),
                n_wingbeats=int(n_wingbeats), gliding_window_s=gliding_s, order=tuple(order),
                settle=settle, tare=tare, drift=drift, suspenders=suspenders, estimate=estimate,
                rig=rig, rig_sets_mounting=rig is not None and 'sensor_rpy_rad' in data['rig'],
                early_stop=early_stop, spin_down_between_trials=spin_down, serpentine=serpentine,
                wind_off_at_end=wind_off_at_end, digest=_digest(data), wingbeats_by_hz=by_hz,
                exclude=tuple(exclude), duplicate_angles=duplicates, duplicate_frequencies=dup_freqs,
                phase_calibration=phase_cal, stop=stop)
    _check_model_tare(c, plan)
    if c.problems:
        raise PlanError(c.problems, source)
    return plan


def _count_values(data: Any, limit: int) -> int:
    """How many values ``data`` holds with every alias followed (stops counting past ``limit``);
    a shared node is walked once, so this costs the document's size, not its expansion."""
    sizes: dict[int, int] = {}

    def size(value: Any) -> int:
        if isinstance(value, (Mapping, list)):
            key = id(value)
            if key not in sizes:
                sizes[key] = limit + 1      # a cycle (a recursive alias) counts as too many
                items = list(value.items()) if isinstance(value, Mapping) else value
                total = 1
                for item in items:
                    total += sum(size(v) for v in item) if isinstance(value, Mapping) else size(item)
                    if total > limit:
                        break
                sizes[key] = total
            return sizes[key]
        return 1
    return size(data)


def parse_plan_text(text: str, source: str = 'plan') -> Plan:
    """Parse YAML text, then validate (a YAML syntax error, a text of more than MAX_PLAN_BYTES
    or of more than MAX_PLAN_VALUES values once aliases are followed is a PlanError too)."""
    if not isinstance(text, str):
        raise PlanError([f'(text): a plan is YAML text, got {type(text).__name__}'], source)
    if len(text) > MAX_PLAN_BYTES:
        raise PlanError([f'(text): {len(text)} characters: more than {MAX_PLAN_BYTES}; '
                         'a plan is a page of YAML'], source)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise PlanError([f'(YAML): {exc}'.replace('\n', ' ')], source) from exc
    except RecursionError as exc:
        raise PlanError(['(YAML): nested too deeply'], source) from exc
    if _count_values(data, MAX_PLAN_VALUES) > MAX_PLAN_VALUES:
        raise PlanError([f'(YAML): more than {MAX_PLAN_VALUES} values once its aliases (*name) are '
                         'followed; write the plan out'], source)
    return parse_plan(data, source)


def read_plan_text(path: str) -> str:
    """A plan file's text (at most MAX_PLAN_BYTES + 1 characters are read); PlanError if it
    cannot be read or is not UTF-8. The client reads the file and sends the text: the sweep
    node never opens a path a goal names."""
    try:
        with open(path, encoding='utf-8') as fh:
            text = fh.read(MAX_PLAN_BYTES + 1)     # never more (/dev/zero is endless)
    except OSError as exc:
        raise PlanError([f'(file): cannot read {path}: {exc.strerror}'], path) from exc
    except UnicodeDecodeError as exc:
        raise PlanError([f'(file): {path} is not UTF-8 text: {exc.reason} at byte {exc.start}'], path) from exc
    return text


def load_plan(path: str) -> Plan:
    """Read and validate a plan file."""
    return parse_plan_text(read_plan_text(path), path)
