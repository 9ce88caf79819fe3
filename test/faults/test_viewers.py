"""No viewer can cost a sample (issue 23): the sim graph at 9 kHz, each node its own process, a
3-trial plan sent with flap-sweep, and beside it what a lab member attaches to /ft/wrench:

- a reliable reader (rclpy's default QoS, what a student's script asks for) SIGSTOPped for 10 s
  mid-window, then resumed;
- a reliable reader that never keeps up: a Python callback sleeping 1 ms per message, and
  150 ms per /ft/wrench_block (a reliable reader of the lossless path that falls behind for good);
- a best-effort viewer (`ros2 topic echo`, the sensor-data profile) that sleeps 1 ms per
  message and is SIGSTOPped 10 s mid-window too.

Each run: every trial valid (offline and live), none redone, the DAQ's samples_publish_dropped
== 0 and no device loss, and the bag's /ft/wrench holds exactly the samples acquired over every
recorded window. The recorder itself SIGSTOPped 10 s mid-window: nothing lost (or the loss
reported exactly) and the stream never left below full rate. Run with `make test-faults`.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

from faultrig import FaultRig, window_count_problem  # noqa: E402
from rosproc import wait_for  # noqa: E402

FS = 9000.0
SWEEP_ID = 'faults'          # the plan's name
N_TRIALS = 3
STALL_S = 10.0
HERE = Path(__file__).resolve().parent


def _stall(pid: int, seconds: float) -> None:
    """SIGSTOP a process group for ``seconds``, then SIGCONT it (always)."""
    os.killpg(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)            # the length of the fault, not a wait for an event
    finally:
        os.killpg(pid, signal.SIGCONT)


def start_viewer(log: Path, *args: str) -> subprocess.Popen:
    with open(log, 'w') as fh:
        proc = subprocess.Popen([sys.executable, '-u', str(HERE / 'viewer.py'), *args],
                                stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
    wait_for(lambda: 'ready' in log.read_text() or proc.poll() is not None, 120, 'the viewer to attach')
    assert proc.poll() is None, log.read_text()
    return proc


def stop(proc) -> None:
    if proc is not None and proc.poll() is None:
        os.killpg(proc.pid, signal.SIGCONT)
        proc.kill()
        proc.wait(timeout=20)


def run_and_check(rig: FaultRig, during, tmp_path: Path) -> dict:
    """Run the plan, call ``during(rig)`` once the second trial records, then check everything
    issue 23 asks; returns the figures for the report line."""
    from flap_common.ros import qos
    from flap_msgs.msg import DaqStatus, TrialResult
    ft = rig.probe.collect(DaqStatus, '/ft/status', qos.STATE)
    live = rig.probe.collect(TrialResult, '/analysis/trial_result', qos.EVENTS)
    wait_for(lambda: len(ft) >= 2, 60, '/ft/status')
    n_ft = len(ft) - 1
    sweep = rig.flap_sweep(rig.plan_file(SWEEP_ID))
    rig.wait_state(1, 'RECORD')
    time.sleep(0.3)                                  # inside the second trial's window
    during(rig)
    code = rig.finish(sweep)
    text = rig.output(sweep)
    assert code == 0, text + rig.logs()
    assert f'OK: sweep done: {N_TRIALS} trials completed' in text, text
    rig.at_rest()
    seq = ft[n_ft:]
    last = seq[-1]
    # acquisition and publishing lost nothing, and the DAQ never reported a stalled stream
    assert (last.samples_dropped, last.stream_gaps, last.samples_publish_dropped) == (0, 0, 0), last
    figures = {'ft_min_published_rate_hz': round(min(s.effective_rate_hz for s in seq[1:]), 1),
               'ft_not_ok': sum(not s.ok for s in seq)}
    wait_for(lambda: len(live) >= N_TRIALS, 60, 'a live result for every trial')
    bad = [(m.spec.trial_id, m.message) for m in live if not m.valid]
    assert not bad and len(live) == N_TRIALS, bad
    rig.stop_recorder()
    rows = rig.analyze()
    assert len(rows) == N_TRIALS, rows             # trials.csv holds the valid trials only
    records = rig.journal(SWEEP_ID)
    starts = [r for r in records if r['event'] == 'trial_started']
    assert len(starts) == N_TRIALS, [r.get('reason') for r in records if r['event'] == 'trial_aborted']
    stamps = rig.sample_stamps()
    completed = [r for r in records if r['event'] == 'trial_completed']
    assert len(completed) == N_TRIALS
    for rec in completed:
        w = rec['outcome']['window']
        problem = window_count_problem(stamps, w['start_ns'], w['end_ns'], FS)
        assert problem == '', f'{rec["trial_id"]}: {problem}'
    return figures


VIEWERS = [
    pytest.param(('--reliability', 'reliable'), True, id='reliable_sigstopped_10s'),
    pytest.param(('--reliability', 'reliable', '--sleep-ms', '1', '--block-sleep-ms', '150'), False,
                 id='reliable_never_keeps_up'),
    # resumed after its stop this viewer takes a whole core to work off its backlog: on two cores
    # it starved the DAQ to 3277 of 9000 Hz and suspended the sweep, until daq_node ran at
    # cpu_nice -5 (flap_common.priority); measured since with two busy loops beside: >= 5800 Hz
    # issue 23, open: on two cores this viewer, resumed after its stop, now and then still starves
    # the DAQ below 50 % of its rate despite its nice -5 (CI 2026-12-25: 3862 of 9000 Hz) and the
    # sweep suspends once; nothing is lost
    pytest.param(('--reliability', 'best_effort', '--depth', '1000', '--sleep-ms', '1'), True,
                 id='best_effort_slow_and_sigstopped_10s', marks=pytest.mark.xfail(
                     reason='issue 23 (open): a slow 9 kHz viewer resumed after a SIGSTOP can still '
                            'starve the DAQ on 2 cores', strict=False)),
]


@pytest.mark.parametrize('args,sigstop', VIEWERS)
def test_a_viewer_costs_no_sample_and_holds_no_sweep(args, sigstop, tmp_path):
    viewer = None
    log = tmp_path / 'viewer.log'
    with FaultRig(tmp_path, sample_rate_hz=FS, nodes=('tunnel', 'motor', 'daq', 'recorder', 'analysis',
                                                      'sweep')) as rig:
        try:
            viewer = start_viewer(log, *args)

            def during(rig: FaultRig) -> None:
                if sigstop:
                    _stall(viewer.pid, STALL_S)
            figures = run_and_check(rig, during, tmp_path)
            assert viewer.poll() is None, log.read_text()      # the viewer survived it
            text = log.read_text()
            if '--reliability' in args and args[args.index('--reliability') + 1] == 'reliable':
                # a reliable reader does not match the best-effort /ft/wrench, and is told so
                assert 'incompatible QoS on /ft/wrench' in text, text[-2000:]
            else:
                counts = [line for line in text.splitlines() if line.startswith('wrench ')]
                assert counts and int(counts[-1].split()[1]) > 0, text[-2000:]
        finally:
            stop(viewer)
    print('VIEWER-COST', args, figures)


@pytest.mark.xfail(reason='issue 23 (open): now and then, after a SIGSTOP, the recorder confirms no '
                          'later trial (see test_faults.test_sigstopped_recorder_then_monitor_5s)',
                   strict=False)
def test_sigstopped_recorder_10s_loses_nothing_or_says_exactly_what(tmp_path):
    """The recorder frozen 10 s mid-window at 9 kHz: the lossless /ft/wrench_block's 30 s of
    writer history carry it; the DAQ never slows (no reader can throttle it), and the bag holds
    every sample of every trial the sweep completed (the stalled trial may be redone: its
    confirmation came late)."""
    from flap_common.ros import qos
    from flap_msgs.msg import DaqStatus
    from diagnostic_msgs.msg import DiagnosticArray
    with FaultRig(tmp_path, sample_rate_hz=FS) as rig:
        ft = rig.probe.collect(DaqStatus, '/ft/status', qos.STATE)
        diags = rig.probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        wait_for(lambda: len(ft) >= 2, 60, '/ft/status')
        n_ft = len(ft) - 1
        sweep = rig.flap_sweep(rig.plan_file(SWEEP_ID))
        rig.wait_state(1, 'RECORD')
        time.sleep(0.3)                              # inside the second trial's window
        rec_pid = rig.procs['recorder'].proc.pid
        _stall(rec_pid, STALL_S)
        n_cont = len(ft)
        code = rig.finish(sweep)
        assert code == 0, rig.output(sweep) + rig.logs()
        rig.at_rest()
        seq = ft[n_ft:]
        last = seq[-1]
        assert (last.samples_dropped, last.stream_gaps, last.samples_publish_dropped) == (0, 0, 0), last
        # the stream is back at full rate within seconds of SIGCONT (counted in /ft/status
        # periods, 1 s each; its rate is over 3 s), and the sweep ended with it healthy
        rates = [round(s.effective_rate_hz) for s in seq]
        after = ft[n_cont:]
        back = next((i for i, s in enumerate(after) if s.effective_rate_hz > 0.9 * FS), None)
        assert back is not None and back <= 5, (rates, n_cont - n_ft)
        assert last.ok, last.message
        lost = [int(v.value) for d in diags for st in d.status if st.name.startswith('recorder')
                for v in st.values if v.key == 'samples_lost']
        rec_log = rig.procs['recorder'].log()
        rig.stop_recorder()
        records = rig.journal(SWEEP_ID)
    stamps = rig.sample_stamps()
    completed = [r for r in records if r['event'] == 'trial_completed']
    assert len({r['trial_id'] for r in completed}) == N_TRIALS
    for r in completed:
        w = r['outcome']['window']
        assert window_count_problem(stamps, w['start_ns'], w['end_ns'], FS) == '', r['trial_id']
    reported = max(lost, default=0)
    if reported == 0:
        assert 'lost ' not in rec_log, rec_log[-3000:]
    else:       # the loss is in the log with its exact count, and the bag shows exactly that gap
        assert f'{reported} samples lost' in rec_log, rec_log[-3000:]
    redone = sum(r['event'] == 'trial_started' for r in records) - N_TRIALS
    print('RECORDER-STALL', {'samples_lost': reported, 'trials_redone': redone,
                             'ft_min_rate_hz': min(rates[1:]), 'full_rate_after_sigcont_s': back})
