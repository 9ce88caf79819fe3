"""The test-matrix part of the grammar: angle lists, per-frequency wingbeat counts, exclusions.

``angles_deg`` is a list of items run in the order given; an item is an angle, or a range
``{from, to, count}`` (inclusive, evenly spaced) or ``{from, to, step}`` (MATLAB's
``from:step:to``: from, from+step, ... up to ``to``). The lab's 49 angles are
``[{from: -16, to: -12, step: 1.5}, {from: -12, to: -8, step: 1}, ...]``. A single range may
stand without the list. An angle that comes out twice (ranges sharing an end point) is an error
unless ``duplicate_angles: repeat``: then it is run again, as the lab's matrix does.

``n_wingbeats`` is a count for every flapping frequency, or a mapping
``{default: 180, slow: 12, slow_max_hz: 0.5, <frequency>: <count>, ...}`` (the lab's
get_sampling_info.m: 12 wingbeats at f <= 0.5 Hz, 180 above); a frequency named explicitly
wins over ``slow``, which wins over ``default``.

``exclude`` lists conditions to leave out of the full product, each a mapping of any of
``wind_speed_mps, frequency_hz, body_config, wings, angle_deg`` plus an optional ``reason``;
every exclusion must match at least one trial (a typo would otherwise exclude nothing).
``replicate: 2`` matches only the repeat of a frequency listed twice (``duplicate_frequencies:
repeat``; 1 only its first run).
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Optional

from .checker import Checker
from .model import MAX_ABS_PITCH_DEG, Exclusion

RANGE_KEYS = {'from', 'to', 'count', 'step'}
MAX_ANGLES = 10000


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _range(c: Checker, value: Mapping, path: str) -> list[float]:
    c.unknown_keys(value, RANGE_KEYS, f'{path}.')
    if 'count' in value and 'step' in value:
        c.add(f'{path}.step', 'give count or step, not both')
        value = {k: v for k, v in value.items() if k != 'step'}
    missing = [k for k in ('from', 'to') if k not in value]
    if missing or not ({'count', 'step'} & set(value)):
        c.add(path, f'a range needs from, to and count (or step); missing '
                    f'{missing + ([] if {"count", "step"} & set(value) else ["count"])}')
        return []
    n_before = len(c.problems)
    lim = MAX_ABS_PITCH_DEG
    lo = c.number(value, 'from', 0.0, f'{path}.', lo=-lim, hi=lim)
    hi = c.number(value, 'to', 0.0, f'{path}.', lo=-lim, hi=lim)
    if 'step' in value:
        step = c.number(value, 'step', 1.0, f'{path}.', lo=0.0, hi=2 * lim, lo_open=True)
        if len(c.problems) > n_before:
            return []
        sign = 1.0 if hi >= lo else -1.0
        n = int(math.floor(abs(hi - lo) / step + 1e-9)) + 1
        if n > MAX_ANGLES:    # counted before anything is expanded (step: 1e-9 is 3.2e10 angles)
            c.add(f'{path}.step', f'{step!r} deg from {lo!r} to {hi!r} is {n} angles: more than '
                                  f'{MAX_ANGLES}; use a larger step')
            return []
        return [round(lo + sign * step * i, 9) for i in range(n)]
    count = c.number(value, 'count', 1, f'{path}.', lo=1, hi=MAX_ANGLES, integer=True)
    if len(c.problems) > n_before:
        return []
    if count == 1:
        if lo != hi:
            c.add(f'{path}.count', 'count 1 needs from == to')
            return []
        return [lo]
    if lo == hi:
        c.add(path, 'from == to with count > 1 repeats one angle')
        return []
    return [round(lo + (hi - lo) * i / (count - 1), 9) for i in range(int(count))]


def angles(c: Checker, data: Mapping, duplicates: str) -> list[float]:
    """angles_deg in run order [deg]; see the module docstring."""
    if 'angles_deg' not in data:
        c.add('angles_deg', 'missing: give a list of angles in deg (numbers and/or {from, to, count|step})')
        return []
    value = data['angles_deg']
    if isinstance(value, Mapping):
        out = _range(c, value, 'angles_deg')
    else:
        items = [value] if _is_number(value) else value
        if not isinstance(items, list) or not items:
            c.add('angles_deg', f'must be a non-empty list of angles in deg or ranges, got {value!r}')
            return []
        out = []
        for i, v in enumerate(items):
            if len(out) > MAX_ANGLES:
                break
            if isinstance(v, Mapping):
                out.extend(_range(c, v, f'angles_deg[{i}]'))
            elif not _is_number(v):
                c.add(f'angles_deg[{i}]', f'must be a finite number in deg or a range, got {v!r}')
            elif abs(v) > MAX_ABS_PITCH_DEG:
                c.add(f'angles_deg[{i}]', f'{v!r} deg is outside the rig limits '
                                          f'[{-MAX_ABS_PITCH_DEG}, {MAX_ABS_PITCH_DEG}] deg')
            else:
                out.append(float(v))
    if len(out) > MAX_ANGLES:
        c.add('angles_deg', f'more than {MAX_ANGLES} angles: split the sweep into several plans')
        return []
    if duplicates == 'error':
        seen: set[float] = set()
        for a in out:
            if a in seen:
                c.add('angles_deg', f'{a!r} deg is listed twice (set duplicate_angles: repeat to run '
                                    'it again, as the lab\'s matrix does)')
            seen.add(a)
    return out


def wingbeats(c: Checker, data: Mapping, freqs: list[float]) -> tuple[int, tuple[tuple[float, int], ...]]:
    """(default count, ((frequency, count), ...)) from n_wingbeats; see the module docstring."""
    value = data.get('n_wingbeats', 180)
    if not isinstance(value, Mapping):
        n = c.number({'n_wingbeats': value}, 'n_wingbeats', 180, '', lo=1, hi=100000, integer=True)
        return int(n), ()
    special = {'default', 'slow', 'slow_max_hz'}
    default = int(c.number(value, 'default', 180, 'n_wingbeats.', lo=1, hi=100000, integer=True))
    slow: Optional[int] = None
    if ('slow' in value) != ('slow_max_hz' in value):
        c.add('n_wingbeats', 'slow and slow_max_hz go together (count at f <= slow_max_hz)')
    elif 'slow' in value:
        slow = int(c.number(value, 'slow', 12, 'n_wingbeats.', lo=1, hi=100000, integer=True))
        slow_max = c.number(value, 'slow_max_hz', 0.5, 'n_wingbeats.', lo=0.0, hi=1e3, lo_open=True)
    by_hz: dict[float, int] = {}
    for key, n in value.items():
        if key in special:
            continue
        if not _is_number(key):
            c.add(f'n_wingbeats.{key}', f'unknown key; use default, slow, slow_max_hz or a '
                                        f'frequency of frequencies_hz {freqs}')
            continue
        if float(key) not in freqs or key == 0:
            c.add(f'n_wingbeats.{key}', f'{key!r} Hz is not a flapping frequency of this plan {freqs}')
            continue
        by_hz[float(key)] = int(c.number({'n': n}, 'n', default, f'n_wingbeats.{key}:', lo=1,
                                         hi=100000, integer=True))
    if slow is not None:
        for f in freqs:
            if 0 < f <= slow_max and f not in by_hz:
                by_hz[f] = slow
    return default, tuple(sorted(by_hz.items()))


EXCLUDE_KEYS = {'wind_speed_mps', 'frequency_hz', 'body_config', 'wings', 'angle_deg', 'replicate',
                'reason'}


def exclusions(c: Checker, data: Mapping) -> list[Exclusion]:
    """The ``exclude`` list (matching is checked against the matrix in trials.expand)."""
    value = data.get('exclude') or []
    if not isinstance(value, list):
        c.add('exclude', f'must be a list of conditions like {{wind_speed_mps: 6, frequency_hz: 5}}, '
                         f'got {value!r}')
        return []
    out = []
    for i, item in enumerate(value):
        path = f'exclude[{i}]'
        if not isinstance(item, Mapping) or not (set(item) - {'reason'}):
            c.add(path, f'must be a mapping of at least one of {sorted(EXCLUDE_KEYS - {"reason"})}, '
                        f'got {item!r}')
            continue
        c.unknown_keys(item, EXCLUDE_KEYS, f'{path}.')
        n_before = len(c.problems)
        u = c.number(item, 'wind_speed_mps', math.nan, f'{path}.') if 'wind_speed_mps' in item else None
        f = c.number(item, 'frequency_hz', math.nan, f'{path}.') if 'frequency_hz' in item else None
        a = c.number(item, 'angle_deg', math.nan, f'{path}.') if 'angle_deg' in item else None
        w = c.boolean(item, 'wings', True, f'{path}.') if 'wings' in item else None
        rep = c.number(item, 'replicate', 1, f'{path}.', lo=1, hi=100, integer=True) if 'replicate' in item else None
        b = item.get('body_config')
        if b is not None and not isinstance(b, str):
            c.add(f'{path}.body_config', f'must be a body config name, got {b!r}')
        reason = item.get('reason', '')
        if not isinstance(reason, str):
            c.add(f'{path}.reason', f'must be text, got {reason!r}')
        if len(c.problems) > n_before:
            continue
        out.append(Exclusion(body_config=b, wings=w, wind_speed_mps=u, frequency_hz=f,
                             angle_rad=None if a is None else math.radians(a), reason=reason,
                             replicate=None if rep is None else int(rep)))
    return out
