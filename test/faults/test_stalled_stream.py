"""A suspension ends when its cause does (issue 23): the sensor stream stalls mid-window (daq_node
SIGSTOPped longer than the plan's sensor_stale_s: the whole process, as CPU starvation or a hung
driver would), the sweep suspends and makes the rig safe; once the stream is back the sweep
resumes by itself, redoes the trial it lost and completes in one run, and flap-sweep said what
it was suspended for and what it was waiting for. Run with `make test-faults`.
"""
from __future__ import annotations

import os
import signal

import pytest

pytest.importorskip('rclpy')

from faultrig import N_TRIALS, FaultRig  # noqa: E402
from rosproc import wait_for  # noqa: E402

SWEEP_ID = 'faults'


def test_a_stalled_stream_suspends_the_sweep_which_resumes_by_itself(tmp_path):
    with FaultRig(tmp_path) as rig:
        sweep = rig.flap_sweep(rig.plan_file(SWEEP_ID))
        rig.wait_state(1, 'RECORD')
        daq = rig.procs['daq'].proc.pid
        os.killpg(daq, signal.SIGSTOP)
        try:
            # the plan's sensor_stale_s is 5 s: wait for the suspension itself, not for a time
            wait_for(lambda: rig.status and rig.status[-1].state == 'SUSPENDED', 60, 'the sweep to suspend')
            wait_for(lambda: 'waiting for' in rig.output(sweep), 30, 'flap-sweep to say what it waits for')
        finally:
            os.killpg(daq, signal.SIGCONT)
        code = rig.finish(sweep)
        text = rig.output(sweep)
        assert code == 0, text + rig.logs()
        assert f'OK: sweep done: {N_TRIALS} trials completed' in text, text
        rig.at_rest()
        records = rig.journal(SWEEP_ID)
    # flap-sweep named the cause, what it waited for, and when it went on
    assert 'SUSPENDED: sensor stale: last /ft/status' in text, text
    assert 'waiting for a fresh /ft/status from daq_node' in text, text
    assert 'resumes by itself' in text and 'suspension cleared: resuming' in text, text
    assert text.index('suspension cleared: resuming') > text.index('SUSPENDED: sensor stale'), text
    # the stall cost the trial it hit (redone), nothing more
    aborted = [r['trial_id'] for r in records if r['event'] == 'trial_aborted']
    assert len(set(aborted)) <= 1, aborted
    completed = {r['trial_id'] for r in records if r['event'] == 'trial_completed'}
    assert len(completed) == N_TRIALS
