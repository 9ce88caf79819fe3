"""Linear-in-time drift correction of a trial window between its before and after offsets.

The sweep records, for every completed trial, the F/T offsets taken just before and just after
its window on /sweep/drift_offsets (flap_msgs/DriftOffsets; wind-off tares or, with the lab's
protocol, the mean load with the wind on and the wings parked). Assuming the sensor's offset
moves linearly in time from ``before`` (at ``before_ns``) to ``after`` (at ``after_ns``), a
sample at time t carries the extra ``(after - before) * (t - before_ns) / (after_ns - before_ns)``
on top of what it carried at the before offsets; the correction subtracts it. Self-contained:
it reads its topic from the bags itself, and the reduction only calls ``DriftCorrector.apply``.

Modes: ``plan`` (default) corrects the trials whose record says ``correct: linear`` (the plan's
``drift.correct``), ``linear`` corrects every trial that has a record, ``none`` corrects nothing.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Optional, Sequence, Union

import numpy as np
from rosbags.rosbag2 import Reader

from flap_common import topics
from flap_bag.msgdefs import build_typestore

from .assembler import TrialWindow

DRIFT_T = 'flap_msgs/msg/DriftOffsets'
MODES = ('plan', 'linear', 'none')


@dataclass(frozen=True)
class DriftRecord:
    """One DriftOffsets message (offsets [fx fy fz tx ty tz], stamps in ns)."""
    sweep_id: str
    trial_id: str
    method: str
    correct: str
    accepted: bool
    before_ns: int
    before: tuple
    after_ns: int
    after: tuple

    def brackets(self, start_ns: int, end_ns: int) -> bool:
        return 0 < self.before_ns <= start_ns and end_ns <= self.after_ns


def read_drift_records(paths: Iterable[Union[str, Path]], issues: Optional[list] = None
                       ) -> dict[tuple[str, str], list[DriftRecord]]:
    """Every /sweep/drift_offsets record in the bags, by (sweep_id, trial_id), in log order.

    ``paths`` are bag directories or files (as flap-analyze takes them; directories holding
    several bags are searched one level deep). Unreadable bags are noted in ``issues``.
    """
    out: dict[tuple[str, str], list[DriftRecord]] = {}
    for path in _bag_paths(paths):
        try:
            with Reader(path) as reader:
                conns = [c for c in reader.connections if c.topic == topics.SWEEP_DRIFT_OFFSETS
                         and c.msgtype == DRIFT_T]
                if not conns:
                    continue
                store, _ = build_typestore(conns)
                for _, _, raw in reader.messages(connections=conns):
                    m = store.deserialize_cdr(raw, DRIFT_T)
                    rec = DriftRecord(m.sweep_id, m.trial_id, m.method, m.correct, bool(m.accepted),
                                      int(m.before_ns), tuple(float(x) for x in m.before),
                                      int(m.after_ns), tuple(float(x) for x in m.after))
                    out.setdefault((rec.sweep_id, rec.trial_id), []).append(rec)
        except Exception as exc:  # rosbags raises several types for a bad file
            if issues is not None:
                issues.append(f'{path}: drift offsets not read ({type(exc).__name__}: {exc})')
    return out


def _bag_paths(paths: Iterable[Union[str, Path]]) -> list[Path]:
    found: list[Path] = []
    for arg in paths:
        p = Path(arg)
        if p.is_file() or (p / 'metadata.yaml').exists():
            found.append(p)
        elif p.is_dir():
            found.extend(sorted(x for x in p.iterdir()
                                if (x.is_file() and x.suffix in ('.mcap', '.db3'))
                                or (x.is_dir() and (x / 'metadata.yaml').exists())))
    return found


def correct_wrench(t_ns: np.ndarray, wrench: np.ndarray, rec: DriftRecord) -> np.ndarray:
    """``wrench`` (n, 6) less the linear drift of ``rec`` at the stamps ``t_ns`` (n,)."""
    span = float(rec.after_ns - rec.before_ns)
    frac = (np.asarray(t_ns, np.int64) - rec.before_ns).astype(np.float64) / span
    delta = np.asarray(rec.after, np.float64) - np.asarray(rec.before, np.float64)
    return wrench - frac[:, None] * delta[None, :]


class DriftCorrector:
    """Applies the correction to trial windows; ``notes`` says what could not be corrected."""

    def __init__(self, records: dict[tuple[str, str], list[DriftRecord]], mode: str = 'plan') -> None:
        if mode not in MODES:
            raise ValueError(f'drift correction mode {mode!r} is not one of {list(MODES)}')
        self.records = records
        self.mode = mode
        self.notes: list[str] = []
        self.n_corrected = 0

    @classmethod
    def from_bags(cls, paths: Sequence[Union[str, Path]], mode: str = 'plan') -> 'DriftCorrector':
        notes: list[str] = []
        records = read_drift_records(paths, notes) if mode != 'none' else {}
        corrector = cls(records, mode)
        corrector.notes.extend(notes)
        return corrector

    def record_for(self, window: TrialWindow) -> Optional[DriftRecord]:
        """The latest record of the window's trial whose offsets bracket the window."""
        recs = self.records.get((window.sweep_id, window.spec.trial_id), [])
        for rec in reversed(recs):
            if rec.brackets(window.start_ns, window.end_ns):
                return rec
        return None

    def apply(self, window: TrialWindow) -> tuple[TrialWindow, bool]:
        """(the window, corrected when the mode and its record say so; True if corrected)."""
        if self.mode == 'none' or window.problem or window.t_ns.size == 0:
            return window, False
        rec = self.record_for(window)
        if rec is None:
            if self.mode == 'linear' or (window.sweep_id, window.spec.trial_id) in self.records:
                self.notes.append(f'trial {window.spec.trial_id!r} (sweep {window.sweep_id!r}): no drift '
                                  'offsets bracketing its window: not drift-corrected')
            return window, False
        if self.mode == 'plan' and rec.correct != 'linear':
            return window, False
        if rec.after_ns <= rec.before_ns:
            self.notes.append(f'trial {window.spec.trial_id!r}: drift offsets taken at the same instant: '
                              'not drift-corrected')
            return window, False
        self.n_corrected += 1
        return replace(window, wrench=correct_wrench(window.t_ns, window.wrench, rec)), True
