"""flap-demo end to end on a tiny plan: the whole graph as real processes, then flap-analyze.

Also: a node that fails to start is named with its log tail and nothing is left running;
Ctrl+C in the middle of the sweep stops the rig safely and leaves nothing running.
"""
import csv
import re
import signal
import subprocess
import sys
import time
from pathlib import Path


TINY_PLAN = """
name: tiny
body_configs: [half]
wings: [true, false]
wind_speeds_mps: [4.0]
frequencies_hz: [0, 4.0]
angles_deg: [-6, 6]
n_wingbeats: 4
gliding_window_s: 0.5
order: [body_config, wings, angle, wind_speed, frequency]
spin_down_between_trials: false
settle: {wind_s: 0.3, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.1, resume_s: 0.5, rig_change_s: 0.2}
tare: {when: new_angle, post_trial: false}
suspenders: {sensor_stale_s: 10.0, max_trips_per_trial: 5}   # tolerate a loaded test machine
"""


# the demo's rig is the lab's pace (a fan that settles in seconds); the test's is quicker
FAST_RIG = ('--param', 'tunnel.sim.tau_s=0.1', '--param', 'motor.acceleration_hzps=8.0',
            '--param', 'motor.pitch_rate_degps=30.0')


def demo_cmd(*args) -> list[str]:
    return [sys.executable, '-u', '-m', 'flap_sweep.cli.demo', *args]


def pids_of(output: str) -> dict[str, int]:
    return {name: int(pid) for name, pid in re.findall(r'^\s+(\w+)\s+up \(.*pid (\d+)\)', output, re.M)}


def running(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().split(')')[-1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


def run_demo(tmp_path: Path, *args, timeout=240) -> tuple[int, str]:
    proc = subprocess.run(demo_cmd(*args), cwd=tmp_path, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=timeout)
    return proc.returncode, proc.stdout


def test_tiny_plan_end_to_end(tmp_path):
    plan = tmp_path / 'tiny.yaml'
    plan.write_text(TINY_PLAN)
    out = tmp_path / 'res'
    t0 = time.monotonic()
    code, text = run_demo(tmp_path, '--plan', str(plan), '--out', str(out), *FAST_RIG)
    took = time.monotonic() - t0
    assert code == 0, text
    assert 'sweep complete' in text, text
    assert '8/8 trials' in text, text
    pids = pids_of(text)
    assert set(pids) == {'recorder', 'daq', 'motor', 'tunnel', 'analysis', 'sweep', 'foxglove'}, text
    assert not [n for n, p in pids.items() if running(p)], 'processes left running'
    # the bag is complete and analysable, and the table was printed
    assert (out / 'bag' / 'metadata.yaml').exists() and not (out / 'bag' / '.writing').exists()
    assert 'pitch stability slope vs Strouhal number' in text, text
    with open(out / 'slopes.csv', newline='') as fh:
        slopes = list(csv.DictReader(fh))
    assert {float(r['frequency_hz']) for r in slopes} == {0.0, 4.0}, slopes
    for r in slopes:
        assert int(r['n_angles']) == 2 and r['slope_per_deg'] not in ('', 'nan')
    with open(out / 'trials.csv', newline='') as fh:
        trials = list(csv.DictReader(fh))
    assert len(trials) == 8
    assert list(out.glob('*.png')), 'no figures written'
    assert f'results in {out}/' in text
    assert_live_results_equal_offline(out / 'bag')
    print(f'tiny demo took {took:.0f} s')


def assert_live_results_equal_offline(bag: Path) -> None:
    """The TrialResults analysis_node published during the run (recorded in the bag) equal,
    to the bit, the offline reduction of the same bag (issue 7: one code path)."""
    from rosbags.highlevel import AnyReader

    from flap_analysis.bagreader import ContractReader
    from flap_bag.msgdefs import build_typestore
    from flap_analysis.reduction import reduce_trial

    store, _ = build_typestore()
    live = {}
    with AnyReader([bag], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.topic == '/analysis/trial_result']
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            live[msg.spec.trial_id] = msg
    offline = {w.spec.trial_id: reduce_trial(w, w.rig) for _src, w in ContractReader([bag]).windows()}
    assert len(live) == len(offline) == 8, (sorted(live), sorted(offline))
    # every trial, body-only and wings-on, gliding and flapping (issue 13.5: a body-only one differed)
    assert {(r.wings_attached, r.frequency_hz > 0) for r in offline.values()} == \
        {(True, True), (True, False), (False, True), (False, False)}
    for tid, row in offline.items():
        msg = live[tid]
        assert msg.valid and row.valid, (tid, msg.message, row.message)
        for field in ('cl', 'cd', 'cm_le', 'cl_std', 'cd_std', 'cm_le_std', 'strouhal'):
            a, b = getattr(msg, field), getattr(row, field)
            assert a == b or (a != a and b != b), f'{tid}.{field}: live {a!r} != offline {b!r}'
        assert msg.n_wingbeats_used == row.n_wingbeats_used, tid
        assert (msg.body_subtracted, msg.message) == (row.body_subtracted, row.message), tid


def test_a_node_that_fails_to_start_is_named_and_nothing_is_left(tmp_path):
    out = tmp_path / 'res'
    code, text = run_demo(tmp_path, '--out', str(out), '--param', 'daq.sample_rate_hz=-5.0',
                          timeout=180)
    assert code == 1, text
    assert 'node daq failed to start' in text, text
    assert 'sample_rate_hz' in text, 'the log tail of the failing node is shown'
    assert 'nodes stopped: recorder' in text
    pids = pids_of(text)
    assert 'recorder' in pids and not [n for n, p in pids.items() if running(p)]


def test_ctrl_c_mid_sweep_stops_the_rig_and_leaves_nothing(tmp_path):
    plan = tmp_path / 'tiny.yaml'
    plan.write_text(TINY_PLAN)
    out = tmp_path / 'res'
    log = open(tmp_path / 'demo.out', 'w')
    proc = subprocess.Popen(demo_cmd('--plan', str(plan), '--out', str(out), *FAST_RIG), cwd=tmp_path,
                            stdout=log, stderr=subprocess.STDOUT)
    text = ''
    deadline = time.monotonic() + 150
    while '[2/8]' not in text:                 # the sweep is under way
        assert proc.poll() is None, text
        assert time.monotonic() < deadline, text
        time.sleep(0.2)
        text = (tmp_path / 'demo.out').read_text()
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    text = (tmp_path / 'demo.out').read_text()
    assert 'stopping the rig safely' in text
    pids = pids_of(text)
    assert len(pids) == 7 and not [n for n, p in pids.items() if running(p)], text
    motor_log = (out / 'logs' / 'motor.log').read_text()
    assert 'shutdown: wings stopped' in motor_log, 'the wings were not ramped to a stop'
    assert 'CHECK THE' not in motor_log + (out / 'logs' / 'sweep.log').read_text()
    assert (out / 'bag' / 'metadata.yaml').exists(), 'the bag of the interrupted run is readable'
