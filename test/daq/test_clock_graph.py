"""The whole sim graph (flap-demo) with an exaggerated device clock drift (issue 21).

``sim.clock_drift_ppm:=3000`` makes a minute show what a night would at 50 ppm. With the clock
model every trial is valid, its coefficients are within noise of a drift-free run, the phase of
the wing's inertial load against /motor/wingbeat is that of the drift-free run, and
DaqStatus.clock_drift_ppm is within 10 % of 3000. With the model switched off
(``clock.model:=false``) the same comparison fails: the samples slide against the wingbeats.

The plan takes the lab's wind-on offsets before and after every trial: the sim sensor's thermal
drift (up to 1 mN/s on Fz in the first minutes) would otherwise make a trial's mean depend on how
long after its tare it ran, which on a loaded machine varies by seconds between two runs.
"""
from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

PLAN = """
name: clock
body_configs: [half]
wings: [true]
wind_speeds_mps: [4.0]
frequencies_hz: [0, 4.0]
angles_deg: [-6, 6]
n_wingbeats: 8
gliding_window_s: 1.0
order: [body_config, wings, angle, wind_speed, frequency]
spin_down_between_trials: false
settle: {wind_s: 0.3, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.1, resume_s: 0.5, rig_change_s: 0.2}
tare: {when: new_angle, post_trial: false, drift_offsets: wind_on}
suspenders: {sensor_stale_s: 10.0, max_trips_per_trial: 5}
"""
FAST_RIG = ('--param', 'tunnel.sim.tau_s=0.1', '--param', 'motor.acceleration_hzps=8.0',
            '--param', 'motor.pitch_rate_degps=30.0')
DRIFT = 3000.0


def run_demo(tmp: Path, name: str, *params: str) -> Path:
    tmp = tmp / name
    tmp.mkdir()
    plan = tmp / 'plan.yaml'
    plan.write_text(PLAN)
    out = tmp / 'res'
    args = [sys.executable, '-u', '-m', 'flap_sweep.cli.demo', '--plan', str(plan), '--out',
            str(out), *FAST_RIG]
    for p in params:
        args += ['--param', p]
    proc = subprocess.run(args, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-4000:]
    return out


def trials(out: Path) -> dict:
    with open(out / 'trials.csv', newline='') as fh:
        return {(r['frequency_hz'], r['pitch_deg']): r for r in csv.DictReader(fh)}


def inertial_phase_deg(bag: Path) -> dict:
    """Per flapping trial: the phase of Fz's first wingbeat harmonic against /motor/wingbeat."""
    from flap_analysis.bagreader import ContractReader
    out = {}
    for _src, w in ContractReader([bag]).windows():
        if w.spec.gliding or w.wingbeat_ns.size < 3:
            continue
        acc = 0j
        for a, b in zip(w.wingbeat_ns[:-1], w.wingbeat_ns[1:]):
            sel = (w.t_ns >= a) & (w.t_ns < b)
            ph = 2 * np.pi * (w.t_ns[sel] - a) / (b - a)
            acc += np.sum(w.wrench[sel, 2] * np.exp(-1j * ph))
        out[round(math.degrees(w.spec.pitch_rad))] = math.degrees(np.angle(acc))
    return out


def status_drift(bag: Path) -> list[float]:
    from rosbags.highlevel import AnyReader
    from flap_bag.msgdefs import build_typestore
    store, _ = build_typestore()
    got = []
    with AnyReader([bag], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.topic == '/ft/status']
        for conn, _t, raw in reader.messages(connections=conns):
            got.append(reader.deserialize(raw, conn.msgtype).clock_drift_ppm)
    return got


def problems(ref: Path, run: Path) -> list[str]:
    """How ``run`` differs from the drift-free ``ref`` beyond noise (empty: it does not)."""
    bad = []
    a, b = trials(ref), trials(run)
    if set(a) != set(b) or len(b) != 4:
        return [f'trials differ: {sorted(a)} vs {sorted(b)}']
    for key, r in b.items():
        for coef in ('cl', 'cd', 'cm_le'):
            x, y = float(a[key][coef]), float(r[coef])
            std = float(a[key].get(coef + '_std') or 'nan')
            # 4 sigma of the drift-free trial's wingbeat scatter; gliding (one 1 s block, no
            # std): 0.01, the run-to-run scatter of a tared gliding trial on the sim
            noise = 4 * std if math.isfinite(std) and std > 0 else 0.01
            if not (math.isfinite(y) and abs(x - y) <= noise):
                bad.append(f'{key} {coef}: {y:.5f} vs drift-free {x:.5f} (noise {noise:.5f})')
    pa, pb = inertial_phase_deg(ref / 'bag'), inertial_phase_deg(run / 'bag')
    for k in pa:
        d = (pb.get(k, math.inf) - pa[k] + 180) % 360 - 180 if k in pb else math.inf
        if not abs(d) < 3.0:      # 3 deg at 4 Hz = 2 ms
            bad.append(f'alpha {k}: wing inertial load phase {d:+.1f} deg from the drift-free run')
    return bad


@pytest.fixture(scope='module')
def drift_free(tmp_path_factory):
    return run_demo(tmp_path_factory.mktemp('clock'), 'free')


def test_a_drifting_device_clock_gives_the_results_of_a_perfect_one(drift_free, tmp_path):
    run = run_demo(tmp_path, 'drift', f'daq.sim.clock_drift_ppm={DRIFT}',
                   'daq.sim.delivery_jitter_s=0.005', 'daq.sim.clock_start_latency_s=0.05')
    assert problems(drift_free, run) == []
    drift = [d for d in status_drift(run / 'bag') if math.isfinite(d)]
    assert drift and abs(drift[-1] - DRIFT) < 0.1 * DRIFT, drift[-5:]
    assert (run / 'logs' / 'daq.log').exists()


def test_with_the_clock_model_off_the_same_comparison_fails(drift_free, tmp_path):
    run = run_demo(tmp_path, 'off', f'daq.sim.clock_drift_ppm={DRIFT}', 'daq.clock.model=false')
    found = problems(drift_free, run)
    assert any('phase' in p for p in found), found
