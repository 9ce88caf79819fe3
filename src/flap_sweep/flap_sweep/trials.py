"""Expansion of a plan into the ordered list of trials, with stable trial ids.

The matrix is the product of the plan's loops in ``plan.order``, less the ``exclude``d
conditions; an angle listed twice (``duplicate_angles: repeat``) is run again with ``-r2``
(``-r3``, ...) appended to its trial id, so both windows count in the analysis. A frequency
listed twice (``duplicate_frequencies: repeat``) is a replicate set, as the lab's "2 Hz v2":
its trials end in ``-v2`` (``-v3``, ...), and flap-analyze keeps it apart from the first run
(repeatability) instead of pooling it into that set.
"""
from __future__ import annotations

import itertools
import math
import re
from typing import Iterable

from flap_sweep import steps as st
from flap_sweep.plan import LOOPS, Plan, PlanError
from flap_analysis.phase_calibration import PHASE_CALIBRATION_PREFIX
from flap_sweep.spec import TrialSpec

__all__ = ['TrialSpec', 'count_changes', 'estimate_duration_s', 'expand', 'make_spec', 'repeat_and_replicate',
           'trial_id']


def trial_id(body_config: str, wings_attached: bool, wind_speed_mps: float, frequency_hz: float,
             pitch_rad: float, repeat: int = 1, replicate: int = 1) -> str:
    """A readable id that depends only on the trial's conditions (not on its place in the order);
    ``repeat`` >= 2 (an angle listed again) appends ``-r<repeat>``, ``replicate`` >= 2 (a
    frequency listed again) ``-v<replicate>``."""
    wings = 'wings' if wings_attached else 'body'
    deg = round(math.degrees(pitch_rad), 3) + 0.0   # + 0.0 turns -0.0 into 0.0
    base = f'{body_config}-{wings}-U{wind_speed_mps:.2f}-f{frequency_hz:.2f}-a{deg:+07.3f}'
    base = base if repeat <= 1 else f'{base}-r{repeat}'
    return base if replicate <= 1 else f'{base}-v{replicate}'


_SUFFIX = re.compile(r'(?:-r(\d+))?(?:-v(\d+))?$')


def repeat_and_replicate(trial_id_: str) -> tuple[int, int]:
    """(angle repeat, frequency replicate) of a trial id of :func:`trial_id` (1 when absent)."""
    m = _SUFFIX.search(trial_id_)
    return int(m.group(1) or 1), int(m.group(2) or 1)


def make_spec(plan: Plan, body_config: str, wings_attached: bool, wind_speed_mps: float,
              frequency_hz: float, pitch_rad: float, repeat: int = 1, replicate: int = 1) -> TrialSpec:
    gliding = frequency_hz == 0.0
    return TrialSpec(
        trial_id=trial_id(body_config, wings_attached, wind_speed_mps, frequency_hz, pitch_rad, repeat,
                          replicate),
        body_config=body_config, wings_attached=wings_attached, wind_speed_mps=wind_speed_mps,
        frequency_hz=frequency_hz, pitch_rad=pitch_rad,
        n_wingbeats=plan.n_wingbeats_at(frequency_hz),
        duration_s=plan.gliding_window_s if gliding else 0.0)


def expand(plan: Plan) -> list[TrialSpec]:
    """All trials of ``plan`` in run order (``plan.order`` lists the loops outermost first)."""
    # the angle loop runs over (angle, occurrence) so a repeated angle keeps its own id
    occurrences: dict[float, int] = {}
    angle_items = []
    for a in plan.angles_rad:
        occurrences[a] = occurrences.get(a, 0) + 1
        angle_items.append((a, occurrences[a]))
    freq_seen: dict[float, int] = {}
    freq_items = []
    for f in plan.frequencies_hz:          # (frequency, replicate): a frequency listed again is -v2
        freq_seen[f] = freq_seen.get(f, 0) + 1
        freq_items.append((f, freq_seen[f]))
    values = {
        'body_config': plan.body_configs,
        'wings': plan.wings,
        'wind_speed': plan.wind_speeds_mps,
        'frequency': freq_items,
        'angle': angle_items,
    }
    loops = [list(values[loop]) for loop in plan.order]
    combos = _serpentine(loops) if plan.serpentine else itertools.product(*loops)
    pos = {loop: plan.order.index(loop) for loop in LOOPS}
    used = [0] * len(plan.exclude)
    trials: list[TrialSpec] = []
    for combo in combos:
        body, wings, u = combo[pos['body_config']], combo[pos['wings']], combo[pos['wind_speed']]
        f, replicate = combo[pos['frequency']]
        angle, repeat = combo[pos['angle']]
        hit = False
        for i, ex in enumerate(plan.exclude):
            if ex.matches(body, wings, u, f, angle, replicate):
                used[i] += 1
                hit = True
        if not hit:
            trials.append(make_spec(plan, body, wings, u, f, angle, repeat, replicate))
    problems = [f'exclude[{i}]: matches no trial of the matrix (a typo? values must be listed '
                'exactly as in the plan\'s loops)' for i, n in enumerate(used) if n == 0]
    seen: set[str] = set()
    for t in trials:
        if t.trial_id in seen:
            problems.append(f'angles_deg: two angles round to the same trial id {t.trial_id!r}; '
                            'keep angles at least 0.001 deg apart')
        seen.add(t.trial_id)
    if not trials:
        problems.append('exclude: every trial of the matrix is excluded')
    if problems:
        raise PlanError(sorted(set(problems)))
    if plan.phase_calibration is not None:
        trials.insert(0, calibration_spec(plan))
    return trials


def calibration_spec(plan: Plan) -> TrialSpec:
    """The plan's phase calibration trial: wind off, wings on, flapping; its id starts with
    PHASE_CALIBRATION_PREFIX so the analysis knows it for what it is."""
    cal = plan.phase_calibration
    body = cal.body_config or plan.body_configs[0]
    return TrialSpec(
        trial_id=PHASE_CALIBRATION_PREFIX + trial_id(body, True, 0.0, cal.wingbeat_hz, cal.angle_rad),
        body_config=body, wings_attached=True, wind_speed_mps=0.0, frequency_hz=cal.wingbeat_hz,
        pitch_rad=cal.angle_rad, n_wingbeats=cal.wingbeats, duration_s=0.0)


def _serpentine(loops: list[list]) -> list[tuple]:
    """The product of ``loops`` in reflected (boustrophedon) order: every other pass of a loop
    runs its inner loops backwards, so consecutive trials across a boundary share the inner
    values (no wingbeat change, no pitch move where a plain product would have one)."""
    if not loops:
        return [()]
    inner = _serpentine(loops[1:])
    out: list[tuple] = []
    for i, value in enumerate(loops[0]):
        out.extend((value, *tail) for tail in (inner if i % 2 == 0 else inner[::-1]))
    return out


def count_changes(trials: Iterable[TrialSpec]) -> dict[str, int]:
    """How often the wind speed, the wings and the body change along the run order."""
    changes = {'wind_speed': 0, 'wings': 0, 'body_config': 0}
    prev = None
    for t in trials:
        if prev is not None:
            changes['wind_speed'] += t.wind_speed_mps != prev.wind_speed_mps
            changes['wings'] += t.wings_attached != prev.wings_attached
            changes['body_config'] += t.body_config != prev.body_config
        prev = t
    return changes


def estimate_duration_s(plan: Plan, trials: list[TrialSpec]) -> float:
    """Estimated time to run ``trials`` in order from an unknown rig state [s] (see steps.py)."""
    return st.estimate_duration_s(plan, trials)
