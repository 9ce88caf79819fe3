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
