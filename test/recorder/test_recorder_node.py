"""recorder_node as a real process over DDS: zero loss at 9 kHz, kill -9 safety, resume, bad input."""
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from bagtools import TS, read_bag, read_segment, wrench_indices
from rosproc import NodeProcess, thread_nices, wait_for
from flap_bag.segments import recover

SOURCE = str(Path(__file__).parent / 'wrench_source.py')
READY = 'recording '


def start_recorder(bag: Path, log_dir: Path, **params) -> NodeProcess:
    rec = NodeProcess('flap_sweep', 'recorder_node', {'bag_path': str(bag), **params},
                      log_dir=log_dir).start()
    wait_for(lambda: READY in rec.log() or not rec.alive(), 60, 'the recorder ready line')
    assert rec.alive(), rec.log()
    return rec


def run_source(log_dir: Path, duration: float, trial_s: float = 1.0, *extra: str) -> subprocess.Popen:
    log = open(log_dir / f'source-{time.monotonic_ns()}.log', 'w')
    proc = subprocess.Popen([sys.executable, '-u', SOURCE, '--duration', str(duration),
                             '--trial-s', str(trial_s), *extra], stdout=log, stderr=subprocess.STDOUT)
    proc.log_path = Path(log.name)
    return proc


def source_lines(proc) -> list[tuple[int, int, int]]:
    """(last index published, wall ns, trials ended) progress lines of the source."""
    return [(int(a), int(b), int(c)) for a, b, c in
            re.findall(r'published (\d+) (\d+) trials_ended (\d+)', proc.log_path.read_text())]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_records_9khz_without_losing_a_sample_and_splits_per_trial(tmp_path, storage):
    bag = tmp_path / 'bag'
    rec = start_recorder(bag, tmp_path, storage=storage)
    try:
        src = run_source(tmp_path, duration=3.0, trial_s=1.0)
        assert src.wait(timeout=90) == 0, src.log_path.read_text()
        # no grace period: the recorder drains what DDS still holds before it closes
    finally:
        assert rec.stop(timeout=30) == 0, rec.log()
    n_published = source_lines(src)[-1][0] + 1
    assert n_published == 27000
    whole = read_bag(bag)
    assert wrench_indices(whole) == list(range(n_published)), 'samples lost or reordered'
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in whole['/ft/wrench']]
    steps = {b - a for a, b in zip(stamps, stamps[1:])}
    assert steps <= {111111, 111112}, 'stamps not contiguous at 9 kHz'
    ends = [m for _, m in whole['/sweep/events'] if m.event == 1]
    files = sorted(bag.glob('*.mcap' if storage == 'mcap' else '*.db3'))
    assert len(ends) >= 1 and len(files) >= len(ends)
    for f in files if storage == 'mcap' else []:   # each segment alone: rig + whole trials
        seg = read_segment(f)
        assert len(seg['/rig/description']) == 1, f.name
        kinds = [m.event for _, m in seg.get('/sweep/events', [])]
        assert kinds in ([0, 1], [], [0]), f'{f.name} splits a trial: events {kinds}'
    # offered QoS of the publishers made it into the metadata
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in info['topics_with_message_count']}
    # /ft/wrench is stored with the live topic's profile (best effort: SENSOR_DATA here, as the
    # source publishes blocks only), what `ros2 bag play` offers again; the samples came lossless
    assert qos['/ft/wrench'][0]['reliability'] == 'best_effort'
    assert qos['/rig/description'][0]['durability'] == 'transient_local'


def _recorder_on_disk(diags: list) -> int:
    """The largest /ft/wrench count the recorder has reported as on disk (flushed or closed)."""
    best = 0
    for arr in list(diags):
        for st in arr.status:
            if st.hardware_id.startswith('recorder:'):
                values = {kv.key: kv.value for kv in st.values}
                best = max(best, int(values.get('on_disk /ft/wrench', 0)))
    return best


def _check_priority(pid: int, diags: list) -> None:
    """The recorder's threads run at its cpu_nice (-3), and its 'bag' diagnostics say so (or,
    for a user who may not raise priorities, say why not)."""
    import os
    bag_values = [{kv.key: kv.value for kv in st.values} for arr in list(diags) for st in arr.status
                  if st.hardware_id.startswith('recorder:') and 'cpu_nice' in {kv.key for kv in st.values}]
    assert bag_values, 'no cpu_nice on the recorder diagnostics'
    nices = set(thread_nices(pid))
    if os.geteuid() == 0:
        assert nices == {-3} and bag_values[-1]['cpu_nice'] == '-3', (nices, bag_values[-1])
    else:
        assert 'cpu_priority' in bag_values[-1] or nices == {-3}, bag_values[-1]


def test_kill9_keeps_every_confirmed_trial_and_everything_reported_on_disk(tmp_path):
    """Loss after a kill -9 is bounded by what the recorder itself said, not by a clock:
    every trial it confirmed on /recorder/trials is in the closed segments as they are, and
    recovery gives back at least every /ft/wrench sample its /diagnostics reported on disk."""
    from diagnostic_msgs.msg import DiagnosticArray
    from flap_msgs.msg import TrialEvent
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosproc import Probe

    bag = tmp_path / 'bag'
    latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with Probe('kill9_probe') as probe:
        diags = probe.collect(DiagnosticArray, '/diagnostics', 50)
        confirmed = probe.collect(TrialEvent, '/recorder/trials', latched)
        rec = start_recorder(bag, tmp_path, flush_period_s=0.5)
        src = run_source(tmp_path, duration=6.0, trial_s=1.0)
        try:
            # two whole trials confirmed and a flushed open segment past the last of them
            wait_for(lambda: len(confirmed) >= 2 and _recorder_on_disk(diags) > 9000 * 2.5, 90,
                     'two confirmed trials and 2.5 s of samples reported on disk')
            trials = [(m.spec.trial_id, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
                      for m in list(confirmed)]
            on_disk = _recorder_on_disk(diags)
            _check_priority(rec.proc.pid, diags)
            rec.proc.send_signal(signal.SIGKILL)
            rec.proc.wait(timeout=10)
        finally:
            src.wait(timeout=60)
            rec.stop()

    # 1. readable as it is: the closed segments hold every confirmed trial, END and samples
    before = read_bag(bag)
    got = wrench_indices(before)
    assert got == list(range(len(got))), 'a gap in the closed segments'
    ends = {m.spec.trial_id for _, m in before['/sweep/events'] if m.event == 1}
    last_stamp = max(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in before['/ft/wrench'])
    for trial_id, end_ns in trials:
        assert trial_id in ends, f'confirmed trial {trial_id} is not in the closed segments'
        assert last_stamp >= end_ns, f'confirmed trial {trial_id} lacks samples up to its END'
    # 2. recovery: at least everything the recorder reported on disk before the kill
    recovered = recover(bag, TS)
    assert len(recovered) <= 1        # (none if the kill came right after a roll)
    got = wrench_indices(read_bag(bag))
    assert got == list(range(len(got))), 'a gap in the recovered samples'
    assert len(got) >= on_disk, f'recovered {len(got)} samples; the recorder had reported {on_disk} on disk'


def test_restart_on_the_same_bag_recovers_and_appends(tmp_path):
    bag = tmp_path / 'bag'
    rec = start_recorder(bag, tmp_path, flush_period_s=0.5)
    src = run_source(tmp_path, duration=2.5, trial_s=10.0)
    wait_for(lambda: any(k > 9000 for k, _, _ in source_lines(src)), 60, '1 s of samples')
    time.sleep(0.7)
    rec.proc.send_signal(signal.SIGKILL)
    rec.proc.wait(timeout=10)
    src.wait(timeout=60)
    rec2 = start_recorder(bag, tmp_path)
    assert 'recovered 1 unfinished segment' in rec2.log()
    assert rec2.stop(timeout=30) == 0
    got = wrench_indices(read_bag(bag))
    assert len(got) > 9000 and got == list(range(len(got)))
    assert not (bag / '.writing').exists()


def test_bad_parameters_exit_with_a_clear_error(tmp_path):
    rec = NodeProcess('flap_sweep', 'recorder_node',
                      {'bag_path': str(tmp_path / 'b'), 'topics': ['/ft/wrench', '/no/such']},
                      log_dir=tmp_path).start()
    assert rec.wait(timeout=60) == 2
    assert "cannot record ['/no/such']" in rec.log()
    rec.stop()
    (tmp_path / 'afile').write_text('')
    rec = NodeProcess('flap_sweep', 'recorder_node', {'bag_path': str(tmp_path / 'afile')},
                      log_dir=tmp_path).start()
    assert rec.wait(timeout=60) == 2
    assert 'not a directory' in rec.log()
    rec.stop()


def test_zero_loss_against_the_real_daq_node(tmp_path):
    """Every sample of the sim daq_node's /ft/wrench, checked against its WrenchBlock indices."""
    bag = tmp_path / 'bag'
    rec = start_recorder(bag, tmp_path, topics=['/ft/wrench', '/ft/wrench_block', '/ft/status',
                                                '/ft/tare_offsets'])
    daq = NodeProcess('flap_daq', 'daq_node', {'backend': 'sim', 'sample_rate_hz': 9000.0},
                      log_dir=tmp_path).start()
    try:
        wait_for(lambda: 'streaming' in daq.log() or not daq.alive(), 60, 'daq_node streaming')
        assert daq.alive(), daq.log()
        time.sleep(4.0)
    finally:
        daq.stop(timeout=30)
        time.sleep(1.0)
        assert rec.stop(timeout=30) == 0, rec.log()
    whole = read_bag(bag)
    fs = 9000.0

    def ns(stamp):
        return stamp.sec * 10**9 + stamp.nanosec
    wrench = [ns(m.header.stamp) for _, m in whole['/ft/wrench']]
    assert len(wrench) > 1000, f'only {len(wrench)} samples in 4 s'   # (the sim DAQ slows under load)
    blocks = [m for _, m in whole['/ft/wrench_block']]
    indices = [(b.first_index, len(b.fx)) for b in blocks]
    for (i0, n0), (i1, _) in zip(indices, indices[1:]):
        assert i1 == i0 + n0, 'the DAQ itself skipped samples'
    # every sample the blocks account for, within the span both topics were recorded over, is in
    # /ft/wrench (the two subscriptions match at slightly different times after start-up)
    # each block on its own host-timeline rate (the clock model, issue 21)
    block_stamps = [ns(b.header.stamp) + round(k * 1e9 / b.sample_rate_hz) for b in blocks for k in range(len(b.fx))]
    # the two stamp computations of one sample may differ by a nanosecond of rounding: the span's
    # ends take a quarter of a sample period either way (far from the neighbouring samples)
    tol = 0.25e9 / fs
    lo, hi = max(wrench[0], block_stamps[0]) - tol, min(wrench[-1], block_stamps[-1]) + tol
    span = [t for t in block_stamps if lo <= t <= hi]
    wrench = [t for t in wrench if lo <= t <= hi]
    assert len(span) > 1000
    assert len(wrench) == len(span), f'{len(span) - len(wrench)} samples missing from /ft/wrench'
    worst = max(abs(a - b) for a, b in zip(wrench, span))
    assert worst < 2000, f'wrench stamps do not line up with the block indices ({worst} ns)'
    assert len(whole['/ft/tare_offsets']) >= 1


def test_a_stalled_recorder_catches_up_without_loss(tmp_path):
    """A recorder frozen for 5 s (disk stall, CPU starvation) loses nothing: the reliable
    /ft/wrench_block with deep writer and reader histories (qos.blocks) carries it. Its
    /recorder/disk says how far it has written (the sweep waits on that): never backwards, and
    in the end the stamp of the last sample in the bag."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from flap_common.ros import qos
    from rosproc import Probe

    def written(status) -> int:
        return int(dict((kv.key, kv.value) for kv in status.values)['written_through_ns'])

    bag = tmp_path / 'bag'
    with Probe('catchup_probe') as probe:
        disk = probe.collect(DiagnosticStatus, '/recorder/disk', qos.LATCHED)
        rec = start_recorder(bag, tmp_path)
        try:
            src = run_source(tmp_path, duration=7.0, trial_s=10.0)
            wait_for(lambda: any(k > 9000 for k, _, _ in source_lines(src)), 60, '1 s of samples')
            rec.proc.send_signal(signal.SIGSTOP)
            time.sleep(5.0)
            rec.proc.send_signal(signal.SIGCONT)
            assert src.wait(timeout=90) == 0, src.log_path.read_text()
            n = len(disk)                # the recorder has all: three statuses alike, past the end
            wait_for(lambda: len(disk) >= n + 3 and written(disk[-1]) == written(disk[-2])
                     == written(disk[-3]) > 0, 60, '/recorder/disk to stop advancing after the source ended')
            seen = [written(d) for d in list(disk)]
        finally:
            rec.proc.send_signal(signal.SIGCONT)
            assert rec.stop(timeout=30) == 0, rec.log()
    whole = read_bag(bag)
    got = wrench_indices(whole)
    assert got == list(range(63000)), f'{63000 - len(set(got))} samples lost across the stall'
    assert seen == sorted(seen)          # (how many distinct values depends on the machine's pace)
    last = max(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in whole['/ft/wrench'])
    assert seen[-1] == last


def test_a_block_stream_that_stops_while_the_daq_counts_on_is_resubscribed_and_the_loss_counted(tmp_path):
    """No block for 6 s while /ft/status counts on (what a reader that stopped receiving sees):
    the recorder says so, subscribes afresh, records the blocks that follow, and the samples it
    reports lost are exactly those missing from the bag."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from flap_common.ros import qos
    from rosproc import Probe
    bag = tmp_path / 'bag'
    rec = start_recorder(bag, tmp_path)
    with Probe() as probe:
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        try:
            src = run_source(tmp_path, 10.0, 1.0, '--mute', '1:7')
            assert src.wait(timeout=120) == 0, src.log_path.read_text()
            wait_for(lambda: 'subscribing afresh' in rec.log(), 10, 'the resubscription')
        finally:
            assert rec.stop(timeout=30) == 0, rec.log()
    log = rec.log()
    assert 'no /ft/wrench_block for' in log and 'resubscription 1' in log, log[-3000:]
    got = wrench_indices(read_bag(bag))
    n_published = source_lines(src)[-1][0] + 1
    missing = n_published - len(set(got))
    assert got == sorted(got) and got[-1] == n_published - 1
    assert missing >= 6 * 9000 - 9000 // 10, missing       # the 6 s muted (a block of slack)
    reported = [int(v.value) for d in diags for st in d.status if st.hardware_id.startswith('recorder:')
                for v in st.values if v.key == 'samples_lost']
    assert max(reported) == missing, (max(reported), missing)
    resub = [st for d in diags for st in d.status if 'resubscribed' in st.message]
    assert resub and resub[0].level in (DiagnosticStatus.ERROR, b'\x02'), resub
