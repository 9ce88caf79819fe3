"""Bad input: each problem gets a clear message naming the bag/trial; good trials are still reported."""
import csv
import re
import math
import os


from flap_analysis.cli.analyze import main
from support.synthetic import SetTruth, campaign_trials, with_changes, write_campaign
from flap_common import topics

SETS = {('half', 4.0, 0.0): SetTruth(-0.6, 0.0), ('half', 4.0, 3.0): SetTruth(-0.8, 0.0)}
ANGLES = [math.radians(a) for a in (-8, 0, 8)]


def small_trials():
    return campaign_trials(SETS, ANGLES, SetTruth(0.2, 0.0), n_wingbeats=6, glide_s=1.0, with_body=False)


def analyze(capsys, *args):
    code = main([*map(str, args), '--no-figures'])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def trial_ids(out_dir):
    with open(out_dir / 'trials.csv') as fh:
        return {r['trial_id'] for r in csv.DictReader(fh)}


def test_missing_contract_topic(tmp_path, capsys):
    bag = tmp_path / 'nowb'
    write_campaign(bag, small_trials(), rate_hz=300,
                   topics_=[topics.FT_WRENCH, topics.TUNNEL_STATE, topics.SWEEP_EVENTS, topics.RIG_DESCRIPTION])
    code, out, err = analyze(capsys, bag, '--out', tmp_path / 'o')
    assert code == 0                                               # gliding trials are usable
    assert f'{bag}: missing contract topic /motor/wingbeat' in err
    assert "'half-U4-f3-a+8.0-wings'" in err and 'only 0 complete wingbeats' in err
    ids = trial_ids(tmp_path / 'o')
    assert ids == {t.spec.trial_id for t in small_trials() if t.spec.frequency_hz == 0}


def test_unknown_message_types(tmp_path, capsys, monkeypatch):
    bag = tmp_path / 'odd'
    write_campaign(bag, small_trials(), rate_hz=300)
    from support.bagwriter import ContractBagWriter
    odd = tmp_path / 'odd2'
    with ContractBagWriter(odd, types={topics.MOTOR_WINGBEAT: 'other_msgs/msg/Beat'},
                           without_definitions=(topics.TUNNEL_STATE,)) as w:
        w.tunnel(1, 4.0)
    empty = tmp_path / 'no_msgs'
    empty.mkdir()
    monkeypatch.setenv('FLAP_MSGS_DIR', str(empty))               # only the bags' own definitions
    code, out, err = analyze(capsys, bag, odd, '--out', tmp_path / 'o')
    assert code == 0
    assert f'{odd}: topic /motor/wingbeat has type other_msgs/msg/Beat, the contract says flap_msgs/msg/Wingbeat' in err
    assert trial_ids(tmp_path / 'o') == {t.spec.trial_id for t in small_trials()}
    code, out, err = analyze(capsys, odd, '--out', tmp_path / 'o2')   # that bag alone holds no trial
    assert code == 1 and 'nothing usable' in err


def test_undefined_flap_type_is_named(tmp_path, capsys, monkeypatch):
    from support.bagwriter import ContractBagWriter
    bag = tmp_path / 'bare'
    with ContractBagWriter(bag, without_definitions=(topics.MOTOR_WINGBEAT,)) as w:
        w.wingbeat(5, 1)
    empty = tmp_path / 'no_msgs'
    empty.mkdir()
    monkeypatch.setenv('FLAP_MSGS_DIR', str(empty))
    code, out, err = analyze(capsys, bag, '--out', tmp_path / 'o')
    assert f'{bag}: unknown message type flap_msgs/msg/Wingbeat on /motor/wingbeat' in err
    assert code == 1


def _mcap(bag_dir):
    (f,) = [p for p in bag_dir.iterdir() if p.suffix == '.mcap']
    return f


def test_truncated_file_keeps_the_complete_trials(tmp_path, capsys):
    bag = tmp_path / 'full'
    trials = small_trials()
    write_campaign(bag, trials, rate_hz=3000)          # several MCAP chunks
    data = _mcap(bag).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * 0.6)])
    code, out, err = analyze(capsys, cut, '--out', tmp_path / 'o')
    assert code == 0
    assert f'{cut}: truncated or corrupt MCAP' in err
    ids = trial_ids(tmp_path / 'o')
    assert 0 < len(ids) < len(trials)
    assert ids <= {t.spec.trial_id for t in trials}


def test_corrupt_middle_is_reported(tmp_path, capsys):
    bag = tmp_path / 'full'
    trials = small_trials()
    write_campaign(bag, trials, rate_hz=3000)
    f = _mcap(bag)
    data = bytearray(f.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 4000] = os.urandom(4000)
    f.write_bytes(bytes(data))
    code, out, err = analyze(capsys, bag, '--out', tmp_path / 'o')
    assert str(bag) in err and ('corrupt' in err)
    assert code == 0 and len(trial_ids(tmp_path / 'o')) >= 1


def test_short_trials_nans_and_aborts_are_named(tmp_path, capsys):
    trials = small_trials()
    ids = [t.spec.trial_id for t in trials]
    short = ids.index('half-U4-f3-a+0.0-wings')
    nan = ids.index('half-U4-f0-a+8.0-wings')
    abort = ids.index('half-U4-f3-a-8.0-wings')
    trials[short] = with_changes(trials[short], drop_wingbeats_after=4)
    trials[nan] = with_changes(trials[nan], nan_samples=3)
    trials[abort] = with_changes(trials[abort], abort=True)
    bag = tmp_path / 'bad'
    write_campaign(bag, trials, rate_hz=300)
    code, out, err = analyze(capsys, bag, '--out', tmp_path / 'o')
    assert code == 0
    assert re.search(r"bad: trial 'half-U4-f3-a\+0.0-wings' \(sweep 'synthetic'\): only [0-3] complete "
                     r"wingbeats inside the window \(\d /motor/wingbeat stamps\), 6 asked", err)
    assert f'{bag}: ' in err and "trial 'half-U4-f0-a+8.0-wings'" in err and 'NaN' in err
    assert "trial 'half-U4-f3-a-8.0-wings' (sweep 'synthetic'): ABORTed" in err
    assert trial_ids(tmp_path / 'o') == set(ids) - {ids[short], ids[nan], ids[abort]}
    summary = (tmp_path / 'o' / 'summary.md').read_text()
    assert all(ids[k] in summary for k in (short, nan, abort))


def test_nothing_usable_and_bad_paths(tmp_path, capsys):
    code, out, err = analyze(capsys, tmp_path / 'nope', '--out', tmp_path / 'o')
    assert code == 1 and f'{tmp_path / "nope"}: no such file or directory' in err
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap at all')
    code, out, err = analyze(capsys, junk, '--out', tmp_path / 'o')
    assert code == 1 and f'{junk}: cannot open the bag' in err


def test_bad_rig_file(tmp_path, capsys):
    bag = tmp_path / 'b'
    write_campaign(bag, small_trials()[:1], rate_hz=300)
    rig = tmp_path / 'rig.yaml'
    rig.write_text('chord_m: 0.1\nwingspan: 3\n')
    code, out, err = analyze(capsys, bag, '--out', tmp_path / 'o', '--rig', rig)
    assert code == 2 and 'wingspan' in err and str(rig) in err


def test_wrench_in_another_frame_is_flagged(tmp_path, capsys):
    from support.bagwriter import ContractBagWriter
    import numpy as np
    bag = tmp_path / 'frame'
    with ContractBagWriter(bag) as w:
        w.wrench(np.arange(5, dtype=np.int64) + 10, np.zeros((5, 6)), frame_id='sensor_raw')
    code, out, err = analyze(capsys, bag, '--out', tmp_path / 'o')
    assert f"{bag}: /ft/wrench is in frame 'sensor_raw', the contract says 'ft_sensor'" in err
