"""Append-only JSON-lines journal of a sweep, next to its bag; the basis of crash-resume.

One JSON object per line, flushed and fsync'ed per line, so after a power cut every line
but possibly the last (torn) one is on disk; a torn last line is ignored on reading.
Records: ``sweep_started`` (plan digest, resume flag), ``trial_started``, ``trial_completed``
(with ``outcome.accepted``), ``trial_aborted``, ``trial_skipped``, ``sweep_finished``.
A run started with resume=False begins a new epoch: trials completed before it do not count.
"""
from __future__ import annotations

import json
import os
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Optional

from flap_sweep.trials import TrialSpec

SUFFIX = '.journal.jsonl'


def journal_path(journal_dir: str, sweep_id: str) -> Path:
    """Where the journal of ``sweep_id`` lives."""
    return Path(journal_dir) / f'{sweep_id}{SUFFIX}'


class Journal:
    """Appends records; each ``write`` is on disk (fsync) when it returns."""

    def __init__(self, path: os.PathLike | str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists()
        self._fh = open(self.path, 'a', encoding='utf-8')
        if new:
            self._fsync_dir()

    def _fsync_dir(self) -> None:
        try:
            fd = os.open(self.path.parent, os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    def write(self, event: str, **fields: Any) -> dict:
        record = {'event': event, 'time': datetime.now(timezone.utc).isoformat(timespec='milliseconds'),
                  'wall_ns': time.time_ns(), **fields}
        self._fh.write(json.dumps(record, sort_keys=False, default=_jsonable) + '\n')
        self._fh.flush()
        os.fsync(self._fh.fileno())
        return record

    def sweep_started(self, sweep_id: str, plan_name: str, plan_digest: str, n_trials: int,
                      resume: bool, n_skipped: int) -> dict:
        return self.write('sweep_started', sweep_id=sweep_id, plan_name=plan_name,
                          plan_digest=plan_digest, n_trials=n_trials, resume=resume, n_skipped=n_skipped)

    def trial_started(self, spec: TrialSpec, attempt: int) -> dict:
        return self.write('trial_started', trial_id=spec.trial_id, attempt=attempt, spec=spec.to_dict())

    def trial_completed(self, spec: TrialSpec, outcome: dict) -> dict:
        return self.write('trial_completed', trial_id=spec.trial_id, spec=spec.to_dict(), outcome=outcome)

    def trial_aborted(self, spec: TrialSpec, reason: str, final: bool) -> dict:
        return self.write('trial_aborted', trial_id=spec.trial_id, spec=spec.to_dict(), reason=reason,
                          final=final)

    def trial_skipped(self, spec: TrialSpec, reason: str) -> dict:
        return self.write('trial_skipped', trial_id=spec.trial_id, spec=spec.to_dict(), reason=reason)

    def sweep_finished(self, success: bool, message: str, **fields: Any) -> dict:
        return self.write('sweep_finished', success=success, message=message, **fields)

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> 'Journal':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _jsonable(value: Any) -> Any:
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (set, tuple)):
        return list(value)
    return str(value)


def read_journal(path: os.PathLike | str) -> tuple[list[dict], list[str]]:
    """All intact records, and warnings about lines that could not be read (a torn last line)."""
    path = Path(path)
    records: list[dict] = []
    warnings: list[str] = []
    if not path.exists():
        return records, warnings
    with open(path, encoding='utf-8', errors='replace') as fh:
        lines = fh.read().split('\n')
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            if not isinstance(rec, dict) or 'event' not in rec:
                raise ValueError('not a journal record')
            records.append(rec)
        except ValueError as exc:
            warnings.append(f'{path}:{n}: unreadable line ignored ({exc})')
    return records, warnings


def completed_ids(records: Iterable[dict], trials: Optional[Iterable[TrialSpec]] = None) -> set[str]:
    """Trials accepted as completed in the current epoch of the journal.

    Only a completion whose window was verified whole (``outcome.window.complete`` True:
    samples throughout and, with a recorder, held by a closed bag segment) counts; older or
    unverified entries are redone by a resume, since the analysis may not be able to use them.
    With ``trials``, a journal entry counts only if its spec equals the plan's spec of the same
    id (so a plan edited to, say, more wingbeats reruns those trials).
    """
    done: dict[str, dict] = {}
    for rec in records:
        ev = rec.get('event')
        if ev == 'sweep_started' and not rec.get('resume', False):
            done.clear()
        elif ev == 'trial_completed' and _verified(rec.get('outcome') or {}):
            done[rec['trial_id']] = rec.get('spec', {})
    if trials is None:
        return set(done)
    wanted = {t.trial_id: t.to_dict() for t in trials}
    return {tid for tid, spec in done.items() if tid in wanted and _same_spec(spec, wanted[tid])}


def _verified(outcome: dict) -> bool:
    window = outcome.get('window')
    return bool(outcome.get('accepted', True)) and isinstance(window, dict) and window.get('complete') is True


def _same_spec(a: dict, b: dict) -> bool:
    for key, value in b.items():
        other = a.get(key)
        if isinstance(value, float):
            if not isinstance(other, (int, float)) or abs(other - value) > 1e-12:
                return False
        elif other != value:
            return False
    return True
