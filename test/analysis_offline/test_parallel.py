"""flap-analyze on several bags (nights) in parallel: one campaign, bit-identical to --jobs 1."""
import math

import pytest

from flap_analysis.cli.analyze import main, run
from flap_analysis.parallel import read_campaign
from support.synthetic import SetTruth, campaign_trials, three_nights_with_repeats, write_campaign

ANGLES = [math.radians(a) for a in (-6, -2, 2, 6)]
SETS = {('half', 4.0, 2.0): SetTruth(-0.7, 0.01), ('half', 4.0, 0.0): SetTruth(-0.3, 0.0)}


@pytest.fixture(scope='module')
def nights(tmp_path_factory):
    """Three nights of one sweep: night 2 records trial 0 again (cm_le + 0.05); night 3 records
    trial 1 again but invalid (wingbeats lost), so night 1's trial 1 must stay."""
    base = tmp_path_factory.mktemp('nights')
    trials = campaign_trials(SETS, ANGLES, SetTruth(0.05, 0.0), n_wingbeats=6, glide_s=1.0)
    parts = three_nights_with_repeats(trials)
    paths = []
    for k, part in enumerate(parts):
        path = base / f'night{k + 1}'
        write_campaign(path, part, rate_hz=800, seed=10 + k, sweep_id='campaign', t0_s=100.0 + 10000 * k)
        paths.append(path)
    return paths, trials


def _files(out):
    return {name: (out / name).read_bytes() for name in ('trials.csv', 'slopes.csv', 'problems.txt', 'summary.md')}


def test_jobs_2_is_bit_identical_to_jobs_1_and_nights_form_one_campaign(nights, tmp_path):
    paths, trials = nights
    one = run(paths, tmp_path / 'one', jobs=1, figures=False)
    two = run(list(reversed(paths)), tmp_path / 'two', jobs=2, figures=False)   # argument order is irrelevant
    assert repr(one['rows']) == repr(two['rows']) and repr(one['slopes']) == repr(two['slopes'])
    f1, f2 = _files(tmp_path / 'one'), _files(tmp_path / 'two')
    assert f1['trials.csv'] == f2['trials.csv'] and f1['slopes.csv'] == f2['slopes.csv']
    assert f1['problems.txt'] == f2['problems.txt']
    rows = {r.trial_id: r for r in one['rows']}
    assert len(one['rows']) == len(trials)                         # each trial once
    first, second = trials[0].spec.trial_id, trials[1].spec.trial_id
    # night 2's window of trial 0 replaced night 1's: its body-subtracted cm_le carries the +0.05
    body0 = next(t for t in trials if not t.spec.wings_attached and t.spec.pitch_rad == trials[0].spec.pitch_rad
                 and t.spec.frequency_hz == trials[0].spec.frequency_hz)
    assert rows[first].cm_le == pytest.approx(trials[0].cm_le + 0.05 - body0.cm_le, abs=0.01)
    assert 'night2' in rows[first].source
    assert rows[second].valid and 'night1' in rows[second].source  # the invalid repeat is ignored
    problems = f1['problems.txt'].decode()
    assert 'recorded again' in problems and 'repeat is invalid' in problems
    assert all(r.valid for r in one['rows'])
    # two sets, each fitted body-subtracted and raw (slopes.csv's body_subtracted column)
    assert sorted(s.body_subtracted for s in one['slopes']) == [False, False, True, True]


def test_progress_counts_every_message_across_workers_and_memory_is_per_bag(nights):
    paths, _ = nights
    reading = read_campaign(paths, jobs=2)
    total = sum(reading.counts.values())
    assert reading.progress_total == reading.progress_done == reading.n_messages == total
    alone = [read_campaign([p], jobs=1) for p in paths]
    # a worker holds what its night alone needs, never the campaign
    assert reading.max_buffered == max(r.max_buffered for r in alone)
    assert reading.max_buffered < 0.6 * sum(r.counts['/ft/wrench'] for r in alone)


def test_cli_jobs_option(nights, tmp_path, capsys):
    paths, _ = nights
    assert main([str(p) for p in paths] + ['--out', str(tmp_path / 'o'), '--jobs', '2', '--no-figures']) == 0
    assert main([str(paths[0]), '--out', str(tmp_path / 'x'), '--jobs', '0']) == 2
    assert '--jobs must be at least 1' in capsys.readouterr().err
