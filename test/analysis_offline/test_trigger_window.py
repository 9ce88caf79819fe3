"""The hardware trigger places the trial window (issue 21): edges in the samples' own stamps,
the offset to the host-stamped START/END in trials.csv; without a trigger, the events' window."""
import csv

import numpy as np
import pytest

from flap_analysis.assembler import TrialAssembler
from flap_analysis.outputs import write_trials_csv
from flap_analysis.reduction import reduce_trial
from flap_analysis.trialspec import TrialSpec

NS = 1_000_000_000
FS = 1000.0


def spec(gliding=True):
    return TrialSpec(trial_id='t1', body_config='half', wings_attached=True,
                     wind_speed_mps=4.0, frequency_hz=0.0 if gliding else 5.0,
                     pitch_rad=0.1, n_wingbeats=0 if gliding else 5, duration_s=1.0)


def run(trigger, gliding=True):
    asm = TrialAssembler()
    t = (np.arange(0, int(4 * FS)) * (NS / FS)).astype(np.int64) + 10 * NS
    w = np.zeros((t.size, 6))
    w[:, 2] = np.where((t >= 11_300_000_000) & (t < 12_700_000_000), 1.0, 5.0)   # the steady part
    asm.add_tunnel(10 * NS, 4.0, 1.2, 'pitot')
    asm.add_event(11 * NS, 0, 's', spec(gliding))
    if trigger:
        asm.add_trigger(t, np.where((t >= 11_300_000_000) & (t < 12_700_000_000), 5.0, 0.0))
    for k in range(0, 40):
        asm.add_wingbeat(10 * NS + k * 200_000_000, k)
    asm.add_wrench(t, w)
    asm.add_tunnel(14 * NS, 4.0, 1.2, 'pitot')
    asm.add_event(13 * NS, 1, 's', spec(gliding))
    wins = asm.pop_complete() + asm.flush()
    assert len(wins) == 1
    return wins[0]


def test_the_trigger_edges_place_the_window_and_the_offsets_are_reported(tmp_path):
    win = run(trigger=True)
    assert win.trigger_start_ns == 11_300_000_000 and win.trigger_end_ns == 12_700_000_000
    assert win.t_ns[0] == 11_300_000_000 and win.t_ns[-1] == 12_699_000_000
    assert np.all(win.wrench[:, 2] == 1.0)                  # only the triggered samples
    row = reduce_trial(win)
    assert row.valid and row.trigger_offset_s == pytest.approx(0.3)
    assert row.trigger_end_offset_s == pytest.approx(-0.3)
    path = write_trials_csv(tmp_path / 'trials.csv', [row])
    with open(path, newline='') as fh:
        rec = next(csv.DictReader(fh))
    assert float(rec['trigger_offset_s']) == pytest.approx(0.3)
    assert float(rec['trigger_end_offset_s']) == pytest.approx(-0.3)


def test_flapping_wingbeats_are_taken_inside_the_trigger_window():
    win = run(trigger=True, gliding=False)
    assert win.wingbeat_ns[0] == 11_400_000_000 and win.wingbeat_ns[-1] == 12_600_000_000


def test_without_a_trigger_the_events_place_the_window(tmp_path):
    win = run(trigger=False)
    assert win.trigger_start_ns is None
    assert win.t_ns[0] == 11 * NS and win.t_ns[-1] == 13 * NS
    row = reduce_trial(win)
    assert np.isnan(row.trigger_offset_s)
    path = write_trials_csv(tmp_path / 'trials.csv', [row])
    with open(path, newline='') as fh:
        assert next(csv.DictReader(fh))['trigger_offset_s'] == 'nan'
