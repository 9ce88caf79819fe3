"""Validation helper: collects every problem with its key path instead of stopping at the first."""
from __future__ import annotations

import difflib
import math
from typing import Mapping


class Checker:
    """Collects problems as 'key.path: what is wrong'."""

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
        if not math.isfinite(value):     # before int(): int(inf) overflows, int(nan) raises
            self.add(p, f'must be a finite number, got {value!r}')
            return default
        if integer and int(value) != value:
            self.add(p, f'must be a whole number, got {value!r}')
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

    def unknown_keys(self, value: Mapping, known: set[str], path: str) -> None:
        for unknown in sorted(set(value) - known, key=str):
            close = difflib.get_close_matches(str(unknown), sorted(known), n=1)
            hint = f'did you mean {close[0]!r}? ' if close else ''
            self.add(f'{path}{unknown}', f'unknown key; {hint}known keys are {sorted(known)}')

    def section(self, data: Mapping, key: str, known: set[str]) -> Mapping:
        value = data.get(key, {})
        if value is None:
            return {}
        if not isinstance(value, Mapping):
            self.add(key, f'must be a mapping of {sorted(known)}, got {value!r}')
            return {}
        self.unknown_keys(value, known, f'{key}.')
        return value

    def number_list(self, data: Mapping, key: str, path: str, lo: float, hi: float,
                    unit: str, unique: bool = True) -> list[float]:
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
        if unique:
            self.unique(out, path, unit)
        return out

    def unique(self, values: list, path: str, unit: str = '') -> None:
        seen = set()
        for v in values:
            if v in seen:
                self.add(path, f'{v!r} {unit} is listed twice'.replace('  ', ' '))
            seen.add(v)
