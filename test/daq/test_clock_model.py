"""The clock model alone, time-accelerated with injected clocks (issue 21): no wall time.

A device whose crystal runs ``ppm`` fast takes sample i at true host time
``T0 + i / (fs (1 + ppm 1e-6))``; its blocks arrive ``jitter`` (uniform) after their last sample;
the host clock read at start is ``start_latency`` late. The model sees only (index, arrival).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from flap_daq.clock_model import ClockModel

FS = 9000.0
T0 = 1_800_000_000 * 10**9          # a host epoch in ns
NS = 1e9


class Device:
    """A simulated device clock and delivery (all in host ns)."""

    def __init__(self, ppm=0.0, jitter_s=0.0, start_latency_s=0.0, block=900, seed=1):
        self.k = 1.0 + ppm * 1e-6
        self.jitter_s = jitter_s
        self.start_latency_ns = int(start_latency_s * NS)
        self.block = block
        self.rng = np.random.default_rng(seed)
        self.step_ns = 0            # added to the host clock from step_at_index on
        self.step_at_index = None
        self.stall = None           # (index, seconds): blocks from this index wait until then

    def true_ns(self, i):
        """True host time of sample(s) i (on the host clock before any step)."""
        return T0 + np.asarray(i, dtype=np.float64) * (NS / (FS * self.k))

    def host_offset(self, i):
        return self.step_ns if self.step_at_index is not None and i >= self.step_at_index else 0

    def blocks(self, n_blocks, first=0):
        """(first_index, n, arrival_ns) per block, in order."""
        i = first
        hold = None
        for _ in range(n_blocks):
            last = i + self.block - 1
            arr = int(self.true_ns(last)) + int(self.rng.uniform(0, self.jitter_s) * NS) \
                + self.host_offset(last)
            if self.stall is not None and i >= self.stall[0] and hold is None:
                hold = int(self.true_ns(self.stall[0])) + int(self.stall[1] * NS)
            if hold is not None:
                if arr < hold:
                    arr = hold + int(self.rng.uniform(0, 1e-4) * NS)   # the burst after a stall
                else:
                    hold = None
                    self.stall = None
            yield i, self.block, arr
            i += self.block


def cm_signal(t_s):
    """A steady periodic 'C_M' at 5 Hz (true host time, s)."""
    w = 2 * np.pi * 5.0
    return -0.05 + 0.3 * np.sin(w * t_s) + 0.1 * np.sin(2 * w * t_s + 1.0)


def window_averages(stamps, values, starts_ns, n_beats=180, f=5.0):
    """Per window: the cycle average over n_beats wingbeats from each start (host ns), and the
    time [s] by which the signal's first harmonic lags the stamps' wingbeat phase."""
    out = []
    for s in starts_ns:
        e = s + int(n_beats / f * NS)
        sel = (stamps >= s) & (stamps < e)
        ph = 2 * np.pi * (((stamps[sel] - s) / NS * f) % 1.0)
        v = values[sel]
        lag = math.atan2(-np.mean(v * np.cos(ph)), np.mean(v * np.sin(ph))) / (2 * np.pi * f)
        out.append((v.mean(), lag))
    return np.array(out)


def run_night(model, dev, hours, trial_every_s=1800.0, check_after_s=60.0):
    """Feed a night to ``model``; returns max |stamp - truth| after ``check_after_s``, the
    trials' (stamps, true times) and whether stamps ever went backwards."""
    n_blocks = int(hours * 3600 * FS / dev.block)
    trial_starts = [T0 + int((60 + k * trial_every_s) * NS) for k in range(int(hours * 3600 / trial_every_s))]
    trial_spans = [(s - int(0.5 * NS), s + int(37 * NS)) for s in trial_starts]
    kept = []
    worst = 0.0
    prev = None
    backwards = False
    j = 0
    for first, n, arr in dev.blocks(n_blocks):
        st = model.stamp(first, n, arr)
        if prev is not None and st[0] <= prev:
            backwards = True
        if st.size > 1 and np.any(np.diff(st) <= 0):
            backwards = True
        prev = int(st[-1])
        t_first = float(dev.true_ns(first))
        if t_first - T0 > check_after_s * NS:
            truth = dev.true_ns(np.array([first, first + n - 1])) + dev.host_offset(first)
            worst = max(worst, float(np.max(np.abs(st[[0, -1]] - truth))) / NS)
        while j < len(trial_spans) and t_first > trial_spans[j][1]:
            j += 1
        if j < len(trial_spans) and t_first + n / FS * NS >= trial_spans[j][0]:
            kept.append((st, dev.true_ns(np.arange(first, first + n))))
    stamps = np.concatenate([k[0] for k in kept])
    truth = np.concatenate([k[1] for k in kept])
    return worst, stamps, truth, trial_starts, backwards


@pytest.fixture(scope='module')
def night():
    dev = Device(ppm=100.0, jitter_s=0.005, start_latency_s=0.05)
    model = ClockModel(FS)
    model.start(T0 + dev.start_latency_ns)
    return model, run_night(model, dev, hours=8.0)


def test_an_8_hour_night_maps_within_1_ms_and_never_backwards(night):
    model, (worst, stamps, truth, starts, backwards) = night
    assert not backwards
    assert worst < 1e-3, f'mapped stamps {worst * 1e3:.3f} ms from the true host time'
    st = model.status()
    assert st.drift_ppm == pytest.approx(100.0, abs=2.0)
    assert st.offset_s == pytest.approx(-0.05 - 100e-6 * 8 * 3600, abs=3e-3)   # what it corrected
    assert 0 < st.latency_s < 0.005 and st.residual_s < 5e-4 and st.steps == 0
    # the naive stamps (no model) would be off by the start latency plus 2.9 s of drift
    print(f'8 h night: worst {worst * 1e6:.0f} us, drift {st.drift_ppm:.2f} ppm, '
          f'offset {st.offset_s:.4f} s, latency {st.latency_s * 1e3:.2f} ms')


def test_cycle_averages_equal_a_drift_free_run(night):
    _model, (_w, stamps, truth, starts, _b) = night
    drifting = window_averages(stamps, cm_signal((truth - T0) / NS), starts)
    ideal_i = np.arange(0, int(8 * 3600 * FS))
    ref = []
    for s in starts:     # a perfect device: sample i at T0 + i / fs, stamped exactly
        lo = int((s - T0) / NS * FS) - 10
        i = ideal_i[lo: lo + int(37 * FS)]
        t = T0 + i * (NS / FS)
        ref.append((t.astype(np.int64), cm_signal(i / FS)))
    ideal = np.vstack([window_averages(t, v, [s])[0] for (t, v), s in zip(ref, starts)])
    assert np.max(np.abs(drifting[:, 0] - ideal[:, 0])) < 1e-6, drifting - ideal
    slid = np.max(np.abs(drifting[:, 1] - ideal[:, 1]))
    assert slid < 1e-3, f'the wingbeat phase of the samples slid by {slid * 1e3:.2f} ms'


def test_without_the_model_the_same_night_is_off(night):
    dev = Device(ppm=100.0, jitter_s=0.005, start_latency_s=0.05)
    model = ClockModel(FS, enabled=False)
    model.start(T0 + dev.start_latency_ns)
    worst, stamps, truth, starts, backwards = run_night(model, dev, hours=1.0, trial_every_s=1800.0)
    assert worst > 0.3, 'the naive stamps should be off by the start latency plus the drift'
    drifting = window_averages(stamps, cm_signal((truth - T0) / NS), starts)
    half_ideal = window_averages(((truth - T0) + T0).astype(np.int64), cm_signal((truth - T0) / NS), starts)
    assert np.max(np.abs(drifting[:, 1] - half_ideal[:, 1])) > 0.01      # 10 ms of phase
    assert model.status().drift_ppm == pytest.approx(100.0, abs=3.0)    # still estimated


@pytest.mark.parametrize('step_s', [2.0, -2.0])
def test_a_host_clock_step_is_flagged_and_the_stamps_stay_continuous(step_s):
    dev = Device(ppm=100.0, jitter_s=0.005, start_latency_s=0.05)
    dev.step_ns, dev.step_at_index = int(step_s * NS), int(600 * FS)
    model = ClockModel(FS)
    model.start(T0)
    prev = None
    gaps = []
    events = []
    errs = []
    for first, n, arr in dev.blocks(int(1800 * FS / dev.block)):
        st = model.stamp(first, n, arr)
        if prev is not None:
            gaps.append((st[0] - prev) / NS)
        prev = int(st[-1])
        events += model.pop_events()
        errs.append((first, (st[0] - (dev.true_ns(first) + dev.host_offset(first))) / NS))
    steps = [e for e in events if e.kind == 'host_step']
    assert len(steps) == 1 and steps[0].value == pytest.approx(step_s, abs=0.01), events
    gaps = np.array(gaps)
    period = 1 / FS
    # continuous: no jump; the slew changes the spacing by at most max_slew (5000 ppm)
    assert np.all(gaps > period * (1 - 0.0052)) and np.all(gaps < period * (1 + 0.0052)), \
        (gaps.min(), gaps.max())
    assert model.status().steps == 1
    late = [abs(e) for i, e in errs if i > 1500 * FS]
    assert max(late) < 1e-3, 'slewed onto the new host time within 900 s'


def test_a_scheduling_stall_is_not_a_step():
    dev = Device(ppm=-50.0, jitter_s=0.005)
    dev.stall = (int(300 * FS), 2.0)
    model = ClockModel(FS)
    model.start(T0)
    worst = 0.0
    for first, n, arr in dev.blocks(int(600 * FS / dev.block)):
        st = model.stamp(first, n, arr)
        if first > 60 * FS:
            worst = max(worst, abs(st[0] - dev.true_ns(first)) / NS)
    assert not [e for e in model.pop_events() if e.kind == 'host_step']
    assert worst < 1e-3


def test_a_drift_beyond_the_bound_is_an_event():
    dev = Device(ppm=3000.0, jitter_s=0.002)
    model = ClockModel(FS)
    model.start(T0)
    for first, n, arr in dev.blocks(int(60 * FS / dev.block)):
        model.stamp(first, n, arr)
    ev = model.pop_events()
    assert [e.kind for e in ev] == ['drift_high'] and ev[0].value == pytest.approx(3000, rel=0.05)
    assert model.status().drift_ppm == pytest.approx(3000, rel=0.01)


def test_lost_samples_keep_the_device_clock():
    dev = Device(ppm=200.0, jitter_s=0.003)
    model = ClockModel(FS)
    model.start(T0)
    prev = None
    for k, (first, n, arr) in enumerate(dev.blocks(int(300 * FS / dev.block))):
        if 1000 <= k < 1010:
            continue                                 # ten blocks lost on the way
        st = model.stamp(first, n, arr)
        assert prev is None or st[0] > prev
        prev = int(st[-1])
        if first > 60 * FS:
            assert abs(st[0] - dev.true_ns(first)) < 1e6


def test_bad_rate_is_refused():
    with pytest.raises(ValueError, match='rate'):
        ClockModel(0.0)


def test_a_reindexed_stream_is_never_stamped_after_it_arrived():
    """A stream re-indexed from the host clock (a Net F/T reconnect, a re-armed DAQ task) while
    the published mapping still slews toward the fit: its first sample is stamped no later than
    its arrival. A start under load (every block 60 ms late) places the first segment late; the
    prompt blocks that follow move the fit 60 ms earlier, which the stamps only slew toward."""
    rate, block = 1000.0, 100
    model = ClockModel(rate)
    model.start(T0)
    late = int(0.060 * NS)
    for k in range(8):                               # 0.8 s of 100-sample blocks
        first = k * block
        arrival = T0 + int((first + block - 1) * NS / rate) + (late if k < 5 else 0)
        model.stamp(first, block, arrival)
    assert model.status().slew_s < -0.005            # the fit is still ahead of the stamps
    for host in (T0 + int(1.0 * NS), T0 + int(1.5 * NS) + 1234, T0 + int(3.0 * NS)):
        i = model.index_at(host)
        seg = model.segment
        assert seg.stamp(i) <= host < seg.stamp(i + 1)
        assert model.estimate_ns(i) < host           # (placing by the fit would be later)


def test_a_loaded_start_is_slewed_out_without_overshoot():
    """The first blocks of a start under load arrive 60 ms late, then promptly: the young
    envelope's hull through them has a slope no crystal has (-12 %); taken as drift it made the
    stamps overshoot to 65 ms early for tens of seconds. The stamps converge from late, never
    earlier than the samples were taken."""
    rate, block = 1000.0, 100
    model = ClockModel(rate)
    model.start(T0)
    errors = []
    for k in range(400):                             # 40 s
        first = k * block
        true_last = T0 + int((first + block - 1) * NS / rate)
        st = model.stamp(first, block, true_last + (int(0.060 * NS) if k < 5 else 0))
        errors.append((st[-1] - true_last) / NS)
    assert min(errors) > -0.001, min(errors)
    assert errors[-1] < 0.001 and max(errors[100:]) < 0.011
