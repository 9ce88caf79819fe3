"""Sensor mounting (issue 11): a yawed cell gives the paper's slopes; --mounting recovers the mounting."""
import math
import re
import subprocess

import numpy as np
import pytest

import truth
from flap_analysis.mounting import fit_mounting, model
from flap_analysis.trialspec import TrialSpec
from flap_common.rig import Rig, rotation_rpy
from rosproc import executable
from support.synthetic import SyntheticTrial, write_campaign

LAB_MOUNTING = (math.radians(1.0), 0.0, math.radians(205.0))   # roll 1 deg, yaw 205 deg
ANALYZE = executable('flap_analysis', 'flap_analyze')


def test_rotation_is_rz_ry_rx_and_the_rig_checks_it():
    r = rotation_rpy(0.0, 0.0, math.pi / 2)
    assert r @ [1, 0, 0] == pytest.approx([0, 1, 0])          # yaw 90: sensor x is body y
    r = rotation_rpy(0.1, 0.2, 0.3)
    rz = rotation_rpy(0, 0, 0.3)
    ry = rotation_rpy(0, 0.2, 0)
    rx = rotation_rpy(0.1, 0, 0)
    assert r == pytest.approx(rz @ ry @ rx)
    assert Rig(sensor_rpy_rad=[0.1, 0.2, 0.3]).sensor_rpy_rad == (0.1, 0.2, 0.3)
    with pytest.raises(ValueError, match='sensor_rpy_rad'):
        Rig(sensor_rpy_rad=(0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match='sensor_rpy_rad'):
        Rig(sensor_rpy_rad=(0.0, 0.0))

    class OldMsg:            # a description recorded before sensor_rpy_rad existed: aligned
        chord_m, span_m, tip_radius_m, amplitude_rad = 0.1, 0.25, 0.313, math.pi / 6
        wing_area_m2, le_offset_m, sensor_serial = 0.05, 0.063, 'FT43243'
    assert Rig.from_msg(OldMsg()).sensor_aligned


def test_fit_recovers_a_mounting_from_noisy_means():
    alpha = np.radians(np.linspace(-16, 16, 49))
    for rpy in (LAB_MOUNTING, (math.radians(-2.0), math.radians(3.0), math.radians(-20.0)), (0.0, 0.0, 0.0)):
        w = model(np.array([*rpy, 5.0, 0.04, 0.002, -0.03]), alpha) + np.array([0.3, -0.2, 5.0, 0.01, 0.2, 0.0])
        w += np.random.default_rng(3).normal(0, 2e-4, w.shape) * [1, 1, 1, 0.1, 0.1, 0.1]
        fit = fit_mounting(alpha, w)
        got = np.array(fit.rpy_rad)
        diff = (got - np.array(rpy) + math.pi) % (2 * math.pi) - math.pi
        assert np.degrees(np.abs(diff)).max() < 0.1, (np.degrees(got), rpy)
        assert fit.weight_n == pytest.approx(5.0, rel=1e-3)
    with pytest.raises(ValueError, match='at least 5'):
        fit_mounting(alpha[:3], w[:3])


def _mounting_sweep(rpy, weight=6.0, com=(0.04, 0.0, -0.03)):
    trials = []
    for a_deg in np.linspace(-16, 16, 49):
        a = math.radians(a_deg)
        f_b = weight * np.array([-math.sin(a), 0.0, -math.cos(a)])
        t_b = np.cross(com, f_b)
        spec = TrialSpec(trial_id=f'mount-a{a_deg:+.2f}', body_config='half', wings_attached=True,
                         wind_speed_mps=0.0, frequency_hz=0.0, pitch_rad=a, duration_s=1.5)
        trials.append(SyntheticTrial(spec, 0.0, 0.0, 0.0, body_wrench=tuple(f_b) + tuple(t_b)))
    return trials


def test_flap_analyze_mounting_recovers_yaw_205_roll_1_from_a_bag(tmp_path):
    # the tare at the first angle leaves a constant offset: the fit does not care
    write_campaign(tmp_path / 'bag', _mounting_sweep(LAB_MOUNTING), rate_hz=1000, noise=0.01, periodic=0.0,
                   seed=5, sensor_rpy_rad=None)
    # the bag's /rig/description says aligned: what a lab records before calibrating
    proc = subprocess.run([ANALYZE, str(tmp_path / 'bag'), '--mounting'], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    got = {k: float(v) for k, v in re.findall(r'^\s+(roll|pitch|yaw)\s+([+-]\d+\.\d+)', proc.stdout, re.M)}
    # the synthetic writer above mounted nothing: the fit must say aligned
    assert all(abs(v) < 0.1 for v in got.values()), proc.stdout
    write_campaign(tmp_path / 'bag2', _mounting_sweep(LAB_MOUNTING), rate_hz=1000, noise=0.01, periodic=0.0,
                   seed=5, sensor_rpy_rad=LAB_MOUNTING, rig=Rig())
    proc = subprocess.run([ANALYZE, str(tmp_path / 'bag2'), '--mounting'], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    got = {k: float(v) for k, v in re.findall(r'^\s+(roll|pitch|yaw)\s+([+-]\d+\.\d+)', proc.stdout, re.M)}
    assert got['roll'] == pytest.approx(1.0, abs=0.1), proc.stdout
    assert got['pitch'] == pytest.approx(0.0, abs=0.1), proc.stdout
    assert (got['yaw'] - 205.0 + 180) % 360 - 180 == pytest.approx(0.0, abs=0.1), proc.stdout
    line = re.search(r'sensor_rpy_rad: \[([^\]]+)\]', proc.stdout)
    assert line, proc.stdout
    rig = Rig.from_mapping({'sensor_rpy_rad': [float(v) for v in line.group(1).split(',')]})
    assert np.allclose(rotation_rpy(*rig.sensor_rpy_rad), rotation_rpy(*LAB_MOUNTING), atol=2e-3)
    assert 'residual RMS' in proc.stdout


def test_mounting_without_a_wind_off_sweep_says_what_to_run(tmp_path):
    write_campaign(tmp_path / 'bag', truth.trials()[:6], rate_hz=200, noise=0.002, seed=1)
    proc = subprocess.run([ANALYZE, str(tmp_path / 'bag'), '--mounting'], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    assert 'mounting.yaml' in proc.stderr and 'wind-off' in proc.stderr


@pytest.fixture(scope='module')
def yawed(tmp_path_factory):
    base = tmp_path_factory.mktemp('yawed')
    write_campaign(base / 'bag', truth.trials(), rate_hz=400, noise=0.002, periodic=0.5, seed=11,
                   sensor_rpy_rad=LAB_MOUNTING)
    return base


def _slopes(out):
    import csv
    with open(out / 'slopes.csv') as fh:
        return [s for s in csv.DictReader(fh) if s['body_subtracted'] == 'true']


def test_a_yawed_sensor_gives_the_papers_slopes(yawed):
    """/ft/wrench in the sensor's axes, /rig/description carrying the mounting: true slopes."""
    out = yawed / 'out'
    proc = subprocess.run([ANALYZE, str(yawed / 'bag'), '--out', str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    slopes = _slopes(out)
    assert len(slopes) == 6
    for s in slopes:
        st = truth.SETS[(s['body_config'], float(s['wind_speed_mps']), float(s['frequency_hz']))]
        assert float(s['slope_per_deg']) * 180 / math.pi == pytest.approx(st.slope_cm, abs=4.5 * truth.expected_slope_se())
    assert 'sensor_rpy_rad' in (out / 'summary.md').read_text()


def test_ignoring_the_mounting_gets_the_slopes_wrong(yawed, tmp_path):
    """The same bag read as if the cell were aligned (--rig without a mounting): M = -Ty is a mix."""
    rig = tmp_path / 'rig.yaml'
    rig.write_text('rig:\n  chord_m: 0.1\n')
    out = tmp_path / 'out'
    proc = subprocess.run([ANALYZE, str(yawed / 'bag'), '--out', str(out), '--rig', str(rig)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    worst = max(abs(float(s['slope_per_deg']) * 180 / math.pi
                    - truth.SETS[(s['body_config'], float(s['wind_speed_mps']), float(s['frequency_hz']))].slope_cm)
                for s in _slopes(out))
    assert worst > 0.05


def test_the_mounting_plan_is_a_wind_off_49_angle_sweep_without_per_angle_tares():
    from pathlib import Path
    from flap_sweep.plan import load_plan
    plan = load_plan(Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'plans' / 'mounting.yaml')
    assert plan.wind_speeds_mps == (0.0,) and plan.frequencies_hz == (0.0,)
    assert len(plan.angles_rad) == 49 and plan.tare.when == 'once'
    deg = np.degrees(plan.angles_rad)
    assert deg.min() == pytest.approx(-16) and deg.max() == pytest.approx(16)
    assert np.sum(np.abs(deg) <= 8) == 33                        # denser within +-8 deg
    # the angles the plan gives are enough for the fit to pin the mounting to 0.1 deg
    w = model(np.array([*LAB_MOUNTING, 6.0, 0.04, 0.0, -0.03]), np.array(plan.angles_rad))
    fit = fit_mounting(plan.angles_rad, w + np.random.default_rng(1).normal(0, 1e-4, w.shape))
    assert max(np.degrees(fit.rpy_se_rad)) < 0.1
