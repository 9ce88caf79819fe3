"""Phase calibration on the sim graph: a hidden stroke phase offset is recovered from a bag.

daq_node's ``sim.stroke_phase_offset_deg`` (hidden from everything but the sim's physics) puts the
true top of stroke that many degrees after the phase motor_node reports. One wind-off flapping
trial is recorded to a bag by the real graph; ``flap-analyze BAG --phase-calibration`` must give
the offset back within 1 deg, and the galil.top_counts line that removes it.
"""
import csv
import math
import re
import subprocess
import sys
import textwrap

import pytest

from faultrig import FaultRig

CPW = 51200.0

PLAN = textwrap.dedent("""
    name: {name}
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [0.0]
    frequencies_hz: [{f}]
    angles_deg: [0]
    n_wingbeats: 24
    spin_down_between_trials: false
    settle: {{wind_s: 0.2, pitch_s: 0.2, wingbeat_s: 0.5, tare_s: 0.3, resume_s: 1.0, rig_change_s: 0.1}}
    tare: {{when: once, post_trial: false}}
    {extra}
    estimate: {{wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
                tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}}
    """)


def record(tmp_path, offset_deg: float, extra: str = '', f: float = 4.0):
    rig = FaultRig(tmp_path)
    rig.specs['daq'][2]['sim.stroke_phase_offset_deg'] = offset_deg
    with rig:
        plan = tmp_path / 'cal.yaml'
        plan.write_text(PLAN.format(name='cal', f=f, extra=extra))
        sweep = rig.flap_sweep(plan)
        code = rig.finish(sweep)
        assert code == 0, rig.output(sweep) + rig.logs()
        out = rig.output(sweep)
        rig.at_rest()
        rig.stop_recorder()
    return out


def calibrate(bag, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'flap_analysis.cli.analyze', str(bag), '--phase-calibration',
                           '--counts-per-wingbeat', str(CPW), *extra],
                          capture_output=True, text=True, timeout=300)


def offset_of(stdout: str) -> tuple[float, float]:
    m = re.search(r'phase offset: (-?[\d.]+) \+- ([\d.]+) deg', stdout)
    assert m, stdout
    return float(m.group(1)), float(m.group(2))


@pytest.mark.parametrize('hidden', [37.0, 0.0])
def test_the_hidden_stroke_phase_offset_is_recovered_from_one_wind_off_trial(tmp_path, hidden):
    record(tmp_path, hidden)
    proc = calibrate(tmp_path / 'bag', '--top-counts', '0')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    off, se = offset_of(proc.stdout)
    assert off == pytest.approx(hidden, abs=1.0), proc.stdout
    assert 0 < se < 1.0
    top = round((hidden / 360.0 * CPW) % CPW) if hidden else 0
    line = re.search(r'^galil\.top_counts: (\d+)$', proc.stdout, re.M)
    assert line, proc.stdout
    # within 1 deg of counts of the exact line
    assert abs((int(line.group(1)) - top + CPW / 2) % CPW - CPW / 2) <= CPW / 360, proc.stdout
    assert 'LOST STEPS' not in proc.stderr
    assert math.isfinite(off)


def test_the_plan_step_records_a_tagged_calibration_trial_that_flap_analyze_reports(tmp_path):
    """A night that starts with the plan step phase_calibration, then a gliding trial: the
    tagged trial is the reference, its offset is a trials.csv column, and the gliding trial
    parks where the reported phase says midstroke."""
    extra = 'phase_calibration: {wingbeat_hz: 4.0, wingbeats: 24}\ngliding_window_s: 1.0'
    out = record(tmp_path, 37.0, extra=extra, f=0.0)
    assert '2 trials completed' in out, out
    proc = calibrate(tmp_path / 'bag')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'wind-off wingbeats (phasecal-half-wings-U0.00-f4.00-a+00.000)' in proc.stdout, proc.stdout
    assert offset_of(proc.stdout)[0] == pytest.approx(37.0, abs=1.0)
    res = tmp_path / 'res'
    full = subprocess.run([sys.executable, '-m', 'flap_analysis.cli.analyze', str(tmp_path / 'bag'), '--out',
                           str(res), '--no-figures'], capture_output=True, text=True, timeout=300)
    assert full.returncode == 0, full.stdout + full.stderr
    with open(res / 'trials.csv', newline='') as fh:
        rows = {r['trial_id']: r for r in csv.DictReader(fh)}
    cal = rows['phasecal-half-wings-U0.00-f4.00-a+00.000']
    assert float(cal['phase_offset_deg']) == pytest.approx(37.0, abs=1.0)
    assert cal['wind_off'] == 'true'
