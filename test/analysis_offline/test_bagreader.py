"""Reading: split bags, several arguments, sqlite3, streaming memory bound, rig source, progress."""
import math
import subprocess

import numpy as np
import pytest

from flap_analysis.bagreader import ContractReader
from flap_analysis.cli.analyze import run
from flap_analysis.reduction import reduce_trial
from support.synthetic import SetTruth, campaign_trials, write_campaign
from flap_common.rig import Rig
from rosproc import executable

SETS = {('half', 4.0, 0.0): SetTruth(-0.6, 0.0), ('half', 4.0, 3.0): SetTruth(-0.8, 0.01)}
ANGLES = [math.radians(a) for a in (-8, -4, 0, 4, 8)]


def trials():
    return campaign_trials(SETS, ANGLES, SetTruth(0.2, 0.0), n_wingbeats=6, glide_s=1.0)


def reduce_all(paths, **kw):
    reader = ContractReader([str(p) for p in paths], **kw)
    rows = {w.trial_id: reduce_trial(w) for _, w in reader.windows()}
    return rows, reader


@pytest.fixture(scope='module')
def one_bag(tmp_path_factory):
    base = tmp_path_factory.mktemp('one')
    write_campaign(base / 'all', trials(), rate_hz=500, seed=5)
    return base / 'all'


def test_split_bags_in_a_directory_and_as_arguments(tmp_path, one_bag):
    ts = trials()
    half = len(ts) // 2
    split = tmp_path / 'split'
    split.mkdir()
    # same samples (same seed per trial position is not needed: compare against each half alone)
    write_campaign(split / 'part_0', ts[:half], rate_hz=500, seed=1, t0_s=100.0)
    write_campaign(split / 'part_1', ts[half:], rate_hz=500, seed=2, t0_s=1000.0)
    rows_dir, reader = reduce_all([split])
    assert reader.issues == [] and len(rows_dir) == len(ts)
    assert all(r.valid for r in rows_dir.values())
    rows_args, _ = reduce_all([split / 'part_1', split / 'part_0'])       # order of arguments is irrelevant
    rows_a, _ = reduce_all([split / 'part_0'])
    rows_b, _ = reduce_all([split / 'part_1' / 'part_1.mcap'])           # a bare .mcap file
    for tid, row in rows_dir.items():
        ref = rows_a.get(tid) or rows_b[tid]
        assert row.cm_le == ref.cm_le == rows_args[tid].cm_le


def test_sqlite3_storage(tmp_path, one_bag):
    write_campaign(tmp_path / 'db', trials(), rate_hz=500, seed=5, storage='sqlite3')
    rows_db, reader = reduce_all([tmp_path / 'db'])
    rows_mcap, _ = reduce_all([one_bag])
    assert reader.issues == [] and rows_db.keys() == rows_mcap.keys()
    for tid in rows_db:
        assert rows_db[tid].cm_le == pytest.approx(rows_mcap[tid].cm_le, abs=1e-12)


def test_memory_is_bounded_by_one_trial(tmp_path):
    many = campaign_trials({('half', 4.0, 2.0): SetTruth(-0.7, 0.0)}, [math.radians(a) for a in range(-10, 11, 2)],
                           SetTruth(0.1, 0.0), n_wingbeats=10)
    write_campaign(tmp_path / 'many', many, rate_hz=1000, gap_s=0.3)
    rows, reader = reduce_all([tmp_path / 'many'], batch=2048, prebuffer_s=2.0)
    assert len(rows) == len(many) == 22
    per_trial = (10 + 1) / 2.0 * 1000                      # samples inside one window
    total = reader.counts['/ft/wrench']
    assert total > 15 * per_trial
    # one window + the 2 s pre-buffer + one decode batch, never the bag
    assert reader.max_buffered <= per_trial + 2.0 * 1000 + 2048 + 10
    assert reader.max_buffered < total / 5


def test_rig_from_the_bag_and_the_override(tmp_path):
    bag_rig = Rig(le_offset_m=0.08, chord_m=0.12, span_m=0.25, wing_area_m2=0.06)
    ts = trials()
    write_campaign(tmp_path / 'r', ts, rig=bag_rig, rate_hz=500, noise=0.0, periodic=0.0)
    rows, reader = reduce_all([tmp_path / 'r'])
    truth = {t.spec.trial_id: t for t in ts}
    for tid, row in rows.items():                          # the bag's rig reproduces the truth
        assert row.cm_le == pytest.approx(truth[tid].cm_le, abs=1e-9)
        assert row.strouhal == pytest.approx(bag_rig.strouhal(truth[tid].spec.frequency_hz, 4.04))
    override = Rig()
    rows_o, _ = reduce_all([tmp_path / 'r'], rig=override)
    for tid, row in rows_o.items():
        # same forces, other geometry: cm = (M - le Fz) / (q S c), with S and c of the override
        t = truth[tid]
        q = 0.5 * 1.2 * 4.04 ** 2
        fz = (t.cl * math.cos(t.spec.pitch_rad) + t.cd * math.sin(t.spec.pitch_rad)) * q * bag_rig.wing_area_m2
        m = t.cm_le * q * bag_rig.wing_area_m2 * bag_rig.chord_m + bag_rig.le_offset_m * fz
        expect = (m - override.le_offset_m * fz) / (q * override.wing_area_m2 * override.chord_m)
        assert row.cm_le == pytest.approx(expect, abs=1e-9)
    res = run([str(tmp_path / 'r')], tmp_path / 'out', rig=override, figures=False)
    assert 'override (--rig)' in (tmp_path / 'out' / 'summary.md').read_text()
    assert res['rig'] == override


def test_progress_bar_only_when_asked(tmp_path, one_bag):
    exe = executable('flap_analysis', 'flap_analyze')
    quiet = subprocess.run([exe, str(one_bag), '--out', str(tmp_path / 'a'), '--no-figures'],
                           capture_output=True, text=True, timeout=120)
    loud = subprocess.run([exe, str(one_bag), '--out', str(tmp_path / 'b'), '--no-figures', '--progress'],
                          capture_output=True, text=True, timeout=120)
    assert quiet.returncode == loud.returncode == 0
    assert '%' not in quiet.stderr
    assert '100.0%' in loud.stderr and 'msgs' in loud.stderr
    assert np.all([(tmp_path / d / 'trials.csv').exists() for d in 'ab'])


def test_chunked_numpy_path_equals_the_rosbags_path(tmp_path, one_bag):
    split = tmp_path / 'split'
    split.mkdir()
    ts = trials()
    write_campaign(split / 'p0', ts[:7], rate_hz=2000, seed=1, t0_s=10.0)   # several chunks each
    write_campaign(split / 'p1', ts[7:], rate_hz=2000, seed=2, t0_s=500.0)
    for paths in ([one_bag], [split]):
        fast, r_fast = reduce_all(paths, fast=True)
        slow, r_slow = reduce_all(paths, fast=False)
        assert r_fast.issues == r_slow.issues == []
        assert r_fast.counts == r_slow.counts
        assert fast.keys() == slow.keys() and len(fast) > 0
        for tid in fast:
            assert fast[tid] == slow[tid], tid


def test_chunk_path_handles_mixed_frame_ids_and_interleaved_topics(tmp_path):
    from support.bagwriter import ContractBagWriter
    rng = np.random.default_rng(9)
    bag = tmp_path / 'mixed'
    expect_t, expect_w = [], []
    with ContractBagWriter(bag) as w:
        t = 10 ** 9
        for k in range(300):
            n = int(rng.integers(1, 40))
            ts = t + np.arange(n, dtype=np.int64) * 1000
            ws = rng.normal(size=(n, 6))
            w.wrench(ts, ws, frame_id=['ft_sensor', 'a', 'abc', 'longer_frame_name'][k % 4])
            w.tunnel(int(ts[-1]) + 1, 4.0)
            expect_t.append(ts)
            expect_w.append(ws)
            t = int(ts[-1]) + 1000
    got = {}
    for fast in (True, False):
        reader = ContractReader([str(bag)], fast=fast)
        for _ in reader.windows():
            pass
        assert reader.issues == [] or all('missing contract topic' in str(i) for i in reader.issues)
        got[fast] = reader.counts
    assert got[True] == got[False] and got[True]['/ft/wrench'] == sum(map(len, expect_t))
    # decode equality: run the chunk reader directly against the expected arrays
    from rosbags.rosbag2 import Reader
    from flap_bag.mcapfast import eligible_chunks, read_chunk
    with Reader(bag) as r:
        st = r.storage.storages[0]
        chunks = eligible_chunks(st)
        assert chunks
        wid = {c.id for c in st.connections if c.topic == '/ft/wrench'}
        items = [read_chunk(st, c, wid, set()) for c in chunks]
    t_all = np.concatenate([i.wrench_t_ns for i in items])
    w_all = np.concatenate([i.wrench for i in items])
    np.testing.assert_array_equal(t_all, np.concatenate(expect_t))
    np.testing.assert_array_equal(w_all, np.concatenate(expect_w))


def test_an_unfinished_recorder_segment_is_mentioned(tmp_path, one_bag):
    import shutil
    bag = tmp_path / 'rec'
    shutil.copytree(one_bag, bag)
    (bag / '.writing' / 'rec_9').mkdir(parents=True)
    (bag / '.writing' / 'rec_9' / 'rec_9.mcap').write_bytes(b'\x89MCAP0\r\n')
    rows, reader = reduce_all([bag])
    assert len(rows) == len(trials())
    assert any('unfinished segment in .writing' in str(i) and str(bag) in str(i) for i in reader.issues)


@pytest.mark.parametrize('lag', [{'wrench_lag_s': 20.0}, {'wingbeat_lag_s': 10.0}],
                         ids=['wrench_20s_after_the_events', 'wingbeats_10s_after_the_samples'])
def test_a_bag_whose_streams_were_logged_late_gives_the_prompt_bags_rows(tmp_path, one_bag, lag):
    """As recorded on a starved machine (the wrench, seen in a demo bag) and by a recorder stalled
    mid-window, which writes its backlog of /motor/wingbeat after the samples (seen in the SIGSTOP
    fault test): the samples pass END + 2 s long before the window's wingbeats are read, and the
    window must still wait for them. Same rows as the prompt bag."""
    write_campaign(tmp_path / 'late', trials(), rate_hz=500, seed=5, **lag)
    prompt, _ = reduce_all([one_bag])
    for fast in (True, False):
        late, reader = reduce_all([tmp_path / 'late'], fast=fast)
        assert reader.issues == []
        assert late.keys() == prompt.keys()
        for tid, row in late.items():
            assert row.valid and row == prompt[tid], tid
