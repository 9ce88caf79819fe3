"""flap-analyze --jobs on recorder-style bags: one unit per segment file, bit-identical results.

A night the recorder writes is a bag of segment files (one per trial, flap_bag.segments); each
segment is a unit of work, so one night uses every core. These tests re-record synthetic nights
that way (support/segmented.py) and check that the split never changes an answer: --jobs 1 and
--jobs 2 give the same bytes, the same as reading the one-file bag in one go, and a bag whose
segments cannot stand alone is read again as one unit.
"""
import json
import math
import os
import numpy as np
import pytest

import flap_analysis.parallel as parallel
from flap_common.rig import Rig
from flap_analysis.cli.analyze import run
from flap_analysis.parallel import read_campaign
from support.segmented import resegment
from support.synthetic import SetTruth, campaign_trials, three_nights_with_repeats, write_campaign

ANGLES = [math.radians(a) for a in (-6, -2, 2, 6)]
SETS = {('half', 4.0, 2.0): SetTruth(-0.7, 0.01), ('half', 4.0, 0.0): SetTruth(-0.3, 0.0)}
RIG = Rig(chord_m=0.12, wing_area_m2=0.03, le_offset_m=0.05)     # not the default: a lost rig shows


def _trials():
    return campaign_trials(SETS, ANGLES, SetTruth(0.05, 0.0), n_wingbeats=6, glide_s=1.0)


def _files(out):
    return {name: (out / name).read_bytes() for name in ('trials.csv', 'slopes.csv', 'problems.txt')}


def _rows(reading, old, new):
    return repr(reading.rows).replace(str(old), str(new))


_REDUCE_UNIT = parallel.reduce_unit


def _spy(index, paths, *args, **kw):
    """reduce_unit, noting what each call was given (module level: the pool pickles it by name)."""
    with open(os.environ['FLAP_TEST_UNIT_LOG'], 'a') as fh:
        fh.write(json.dumps({'paths': list(paths), 'label': kw.get('label')}) + '\n')
    return _REDUCE_UNIT(index, paths, *args, **kw)


@pytest.fixture(scope='module')
def night(tmp_path_factory):
    """One night as one file and as the recorder's segment files."""
    base = tmp_path_factory.mktemp('night')
    write_campaign(base / 'file', _trials(), rig=RIG, rate_hz=800, seed=3, sweep_id='n1')
    n_seg = resegment(base / 'file', base / 'seg')
    return base, n_seg


def test_one_segmented_night_uses_a_unit_per_segment_and_matches_the_sequential_reading(night, tmp_path):
    base, n_seg = night
    assert n_seg >= len(_trials())                       # a segment per trial (and the tail)
    one = run([base / 'seg'], tmp_path / 'one', jobs=1, figures=False)
    two = run([base / 'seg'], tmp_path / 'two', jobs=2, figures=False)
    assert _files(tmp_path / 'one') == _files(tmp_path / 'two')
    assert repr(one['rows']) == repr(two['rows']) and repr(one['slopes']) == repr(two['slopes'])
    reading = two['reader']
    assert reading.units == n_seg and reading.rejoined == []
    # the same numbers as the one-file bag read in one go (only the bag's name differs)
    whole = read_campaign([base / 'file'], jobs=1)
    assert whole.units == 1
    assert _rows(reading, base / 'seg', base / 'file') == repr(whole.rows)
    assert len(reading.rows) == len(_trials()) and all(r.valid for r in reading.rows)
    # the bag's own rig was used in every segment (the coefficients depend on it)
    assert reading.rig == RIG
    # the progress bar counted every message, across the workers
    assert reading.progress_total == reading.progress_done == reading.n_messages == sum(reading.counts.values())


def test_a_worker_receives_one_segment_at_a_time(night, tmp_path, monkeypatch):
    """Memory bound, structurally: every unit a worker reduces is one segment file, and what a
    worker held at once is what one segment needs, not the night."""
    base, n_seg = night
    log = tmp_path / 'calls.jsonl'
    monkeypatch.setattr(parallel.units, 'reduce_unit', _spy)      # reduce_segments calls it there
    monkeypatch.setenv('FLAP_TEST_UNIT_LOG', str(log))    # forked workers inherit both
    reading = read_campaign([base / 'seg'], jobs=2)
    calls = [json.loads(line) for line in log.read_text().splitlines()]
    assert len(calls) == n_seg
    assert all(len(c['paths']) == 1 and c['paths'][0].endswith('.mcap') for c in calls)
    assert sorted(c['paths'][0] for c in calls) == sorted(str(p) for p in (base / 'seg').glob('*.mcap'))
    assert {c['label'] for c in calls} == {str((base / 'seg').resolve())}
    from rosbags.rosbag2 import Reader
    largest = 0
    for p in (base / 'seg').glob('*.mcap'):
        with Reader(p) as r:
            largest = max(largest, sum(c.msgcount for c in r.connections if c.topic == '/ft/wrench'))
    # a segment's samples, counted at most twice (the pre-buffer and the open window share them)
    assert 0 < reading.max_buffered <= 2 * largest
    whole = read_campaign([base / 'file'], jobs=1)
    assert reading.max_buffered < whole.max_buffered / 2


def test_segments_that_cannot_stand_alone_are_read_again_as_one_bag(night, tmp_path):
    """/rig/description recorded only in the first segment: a later segment alone would reduce
    with the default rig; the bag is detected and read whole, giving the sequential answer."""
    base, _ = night
    resegment(base / 'file', tmp_path / 'norig', latched_rig=False)
    reading = read_campaign([tmp_path / 'norig'], jobs=2)
    assert reading.rejoined == [str((tmp_path / 'norig').resolve())]
    whole = read_campaign([base / 'file'], jobs=1)
    assert _rows(reading, tmp_path / 'norig', base / 'file') == repr(whole.rows)
    assert reading.progress_done == reading.progress_total     # the second reading is on the bar
    # what the check guards against: the last segment alone lacks the rig and differs
    last = sorted((tmp_path / 'norig').glob('*.mcap'), key=lambda p: int(p.stem.rsplit('_', 1)[1]))[-2]
    alone = parallel.reduce_unit(0, [str(last)])
    assert alone.rows and alone.rows[-1].cm_le != next(
        r for r in whole.rows if r.trial_id == alone.rows[-1].trial_id).cm_le


@pytest.fixture(scope='module')
def nights(tmp_path_factory):
    """Three segmented nights of one sweep: night 2 records trial 0 again (cm_le + 0.05), night 3
    records trial 1 again but invalid (wingbeats lost), so night 1's trial 1 stays."""
    base = tmp_path_factory.mktemp('nights')
    trials = _trials()
    parts = three_nights_with_repeats(trials)
    paths = []
    for k, part in enumerate(parts):
        write_campaign(base / f'file{k + 1}', part, rate_hz=800, seed=20 + k, sweep_id='campaign',
                       t0_s=100.0 + 10000 * k)
        resegment(base / f'file{k + 1}', base / f'night{k + 1}')
        paths.append(base / f'night{k + 1}')
    return paths, trials


def test_segmented_nights_form_one_campaign_bit_identical_across_jobs(nights, tmp_path):
    paths, trials = nights
    one = run(paths, tmp_path / 'one', jobs=1, figures=False)
    two = run(list(reversed(paths)), tmp_path / 'two', jobs=2, figures=False)
    assert _files(tmp_path / 'one') == _files(tmp_path / 'two')
    assert repr(one['rows']) == repr(two['rows'])
    assert two['reader'].rejoined == [] and two['reader'].units > len(paths)
    rows = {r.trial_id: r for r in one['rows']}
    assert len(one['rows']) == len(trials)                        # each trial once
    first, second = trials[0].spec.trial_id, trials[1].spec.trial_id
    body0 = next(t for t in trials if not t.spec.wings_attached and t.spec.pitch_rad == trials[0].spec.pitch_rad
                 and t.spec.frequency_hz == trials[0].spec.frequency_hz)
    assert rows[first].cm_le == pytest.approx(trials[0].cm_le + 0.05 - body0.cm_le, abs=0.01)
    assert 'night2' in rows[first].source                         # the later valid recording
    assert rows[second].valid and 'night1' in rows[second].source  # the invalid repeat is ignored
    problems = (tmp_path / 'one' / 'problems.txt').read_text()
    assert 'recorded again' in problems and 'repeat is invalid' in problems
    # the same campaign as the one-file nights read one bag per unit
    files = [p.parent / p.name.replace('night', 'file') for p in paths]
    seq = run(files, tmp_path / 'seq', jobs=1, figures=False)
    text = repr(seq['rows'])
    for f, p in zip(files, paths):
        text = text.replace(str(f), str(p))
    assert text == repr(one['rows'])


def _drifting_night(path):
    """Three gliding trials, each between wind-on offsets that drift linearly, with the drift
    record logged after its END (as sweep_node does): a night that needs drift correction."""
    from flap_analysis.assembler import END, START
    from flap_analysis.trialspec import TrialSpec
    from support.bagwriter import ContractBagWriter
    from support.synthetic import wrench_from_coefficients
    ns, u, rho = 1_000_000_000, 4.0, 1.2
    drift = np.array([0.02, 0.0, 0.04, 0.0, -0.003, 0.0])
    truth = {}
    with ContractBagWriter(path, drift_offsets=True) as b:
        b.rig(ns, RIG)
        for k, deg in enumerate((-4.0, 0.0, 4.0)):
            alpha = math.radians(deg)
            spec = TrialSpec(trial_id=f'half-wings-U4.00-f0.00-a{deg:+08.3f}', body_config='half',
                             wings_attached=True, wind_speed_mps=u, frequency_hz=0.0, pitch_rad=alpha,
                             n_wingbeats=0, duration_s=2.0)
            t_before, t_start, t_end, t_after = (10 * k + x for x in (2, 3, 5, 6))
            for tt in range(t_before * ns, t_after * ns, ns // 10):
                b.tunnel(tt, u, rho)
            # the DAQ streams throughout (the recorder rolls a segment on a sample past END)
            t = np.arange(t_before * ns, t_after * ns + 1, ns // 500, dtype=np.int64)
            cm = -0.1 - 0.5 * alpha
            base = wrench_from_coefficients(0.5 + 3.0 * alpha, 0.08, cm, alpha, u, rho, RIG)
            w = base[None, :] + ((t - t_before * ns) / ((t_after - t_before) * ns))[:, None] * drift[None, :]
            pre, post = t < t_start * ns, t > t_end * ns
            inside = ~pre & ~post
            b.wrench(t[pre], w[pre])
            b.event(t_start * ns, START, 'n1', spec)
            b.wrench(t[inside], w[inside])
            b.event(t_end * ns, END, 'n1', spec)
            b.wrench(t[post], w[post])
            before = (0.1, 0.0, -0.2, 0.0, 0.01, 0.0)
            b.drift_offsets(t_after * ns + ns // 2, 'n1', spec.trial_id, t_before * ns, before,
                            t_after * ns, tuple(np.add(before, drift)))
            truth[spec.trial_id] = cm
    return truth


def test_segments_of_a_night_with_drift_records_use_them_bit_identically(tmp_path):
    """The segments wait for their bag's drift records (read once, when the bag is opened): every
    trial is drift-corrected in every segment, as in the one-file bag read in one go."""
    truth = _drifting_night(tmp_path / 'file')
    assert resegment(tmp_path / 'file', tmp_path / 'seg') >= 3
    whole = read_campaign([tmp_path / 'file'], jobs=1)
    for jobs in (1, 2):
        reading = read_campaign([tmp_path / 'seg'], jobs=jobs)
        assert reading.rejoined == [] and reading.units >= 3
        assert _rows(reading, tmp_path / 'seg', tmp_path / 'file') == repr(whole.rows)
        assert all(r.drift_corrected for r in reading.rows) and len(reading.rows) == 3
        for r in reading.rows:
            assert r.cm_le == pytest.approx(truth[r.trial_id], abs=1e-9)
        assert reading.progress_total == reading.progress_done


def test_a_bag_whose_metadata_hides_its_drift_records_is_read_whole(tmp_path):
    """Segments start before their bag is opened only when metadata.yaml lists no drift records;
    a metadata.yaml that says 0 while the files hold some must not lose the correction."""
    import yaml
    _drifting_night(tmp_path / 'file')
    resegment(tmp_path / 'file', tmp_path / 'seg')
    meta_path = tmp_path / 'seg' / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    listed = meta['rosbag2_bagfile_information']['topics_with_message_count']
    drift = [t for t in listed if t['topic_metadata']['name'] == '/sweep/drift_offsets']
    assert drift and drift[0]['message_count'] == 3
    drift[0]['message_count'] = 0
    meta_path.write_text(yaml.safe_dump(meta))
    whole = read_campaign([tmp_path / 'file'], jobs=1)
    reading = read_campaign([tmp_path / 'seg'], jobs=2)
    assert reading.rejoined == [str((tmp_path / 'seg').resolve())]
    assert _rows(reading, tmp_path / 'seg', tmp_path / 'file') == repr(whole.rows)
    assert all(r.drift_corrected for r in reading.rows)
