"""The live path's stopping rule (issue 27): a START with a rule gives a stop at the first whole
wingbeat whose running SE meets the target (derived here with numpy from the per-wingbeat
values), and the END that says stopped is reduced as valid over exactly those wingbeats, to the
same mean; an END without the reason is still read as short."""
import math
from types import SimpleNamespace

import numpy as np

from flap_analysis.live_analysis import LiveAnalysis
from flap_analysis.trialspec import event_spec, reduced_spec
from flap_common.rig import Rig

NS = 1_000_000_000
RATE = 1000
F_HZ = 4.0
U, RHO = 4.0, 1.2
RIG = Rig()
QSC = 0.5 * RHO * U ** 2 * RIG.wing_area_m2 * RIG.chord_m
START_NS = 10 * NS
FIRST_MARK = START_NS + NS // 20
N_PLANNED = 40


def spec(rule=True):
    s = SimpleNamespace(trial_id='t1', body_config='half', wings_attached=True, wind_speed_mps=U,
                        frequency_hz=F_HZ, pitch_rad=0.0, n_wingbeats=N_PLANNED, duration_s=0.0,
                        stop_se_cm=0.0, stop_se_moment_nm=0.0, stop_min_wingbeats=0, stop_max_wingbeats=0)
    if rule:
        s.stop_se_cm, s.stop_min_wingbeats, s.stop_max_wingbeats = 0.003, 6, N_PLANNED
    return s


def wingbeat_values(n):
    """Per-wingbeat C_M_LE: a mean, an alternating part (negative lag-1 correlation, so the
    rule's rho is clipped to 0 and its SE is the plain s / sqrt(n)) and a slow drift."""
    k = np.arange(n)
    return -0.05 + 0.01 * (-1.0) ** k + 0.002 * np.sin(k / 3.0)


def stream(values):
    """Samples (1 kHz) and marks (one per 0.25 s): within each wingbeat a constant Ty giving its
    C_M_LE plus a stroke-periodic load that cancels over the whole wingbeat."""
    period = NS / F_HZ
    marks = [int(FIRST_MARK + i * period) for i in range(len(values) + 3)]
    t = np.arange(START_NS - NS // 2, marks[-1] + NS // 2, NS // RATE, dtype=np.int64)
    w = np.zeros((t.size, 6))
    k = np.clip(np.searchsorted(marks, t, 'right') - 1, 0, len(values) - 1)
    w[:, 4] = -np.asarray(values)[k] * QSC + 0.3 * np.sin(2 * np.pi * F_HZ * (t - FIRST_MARK) / NS)
    return t, w, marks


def expected_stop(values, target, lo):
    x = np.asarray(values)
    for n in range(lo, len(x) + 1):
        d = x[:n] - x[:n].mean()
        assert np.sum(d[1:] * d[:-1]) < 0          # rho estimate negative: clipped to 0
        if np.std(x[:n], ddof=1) / math.sqrt(n) <= target:
            return n
    return len(x)


def run(end_reason_from_stop=True, rule=True):
    values = wingbeat_values(N_PLANNED)
    t, w, marks = stream(values)
    live = LiveAnalysis(rig=RIG, settle_s=0.0, prebuffer_s=5.0)
    live.set_rig(RIG)
    live.add_tunnel(START_NS - NS, U, RHO)
    live.add_event(START_NS, 0, 's', spec(rule), 0.0)
    stops, i = [], 0
    for block in range(0, t.size, 50):                 # 20 blocks/s, marks as their time comes
        tb, wb = t[block:block + 50], w[block:block + 50]
        while i < len(marks) and marks[i] <= tb[-1]:
            live.add_wingbeat(marks[i], i)
            i += 1
        live.add_wrench(tb, wb)
        live.add_tunnel(int(tb[-1]), U, RHO)
        stops += live.poll(0.0).stops
        if stops:
            break
    return live, stops, values, t, w, marks, i, block


def test_the_stop_comes_at_the_first_wingbeat_whose_se_meets_the_target():
    live, stops, values, *_ = run()
    n = expected_stop(values, 0.003, 6)
    assert 6 < n < N_PLANNED                    # the rule really stops early, after its minimum
    assert len(stops) == 1
    s = stops[0]
    assert (s.sweep_id, s.trial_id, s.n_wingbeats, s.reason, s.unit) == ('s', 't1', n, 'se_target', 'cm_le')
    assert s.stamp_ns == FIRST_MARK + int(n * NS / F_HZ)
    assert abs(s.mean - values[:n].mean()) < 1e-9
    assert abs(s.se - np.std(values[:n], ddof=1) / math.sqrt(n)) < 1e-9


def finish(live, t, w, marks, i, block, end_ns, reason, n):
    live.add_event(end_ns, 1, 's', spec(), 0.0, reason, n)
    live.add_wingbeat(marks[i], i)
    live.add_wrench(t[block + 50:], w[block + 50:])
    live.add_tunnel(int(t[-1]), U, RHO)
    rows = live.poll(0.0).trials
    assert len(rows) == 1
    return rows[0][0]


def test_a_stopped_end_is_reduced_over_its_whole_wingbeats_and_agrees_with_the_stop():
    live, stops, values, t, w, marks, i, block = run()
    s = stops[0]
    end = s.stamp_ns + int(0.1 / F_HZ * NS)
    row = finish(live, t, w, marks, i, block, end, f'stopped: se_cm {s.se:.3g} <= 0.003', s.n_wingbeats)
    assert row.valid, row.message
    assert row.n_wingbeats_used == s.n_wingbeats < N_PLANNED
    assert abs(row.cm_le - values[:s.n_wingbeats].mean()) < 1e-6
    assert abs(row.cm_le - s.mean) < 1e-6


def test_an_end_without_the_stopped_reason_is_still_short():
    live, stops, values, t, w, marks, i, block = run()
    end = stops[0].stamp_ns + int(0.1 / F_HZ * NS)
    row = finish(live, t, w, marks, i, block, end, '', 0)
    assert not row.valid and f'{N_PLANNED} asked' in row.message


def test_no_rule_no_stop():
    _, stops, *_ = run(rule=False)
    assert stops == []


def test_the_reduced_spec_of_an_event():
    s = spec()
    assert reduced_spec(s, 1, 'stopped: x', 9).n_wingbeats == 9
    assert reduced_spec(s, 1, '', 9).n_wingbeats == N_PLANNED           # not stopped
    assert reduced_spec(s, 0, 'stopped: x', 9).n_wingbeats == N_PLANNED  # a START
    old = SimpleNamespace(event=1, spec=s)                                # a bag from before the fields
    assert event_spec(old).n_wingbeats == N_PLANNED
