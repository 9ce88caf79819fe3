"""Append-only JSON-lines journal of a sweep, next to its bag; the basis of crash-resume.

One JSON object per line, flushed and fsync'ed per line, so after a power cut every line
but possibly the last (torn) one is on disk. Reopening a journal whose last line is torn
ends that line first, so the next record never glues onto it; on reading, a torn or malformed
line is reported and skipped, never fatal.
Records: ``sweep_started`` (plan digest, resume flag), ``trial_started``, ``trial_completed``
(with ``outcome.accepted``), ``trial_aborted``, ``trial_skipped``, ``sweep_finished``.
A run started with resume=False begins a new epoch: trials completed before it do not count.
Every record of a run carries its ``epoch`` (the fresh start's id), so the epoch holds even if
the ``sweep_started`` line itself were lost.

Writes run on a writer thread of the journal's own: a disk that stalls an fsync for seconds
never holds up the caller (sweep_node's heartbeat, the motor lease, shares its thread).
``sweep_started`` waits until it is on disk (a run never starts on an epoch not yet durable);
the other records are on disk in order a moment later; ``flush``/``close`` wait for them all.
A write error (a full disk) stops the writing and is kept in ``error``: the caller decides.
"""
from __future__ import annotations

import json
import os
import queue
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterable, Optional

from flap_sweep.trials import TrialSpec

SUFFIX = '.journal.jsonl'


def journal_path(journal_dir: str, sweep_id: str) -> Path:
    """Where the journal of ``sweep_id`` lives."""
    return Path(journal_dir) / f'{sweep_id}{SUFFIX}'


class Journal:
    """Appends records from a writer thread; ``flush`` returns once all are on disk (fsync)."""

    def __init__(self, path: os.PathLike | str, on_error: Optional[Callable[[str], None]] = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists()
        self.epoch = '' if new else _last_epoch(self.path)
        self._fh = open(self.path, 'a+b')
        self.error = ''                        # the first write error; nothing is written after it
        self.on_error = on_error
        self._end_torn_line()
        if new:
            self._fsync_dir()
        self._queue: queue.Queue = queue.Queue()
        self._pending = 0
        self._done = threading.Condition()
        self._thread = threading.Thread(target=self._writer, name='journal', daemon=True)
        self._thread.start()

    def _end_torn_line(self) -> None:
        """A last line without its newline (a power cut mid-write) is ended before appending."""
        size = self._fh.seek(0, os.SEEK_END)
        if size == 0:
            return
        self._fh.seek(size - 1)
        if self._fh.read(1) != b'\n':
            self._fh.seek(0, os.SEEK_END)
            self._fh.write(b'\n')
            self._fh.flush()
            os.fsync(self._fh.fileno())

    def _fsync_dir(self) -> None:
        try:
            fd = os.open(self.path.parent, os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    def _writer(self) -> None:
        while True:
            line = self._queue.get()
            if line is None:
                return
            if not self.error:
                try:
                    self._fh.write(line)
                    self._fh.flush()
                    os.fsync(self._fh.fileno())
                except (OSError, ValueError) as exc:
                    self.error = f'cannot write the journal {self.path}: {exc}'
                    if self.on_error is not None:
                        try:
                            self.on_error(self.error)
                        except Exception:
                            pass
            with self._done:
                self._pending -= 1
                self._done.notify_all()

    def write(self, event: str, sync: bool = False, **fields: Any) -> dict:
        """Append one record (``epoch`` added); ``sync``: return only once it is on disk
        (raises OSError if it could not be written)."""
        record = {'event': event, 'time': datetime.now(timezone.utc).isoformat(timespec='milliseconds'),
                  'wall_ns': time.time_ns(), **fields}
        if self.epoch and 'epoch' not in record:
            record['epoch'] = self.epoch
        line = (json.dumps(record, sort_keys=False, default=_jsonable) + '\n').encode('utf-8')
        if self._fh.closed:
            raise ValueError(f'the journal {self.path} is closed')
        with self._done:
            self._pending += 1
        self._queue.put(line)
        if sync:
            self.flush()
            if self.error:
                raise OSError(self.error)
        return record

    def flush(self, timeout: Optional[float] = None) -> bool:
        """Wait until every record written so far is on disk (or failed); False on timeout."""
        with self._done:
            return self._done.wait_for(lambda: self._pending == 0, timeout)

    def sweep_started(self, sweep_id: str, plan_name: str, plan_digest: str, n_trials: int,
                      resume: bool, n_skipped: int) -> dict:
        """A run begins (on disk when this returns). A fresh start (or a resume of a journal
        without epochs) opens a new epoch; a resume carries the journal's last one on."""
        if not resume or not self.epoch:
            self.epoch = f'{time.time_ns()}'
        return self.write('sweep_started', sync=True, sweep_id=sweep_id, plan_name=plan_name,
                          plan_digest=plan_digest, n_trials=n_trials, resume=resume, n_skipped=n_skipped,
                          epoch=self.epoch)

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
        """Write out what is queued, then close."""
        if self._fh.closed:
            return
        self._queue.put(None)
        self._thread.join()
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
            if not isinstance(rec, dict) or not isinstance(rec.get('event'), str):
                raise ValueError('not a journal record')
            if rec['event'].startswith('trial_') and not isinstance(rec.get('trial_id'), str):
                raise ValueError(f'a {rec["event"]} record without a trial_id')
            records.append(rec)
        except ValueError as exc:
            warnings.append(f'{path}:{n}: unreadable line ignored ({exc})')
    return records, warnings


def _last_epoch(path: Path) -> str:
    """The epoch of the journal's last record that names one ('' if none does)."""
    records, _ = read_journal(path)
    for rec in reversed(records):
        if isinstance(rec.get('epoch'), str) and rec['epoch']:
            return rec['epoch']
    return ''


def completed_ids(records: Iterable[dict], trials: Optional[Iterable[TrialSpec]] = None) -> set[str]:
    """Trials accepted as completed in the current epoch of the journal.

    Only a completion whose window was verified whole (``outcome.window.complete`` True:
    samples throughout and, with a recorder, held by a closed bag segment) counts; older or
    unverified entries are redone by a resume, since the analysis may not be able to use them.
    With ``trials``, a journal entry counts only if its spec equals the plan's spec of the same
    id (so a plan edited to, say, more wingbeats reruns those trials).
    """
    done: dict[str, dict] = {}
    epoch = None
    for rec in records:
        ev = rec.get('event')
        tag = rec.get('epoch') if isinstance(rec.get('epoch'), str) else None
        if ev == 'sweep_started' and not rec.get('resume', False):
            done.clear()
            epoch = tag
        elif tag is not None and epoch is not None and tag != epoch:
            done.clear()             # a fresh start whose sweep_started line was lost
            epoch = tag
        elif tag is not None and epoch is None:
            epoch = tag
        if ev == 'trial_completed' and isinstance(rec.get('trial_id'), str) \
                and _verified(rec.get('outcome') or {}):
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
