"""The journal: one fsync'ed JSON line per record, torn lines ignored, epochs, spec checks."""
import json
from dataclasses import replace

from flap_sweep.journal import Journal, completed_ids, journal_path, read_journal
from flap_sweep.trials import TrialSpec

A = TrialSpec('a', 'half', True, 4.0, 2.0, 0.1, 10, 0.0)
B = TrialSpec('b', 'half', False, 4.0, 0.0, 0.1, 0, 5.0)
WHOLE = {'start_ns': 1, 'end_ns': 2, 'complete': True, 'samples_ok': True, 'recorded': True}


def test_lines_are_complete_json_and_resume_counts_accepted(tmp_path):
    path = journal_path(str(tmp_path / 'sub'), 'sw')
    assert path.name == 'sw.journal.jsonl'
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'digest', 2, False, 0)
        j.trial_started(A, 1)
        j.trial_completed(A, {'accepted': False, 'repeat': True})
        j.trial_started(A, 2)
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
        j.trial_started(B, 1)
        j.trial_aborted(B, 'suspended: x', False)
    lines = path.read_text().splitlines()
    assert len(lines) == 7 and all(json.loads(line)['event'] for line in lines)
    records, warnings = read_journal(path)
    assert warnings == [] and completed_ids(records, [A, B]) == {'a'}
    assert completed_ids(records) == {'a'}


def test_a_changed_spec_is_not_skipped(tmp_path):
    path = tmp_path / 'j.jsonl'
    with Journal(path) as j:
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
    records, _ = read_journal(path)
    assert completed_ids(records, [A]) == {'a'}
    assert completed_ids(records, [replace(A, n_wingbeats=180)]) == set()


def test_torn_and_garbage_lines_are_reported_not_fatal(tmp_path):
    path = tmp_path / 'j.jsonl'
    with Journal(path) as j:
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
    with open(path, 'a') as fh:
        fh.write('[1, 2]\n{"event": "trial_completed", "trial_id": "b", "spe')
    records, warnings = read_journal(path)
    assert len(records) == 1 and len(warnings) == 2
    assert read_journal(tmp_path / 'missing.jsonl') == ([], [])


def test_a_completion_without_verified_data_is_redone_on_resume(tmp_path):
    # e.g. a journal of a sweep that closed a window on the wingbeat count while the DAQ was dead
    path = tmp_path / 'j.jsonl'
    with Journal(path) as j:
        j.trial_completed(A, {'accepted': True, 'window': {'start_ns': 1, 'end_ns': 2}})
        j.trial_completed(B, {'accepted': True, 'window': {**WHOLE, 'complete': False}})
    records, _ = read_journal(path)
    assert completed_ids(records, [A, B]) == set()


# ---- the journal survives its own tears --------------------------------------------------
def test_a_torn_last_line_is_ended_before_the_next_record(tmp_path):
    """A power cut mid-line, then a resumed run: its sweep_started must not glue onto the tear."""
    path = tmp_path / 'j.jsonl'
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'd', 2, False, 0)
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
    with open(path, 'a') as fh:
        fh.write('{"event": "trial_completed", "trial_id": "b", "spe')     # the torn record
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'd', 2, True, 1)
        j.trial_completed(B, {'accepted': True, 'window': WHOLE})
    records, warnings = read_journal(path)
    assert [r['event'] for r in records] == ['sweep_started', 'trial_completed', 'sweep_started',
                                             'trial_completed']
    assert len(warnings) == 1 and ':3:' in warnings[0]
    assert completed_ids(records, [A, B]) == {'a', 'b'}


def test_a_fresh_start_after_a_tear_still_begins_a_new_epoch(tmp_path):
    path = tmp_path / 'j.jsonl'
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'd', 2, False, 0)
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
    with open(path, 'a') as fh:
        fh.write('{"event": "trial_sta')
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'd', 2, False, 0)          # fresh: A must be redone
        j.trial_completed(B, {'accepted': True, 'window': WHOLE})
    records, _ = read_journal(path)
    assert completed_ids(records, [A, B]) == {'b'}


def test_the_epoch_holds_even_if_the_fresh_start_line_itself_is_lost(tmp_path):
    path = tmp_path / 'j.jsonl'
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'd', 2, False, 0)
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'd', 2, False, 0)
        j.trial_completed(B, {'accepted': True, 'window': WHOLE})
    lines = path.read_text().splitlines()
    assert json.loads(lines[2])['event'] == 'sweep_started'
    lines[2] = lines[2][:20]                                  # that line unreadable
    path.write_text('\n'.join(lines) + '\n')
    records, warnings = read_journal(path)
    assert len(warnings) == 1
    assert completed_ids(records, [A, B]) == {'b'}, 'a trial of the older epoch counted'
    # a resume carries the epoch on
    with Journal(path) as j:
        j.sweep_started('sw', 'p', 'd', 2, True, 1)
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
    assert completed_ids(read_journal(path)[0], [A, B]) == {'a', 'b'}


def test_malformed_lines_are_reported_and_skipped_never_fatal(tmp_path):
    path = tmp_path / 'j.jsonl'
    with Journal(path) as j:
        j.trial_completed(A, {'accepted': True, 'window': WHOLE})
    with open(path, 'a') as fh:
        fh.write('{"event": "trial_completed", "outcome": {"accepted": true, "window": {"complete": true}}}\n')
        fh.write('{"event": 3}\n')
        fh.write('\x00\x00garbage\n')
        fh.write('{"event": "trial_completed", "trial_id": 7}\n')
    records, warnings = read_journal(path)
    assert len(records) == 1 and len(warnings) == 4
    assert 'without a trial_id' in warnings[0]
    assert completed_ids(records, [A]) == {'a'}
    # completed_ids never raises on a record without trial_id handed to it directly
    assert completed_ids([{'event': 'trial_completed', 'outcome': {'window': {'complete': True}}}]) == set()


def test_writes_do_not_wait_for_a_stalled_fsync(tmp_path, monkeypatch):
    """A disk busy with a 4 GB/h bag stalls fsync for seconds: the caller (sweep_node's thread,
    which also sends the motor lease) must not wait for it; the record is on disk after."""
    import os
    import threading
    import time
    real = os.fsync
    gate = threading.Event()

    def stalled(fd):
        gate.wait(10.0)
        return real(fd)
    path = tmp_path / 'j.jsonl'
    j = Journal(path)
    j.sweep_started('sw', 'p', 'd', 1, False, 0)
    monkeypatch.setattr(os, 'fsync', stalled)
    t0 = time.monotonic()
    for _ in range(5):
        j.trial_started(A, 1)
    assert time.monotonic() - t0 < 0.5, 'a journal write waited for the stalled fsync'
    assert not j.flush(timeout=0.2)
    gate.set()
    assert j.flush(timeout=10.0)
    j.close()
    records, _ = read_journal(path)
    assert [r['event'] for r in records] == ['sweep_started'] + ['trial_started'] * 5


def test_a_write_error_is_kept_not_raised_into_the_caller(tmp_path, monkeypatch):
    import errno
    import os
    path = tmp_path / 'j.jsonl'
    j = Journal(path)
    j.sweep_started('sw', 'p', 'd', 1, False, 0)

    def full(fd):
        raise OSError(errno.ENOSPC, 'No space left on device')
    monkeypatch.setattr(os, 'fsync', full)
    j.trial_started(A, 1)
    j.flush(timeout=5.0)
    assert 'No space left' in j.error
    monkeypatch.undo()
    j.trial_started(A, 2)                 # nothing more is written after the error
    j.close()
    records, warnings = read_journal(path)
    assert warnings == [] and [r['event'] for r in records][0] == 'sweep_started'
