"""The lab's protocol (plans/paper.yaml) and the fast one (plans/paper-fast.yaml) side by side.

1. Estimated tunnel hours of both over the paper's matrix, by kind of step (flap_sweep's own
   estimate; the fast plan's windows at the length its stopping rules are expected to take
   under flap-plan's stated noise model). Target: fast <= 50 % of the lab's.
2. Both run on the sim's physics core (flap_daq.sim_rig, no ROS), time-accelerated, with the
   noise that is not flattering (sim_rig.NOISY: per-wingbeat aerodynamic variation, the lab's
   60 Hz pickup, white sensor noise and the sim's thermal drift along each protocol's own
   timeline), over a reduced matrix (half body, wings on and off, U 4 and 6 m/s, f 2, 3, 3.5,
   4 Hz, the 47 analysed angles; the U = 0 sets as the plans run them). Per set the OLS slope
   dC_M_LE/dalpha over the angles and its SE from the residuals, as flap-analyze fits a set.
   - lab: a wind-off tare at every angle (5 s mean, wings still), 180 wingbeats.
   - fast: one tare per set at the reference angle, the gravity model (flap_analysis.
     gravity_model, the flap-analyze --mounting fit) from the wind-off still sweep subtracted,
     each window stopped by flap_analysis.stopping at the plan's target.
   Targets: |slope_fast - slope_lab| <= 1 combined SE for >= 95 % of sets; SE_fast <= 1.1
   SE_lab; over the repetitions, |mean(slope_fast - slope_lab)| < 0.2 SE per set.

How a window is time-accelerated: the phase-locked load (wings, gearbox, body) is periodic, so
its wingbeat mean is computed once per (wings, U, f, alpha) from one sampled wingbeat of the
physics core; what differs from wingbeat to wingbeat is drawn as the sim draws it: the AR(1)
multiplier on the wings' aerodynamic load (exactly the cycle mean's), the white noise (its
cycle mean: sigma / sqrt(samples)), the mains line (its exact cycle mean at that wingbeat's
time) and the drift (at the wingbeat's mid time: it changes over minutes).

    python bench/bench_protocols.py [--reps 20] [--seed 0]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from flap_analysis.drift_chain import chain_drift, chain_slope_variance, chain_steps, step_variance
from flap_analysis.gravity_model import fit_gravity
from flap_analysis.stopping import LiveWindow, RunningSE, StopRule
from flap_common.kinematics import theta_of_phase
from flap_daq.sim_rig import NOISY, RigPhysics, RigState
from flap_sweep import steps as st
from flap_sweep.plan import load_plan
from flap_sweep.plan.protocol_cost import NoiseModel, time_by_kind
from flap_sweep.trials import expand

PLANS = Path(__file__).resolve().parents[1] / 'src' / 'flap_sweep' / 'plans'
FS_HZ = 1000.0
SAMPLES_PER_BEAT = 200          # for the phase-locked cycle mean (periodic: one wingbeat suffices)
RHO = 1.2


def hours(s: float) -> str:
    return f'{s / 3600:8.1f} h'


def part1(noise: NoiseModel) -> float:
    slow, fast = load_plan(str(PLANS / 'paper.yaml')), load_plan(str(PLANS / 'paper-fast.yaml'))
    a, b = time_by_kind(slow, expand(slow), noise=noise), time_by_kind(fast, expand(fast), noise=noise)
    print('1. estimated tunnel time over the paper matrix (15,792 trials each; noise model: '
          f'{noise.describe()})')
    print(f'    {"":22s}{"paper.yaml":>14s}{"paper-fast.yaml":>18s}')
    keys = [k for k in a if k != 'total' and (a[k] or b.get(k))] + ['total']
    for k in keys:
        label = ('  ' + k.split(':', 1)[1]) if k.startswith('settle:') else k
        print(f'    {label:22s}{hours(a[k]):>14s}{hours(b.get(k, 0.0)):>18s}')
    ratio = b['total'] / a['total']
    print(f'    fast / lab: {100 * ratio:.1f} %  (target <= 50 %: {"met" if ratio <= 0.5 else "NOT met"})')
    return ratio


def reduced(plan):
    return dataclasses.replace(plan, body_configs=('half',), wind_speeds_mps=(0.0, 4.0, 6.0),
                               frequencies_hz=(2.0, 3.0, 0.0, 3.5, 4.0), exclude=(),
                               duplicate_frequencies='error')


def timeline(plan):
    """Per trial in run order: spec, record start, tare in force (time, pitch) and the start
    times of its before / after wind-on offsets (a shared before is the last trial's after) [s]."""
    rig, t, out = st.UNKNOWN, 0.0, []
    tare = (0.0, None)
    last_after = None
    for spec in expand(plan):
        steps, _ = st.trial_steps(plan, spec, rig)
        item = {'spec': spec, 'before': last_after}
        for step in steps:
            if isinstance(step, st.Tare):
                tare = (t, rig.pitch_rad)
            if isinstance(step, st.Record):
                item['t_rec'] = t + plan.estimate.overhead_s
            if isinstance(step, st.Offsets):
                item[step.when] = t + plan.estimate.overhead_s
            dt = st.step_time_s(plan, step, rig)
            rig = st.apply(rig, step, spec=spec, plan=plan)
            t += dt
        item['tare'] = tare
        last_after = item.get('after')
        out.append(item)
    return out


class Physics:
    """Cycle means of the phase-locked load, cached across repetitions."""

    def __init__(self, seed: int, drift: bool = True) -> None:
        self.p = RigPhysics(seed=seed, extra_noise=NOISY)
        if not drift:      # diagnosis only (--no-drift): the sim without its thermal drift
            self.p.drift = lambda t: np.zeros((np.shape(t)[0], 6))
        self.cache: dict = {}

    def state(self, phase, f, alpha, u):
        rig = self.p.rig
        h = 1e-4
        th = theta_of_phase(phase, rig.amplitude_rad)
        thp, thm = theta_of_phase(phase + h, rig.amplitude_rad), theta_of_phase(phase - h, rig.amplitude_rad)
        w = 2 * np.pi * f
        n = phase.size
        return RigState(theta=th, theta_dot=(thp - thm) / (2 * h) * w, theta_ddot=(thp - 2 * th + thm) / h ** 2 * w * w,
                        phase=phase, frequency_hz=np.full(n, f), pitch=np.full(n, alpha),
                        wind_mps=np.full(n, u), rho=np.full(n, RHO))

    def cycle_mean(self, wings, u, f, alpha):
        """(total load cycle mean (6,), wing aero cycle mean (6,)) -- or the still load at f = 0."""
        key = (wings, u, f, round(alpha, 9))
        if key not in self.cache:
            if f == 0:
                s = self.state(np.zeros(1), 0.0, alpha, u)
                s = dataclasses.replace(s, theta_dot=np.zeros(1), theta_ddot=np.zeros(1))
                total = self.p.loads(s, wings, 'half')[0]
                aero = self.p.wing_aero(s)[0] if wings else np.zeros(6)
            else:
                ph = (np.arange(SAMPLES_PER_BEAT) + 0.5) * 2 * np.pi / SAMPLES_PER_BEAT
                s = self.state(ph, f, alpha, u)
                quiet = RigPhysics(self.p.rig, seed=self.p.seed)       # no cycle variation in the mean
                total = quiet.loads(s, wings, 'half').mean(axis=0)
                aero = quiet.wing_aero(s).mean(axis=0) if wings else np.zeros(6)
            self.cache[key] = (total, aero)
        return self.cache[key]


def beats(phys: Physics, rng, spec, t0: float, n: int) -> np.ndarray:
    """(n, 6) wingbeat means of the sensor reading of a window starting at t0 (untared)."""
    total, aero = phys.cycle_mean(spec.wings_attached, spec.wind_speed_mps, spec.frequency_hz, spec.pitch_rad)
    period = 1.0 / spec.frequency_hz
    t_start = t0 + period * np.arange(n)
    sig, rho = NOISY.aero_cycle_sigma, NOISY.aero_cycle_rho
    e = np.empty(n)
    prev = rng.standard_normal() * sig
    innov = rng.standard_normal(n) * sig * math.sqrt(1 - rho ** 2)
    for k in range(n):
        prev = rho * prev + innov[k]
        e[k] = prev
    white = rng.standard_normal((n, 6)) * phys.p.noise_sigma / math.sqrt(period * FS_HZ)
    om = 2 * np.pi * NOISY.mains_hz
    ph0 = phys.p._mains_phase
    mains = ((np.cos(om * t_start + ph0) - np.cos(om * (t_start + period) + ph0)) / (om * period))[:, None] \
        * np.asarray(NOISY.mains_amp)
    drift = phys.p.drift(t_start + period / 2)
    return total + e[:, None] * aero + white + mains + drift


def still(phys: Physics, rng, wings, alpha, u, t0, seconds) -> np.ndarray:
    """Mean sensor reading over ``seconds`` with the wings still (a tare, a gliding window)."""
    total, _ = phys.cycle_mean(wings, u, 0.0, alpha)
    n = seconds * FS_HZ
    om = 2 * np.pi * NOISY.mains_hz
    ph0 = phys.p._mains_phase
    mains = (np.cos(om * t0 + ph0) - np.cos(om * (t0 + seconds) + ph0)) / (om * seconds) * np.asarray(NOISY.mains_amp)
    return total + rng.standard_normal(6) * phys.p.noise_sigma / math.sqrt(n) + mains + phys.p.drift(np.array([t0 + seconds / 2]))[0]


def m_le(w: np.ndarray, rig) -> np.ndarray:
    """Pitch moment about the leading edge [N m] of body wrenches (..., 6)."""
    return -w[..., 4] - rig.le_offset_m * w[..., 2]


def run_protocol(plan, phys: Physics, rng, fast: bool) -> dict:
    """set key -> [(alpha [deg], C_M, wingbeats used)] for the wind-on flapping sets.

    lab: the readings as tared at each angle. fast: the drift followed along the offsets' chain
    (flap_analysis.drift_chain) and the gravity model (flap_analysis.gravity_model) subtracted.
    """
    rig = phys.p.rig
    tare_s = plan.estimate.tare_s
    tares: dict = {}
    trials = []           # (spec, tared mean wrench, n, before stamp, after stamp)
    offsets: dict = {}    # (wings, U) -> [(stamp, alpha, tared offsets)]
    for item in timeline(plan):
        spec = item['spec']
        t_tare, pitch_tare = item['tare']
        key = (spec.wings_attached, round(t_tare, 6))
        if key not in tares:
            tares[key] = still(phys, rng, spec.wings_attached, pitch_tare, 0.0, t_tare - tare_s, tare_s)
        tare = tares[key]
        block = offsets.setdefault((spec.wings_attached, spec.wind_speed_mps), [])
        for when in ('before', 'after'):
            t_off = item.get(when)
            if t_off is not None and (not block or block[-1][0] != int(t_off * 1e9)):
                block.append((int(t_off * 1e9), spec.pitch_rad,
                              still(phys, rng, spec.wings_attached, spec.pitch_rad, spec.wind_speed_mps,
                                    t_off, tare_s) - tare))
        stamps = (int(item['before'] * 1e9), int(item['after'] * 1e9))
        if spec.gliding:
            w = still(phys, rng, spec.wings_attached, spec.pitch_rad, spec.wind_speed_mps, item['t_rec'],
                      spec.duration_s) - tare
            trials.append((spec, w, 0, *stamps))
            continue
        if spec.wind_off:
            continue
        t0 = item['t_rec'] + 0.5 / spec.frequency_hz            # the first whole wingbeat
        n_max = spec.n_wingbeats
        b = beats(phys, rng, spec, t0, n_max) - tare
        n = n_max
        rule = plan.stop_rule_for(spec) if fast else None
        if rule is not None:
            qsc = 0.5 * RHO * spec.wind_speed_mps ** 2 * rig.wing_area_m2 * rig.chord_m
            stop = StopRule(se_target=rule.se_cm * qsc, min_wingbeats=rule.min_wingbeats,
                            max_wingbeats=min(rule.max_wingbeats, n_max))
            running = RunningSE()
            for k, v in enumerate(m_le(b, rig)):
                running.add(v)
                if stop.decide(running):
                    n = k + 1
                    break
        trials.append((spec, b[:n].mean(axis=0), n, *stamps))
    steps: dict = {}
    if fast:
        chains = {k: chain_drift(v) for k, v in offsets.items()}
        steps = {k: chain_steps(v) for k, v in offsets.items()}
        var = {k: step_variance(v) for k, v in offsets.items()}
        corrected = []
        for spec, w, n, sb, sa in trials:
            d = chains[(spec.wings_attached, spec.wind_speed_mps)]
            corrected.append((spec, w - 0.5 * (d[sb] + d[sa]), n, sb, sa))
        trials = corrected
        models = {}
        for wings in {s.wings_attached for s, *_ in trials}:
            pts = [(s.pitch_rad, w) for s, w, *_ in trials if s.wings_attached == wings and s.wind_off and s.gliding]
            models[wings] = fit_gravity('half', wings, np.array([a for a, _ in pts]),
                                        np.array([w for _, w in pts]), leave_one_out=False)
    sets: dict = {}
    for spec, w, n, sb, _ in trials:
        if spec.wind_off or spec.gliding:
            continue
        block = (spec.wings_attached, spec.wind_speed_mps)
        if fast:
            w = w - models[spec.wings_attached].predict(spec.pitch_rad)
        qsc = 0.5 * RHO * spec.wind_speed_mps ** 2 * rig.wing_area_m2 * rig.chord_m
        chain = (steps[block][sb], var[block], qsc) if fast else None
        sets.setdefault(spec.set_key(), []).append((math.degrees(spec.pitch_rad), float(m_le(w, rig)) / qsc, n,
                                                    chain))
    return sets


def fast_se(points, fit_se: float) -> float:
    """The fast protocol's slope SE as flap-analyze --drift-chain reports it: the fit's, with the
    chain's random walk added (flap_analysis.drift_chain.chain_slope_variance)."""
    extra = chain_slope_variance([p[0] for p in points], [p[3][0] for p in points],
                                 [p[3][1] for p in points], [p[3][2] for p in points])
    return math.sqrt(fit_se ** 2 + extra)


def truth(plan, phys: Physics) -> dict:
    """set key -> the noise-free, drift-free slope: each angle's wingbeat mean tared exactly at
    that angle (what either protocol should give back on average)."""
    rig = phys.p.rig
    sets: dict = {}
    for spec in expand(plan):
        if spec.wind_off or spec.gliding:
            continue
        total, _ = phys.cycle_mean(spec.wings_attached, spec.wind_speed_mps, spec.frequency_hz, spec.pitch_rad)
        tare, _ = phys.cycle_mean(spec.wings_attached, 0.0, 0.0, spec.pitch_rad)
        qsc = 0.5 * RHO * spec.wind_speed_mps ** 2 * rig.wing_area_m2 * rig.chord_m
        sets.setdefault(spec.set_key(), []).append((math.degrees(spec.pitch_rad), float(m_le(total - tare, rig)) / qsc, 0))
    return {k: ols(v)[0] for k, v in sets.items()}


def ols(points):
    a = np.array([p[0] for p in points])
    y = np.array([p[1] for p in points])
    am = a - a.mean()
    sxx = am @ am
    slope = (am @ (y - y.mean())) / sxx
    res = y - y.mean() - slope * am
    se = math.sqrt((res @ res) / (len(a) - 2) / sxx)
    return slope, se


def part2(reps: int, seed: int, drift: bool = True) -> dict:
    slow, fast = reduced(load_plan(str(PLANS / 'paper.yaml'))), reduced(load_plan(str(PLANS / 'paper-fast.yaml')))
    noise = NoiseModel()
    ts, tf = time_by_kind(slow, expand(slow), noise=noise), time_by_kind(fast, expand(fast), noise=noise)
    print(f'\n2. the sim (sim_rig.NOISY), reduced matrix: {len(expand(slow))} trials per protocol, {reps} repetitions')
    print(f'    estimated tunnel time: lab {hours(ts["total"])}, fast {hours(tf["total"])} '
          f'({100 * tf["total"] / ts["total"]:.1f} %)')
    diffs: dict = {}
    within = total = 0
    ratios, beats_used = [], []
    t_start = time.perf_counter()
    for r in range(reps):
        phys = Physics(seed + r, drift)
        if r == 0:
            true = truth(slow, phys)       # the phase-locked physics is the same for every seed
        lab = run_protocol(slow, phys, np.random.default_rng([seed, r, 1]), fast=False)
        fst = run_protocol(fast, phys, np.random.default_rng([seed, r, 2]), fast=True)
        for key in sorted(lab):
            (sl, el), (sf, ef) = ols(lab[key]), ols(fst[key])
            ef = fast_se(fst[key], ef)
            comb = math.hypot(el, ef)
            within += abs(sf - sl) <= comb
            total += 1
            ratios.append(ef / el)
            diffs.setdefault(key, []).append((sf - sl, el, ef, sl, sf - true[key], sl - true[key]))
            beats_used += [p[2] for p in fst[key]]
    elapsed = time.perf_counter() - t_start
    print(f'    per set and repetition ({total}): fast slope within 1 combined SE of the lab\'s: '
          f'{100 * within / total:.1f} %  (target >= 95 %)')
    ratios = np.array(ratios)
    print(f'    SE(fast) / SE(lab): median {np.median(ratios):.3f}, mean {ratios.mean():.3f}, '
          f'90th percentile {np.percentile(ratios, 90):.3f}  (target <= 1.10)')
    worst = worst_fast = 0.0
    print('    bias over the repetitions, per set: mean(slope_fast - slope_lab) / SE (SE: the two SEs combined);')
    print('    t: that mean over its own standard error (|t| > 2: a difference the repetitions resolve);')
    print('    fast-true, lab-true: each protocol against the noise-free, drift-free slope, in its own SE')
    print(f'      {"set":34s}{"lab slope /deg":>16s}{"SE lab":>10s}{"SE fast":>10s}{"bias/SE":>10s}{"t":>7s}'
          f'{"fast-true":>11s}{"lab-true":>10s}')
    for key, rows in diffs.items():
        d = np.array(rows)
        se = math.hypot(d[:, 1].mean(), d[:, 2].mean())
        b = d[:, 0].mean() / se
        worst = max(worst, abs(b))
        body, wings, u, f = key
        lab_slope = d[:, 3].mean()
        t_stat = d[:, 0].mean() / (d[:, 0].std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan
        fast_true = d[:, 4].mean() / d[:, 2].mean()
        lab_true = d[:, 5].mean() / d[:, 1].mean()
        worst_fast = max(worst_fast, abs(fast_true))
        print(f'      {body} {"wings" if wings else "body-only":9s} U {u:g} f {f:g} Hz{"":8s}'
              f'{lab_slope:>16.3g}{d[:, 1].mean():>10.2e}{d[:, 2].mean():>10.2e}{b:>+10.3f}{t_stat:>+7.1f}'
              f'{fast_true:>+11.3f}{lab_true:>+10.3f}')
    print(f'    largest |bias| / SE: {worst:.3f}  (target < 0.2; over {reps} repetitions a mean is resolved to '
          f'about {1 / math.sqrt(reps):.2f} SE)')
    print(f'    largest |mean(slope_fast - true)| / SE_fast: {worst_fast:.3f} (the fast protocol\'s own bias: '
          'stopping, gravity model, drift chain)')
    cover_f = [np.array(r)[:, 4].std(ddof=1) / np.array(r)[:, 2].mean() for r in diffs.values()]
    cover_l = [np.array(r)[:, 5].std(ddof=1) / np.array(r)[:, 1].mean() for r in diffs.values()]
    print(f'    does the fit\'s SE cover the real scatter? SD over the repetitions of (slope - true) / mean SE: '
          f'fast median {np.median(cover_f):.2f} (max {max(cover_f):.2f}), lab median {np.median(cover_l):.2f} '
          f'(max {max(cover_l):.2f}); 1 = the SE is right, > 1 = it understates the error')
    print(f'    fast windows: {np.mean(beats_used):.1f} wingbeats on average (of 180), '
          f'{np.percentile(beats_used, 10):.0f}-{np.percentile(beats_used, 90):.0f} (10-90 %)')
    print(f'    ({elapsed:.1f} s for {reps} repetitions of both protocols)')
    return {'within': within / total, 'se_ratio': float(np.median(ratios)), 'bias': worst}


def part3(block_hz: float = 20.0) -> float:
    """How current the running estimate is: a 1 kHz stream in blocks at ``block_hz`` (the
    DAQ's /ft/wrench_block rate) and the wingbeat marks fed to LiveWindow; a wingbeat's value
    is in the estimate once the block holding its end has arrived and been processed, so its
    age is at most one block period plus the processing time of that block."""
    fs, f, n_beats = 1000, 5.0, 180
    per = int(fs / f)
    rng = np.random.default_rng(0)
    t = np.arange(n_beats * per + per) * 1_000_000
    w = rng.normal(0, 0.01, (t.size, 6))
    live = LiveWindow(StopRule(se_target=1e-12, min_wingbeats=3, max_wingbeats=n_beats), le_offset_m=0.02)
    step = int(fs / block_hz)
    costs = []
    for k in range(0, t.size, step):
        marks = [b * per for b in range(k // per, (k + step) // per + 1) if k <= b * per < k + step]
        t0 = time.perf_counter()
        for m in marks:
            live.add_mark(int(t[m]))
        live.add_samples(t[k:k + step], w[k:k + step])
        live.poll()
        costs.append(time.perf_counter() - t0)
    costs = np.array(costs) * 1e3
    worst = 1e3 / block_hz + costs.max()
    print(f'\n3. running estimate (flap_analysis.stopping.LiveWindow): {live.running.n} wingbeats at {f:g} Hz, '
          f'1 kHz in {block_hz:g} Hz blocks')
    print(f'    processing per block: median {np.median(costs):.3f} ms, max {costs.max():.3f} ms; '
          f'a wingbeat is in the estimate at most {worst:.1f} ms after its end (target <= 200 ms)')
    print('    (the DDS hop from the DAQ node and analysis_node\'s executor come on top: '
          'bench/bench_live_analysis.py measures the live path end to end)')
    return worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--reps', type=int, default=80)   # 20 resolve a mean only to 0.22 SE
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--only', choices=('hours', 'sim', 'latency'), help='run one part')
    ap.add_argument('--no-drift', action='store_true', help="diagnosis: the sim without its thermal drift")
    args = ap.parse_args(argv)
    if args.only in (None, 'hours'):
        part1(NoiseModel())
    if args.only in (None, 'sim'):
        part2(args.reps, args.seed, drift=not args.no_drift)
    if args.only in (None, 'latency'):
        part3()
    return 0


if __name__ == '__main__':
    sys.exit(main())
