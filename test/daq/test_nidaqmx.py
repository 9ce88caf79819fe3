"""nidaqmx backend against a fake of the nidaqmx API (fake_nidaqmx.py), and the real API surface."""
import importlib
import importlib.util
import inspect
from pathlib import Path

import numpy as np
import pytest

import fake_nidaqmx
from flap_daq.backend import BackendFault
from flap_daq.backends import nidaqmx_backend
from flap_daq.backends.nidaqmx_backend import NidaqmxBackend
from flap_daq.calibration import load_calibration
from flap_daq.saturation import SaturationMonitor

FIXTURES = Path(__file__).resolve().parents[1] / 'fixtures' / 'ati'
CAL = load_calibration(FIXTURES / 'FT43243-gamma-ip65-SI-65-5.cal')      # 5 V: OutputRange 10
CAL10 = load_calibration(FIXTURES / 'FT43242-gamma-ip65-SI-130-10.cal')  # 10 V: OutputRange 20
T0 = 1_000_000_000_000


def make(cal=CAL, volts=None, block_rate_hz=10.0, **kw):
    clock = [T0]
    dev = fake_nidaqmx.FakeDevice(clock, volts)
    api = fake_nidaqmx.module(dev)
    be = NidaqmxBackend(cal, kw.pop('device', 'Dev3'), 'ai0:5', 9000.0, block_rate_hz,
                        api=lambda: api, clock_ns=lambda: clock[0], **kw)
    return be, dev, clock


def test_blocks_volts_to_forces_and_indices():
    be, dev, clock = make()
    be.start()
    task = dev.tasks[0]
    assert task.channel == ('Dev3/ai0:5', fake_nidaqmx.TerminalConfiguration.DIFF, -5.0, 5.0)
    assert task.rate == 9000.0 and task.buffer == 18000
    assert task.mode is fake_nidaqmx.AcquisitionType.CONTINUOUS
    b1, b2 = be.read_block(0.5), be.read_block(0.5)
    assert len(b1) == 900 and b1.first_index == 0 and b2.first_index == 900
    assert b2.t0_ns - b1.t0_ns == 100_000_000                     # 900 samples at 9 kHz
    # sample 0: gauges (1..6) mV; Fx = sum_g UserAxisFx[g] * v_g, computed from the file by hand
    v = 0.001 * np.arange(1, 7)
    fx = np.dot([0.21450, -0.01841, 0.08579, -13.86796, -0.39291, 14.01242], v)
    ty = np.dot([0.83625, 0.00556, -0.42263, 0.30917, -0.41667, -0.31901], v)
    assert b1.data[0, 0] == pytest.approx(fx) and b1.data[0, 4] == pytest.approx(ty)
    v2 = np.minimum(0.001 * 901 * np.arange(1, 7), 5.0)       # the ADC clips at the range
    assert b2.data[0, 0] == pytest.approx(np.dot([0.21450, -0.01841, 0.08579, -13.86796,
                                                  -0.39291, 14.01242], v2))
    assert b2.gauge_fraction[5] == 1.0 and b2.gauge_fraction[0] == pytest.approx(1800 * 0.001 / 5.0)
    be.stop()
    assert task.closed


@pytest.mark.parametrize('cal, expect', [(CAL, 5.0), (CAL10, 10.0)])
def test_input_range_is_half_the_output_range_span(cal, expect):
    assert cal.output_range_v == 2 * expect
    be, dev, _ = make(cal)
    be.start()
    assert dev.tasks[0].channel[2:] == (-expect, expect)


def test_range_and_terminal_configuration_parameters():
    be, dev, _ = make(range_v=2.0, terminal_config='rse')
    be.start()
    assert dev.tasks[0].channel[1:] == (fake_nidaqmx.TerminalConfiguration.RSE, -2.0, 2.0)
    with pytest.raises(ValueError, match='terminal_config'):
        make(terminal_config='diff')


def test_read_timeout_exceeds_the_block_period():
    be, dev, _ = make(block_rate_hz=1.0)                   # 9000-sample blocks, 1 s each
    be.start()
    b = be.read_block(0.5)
    assert len(b) == 9000
    assert dev.reads[0] == (9000, pytest.approx(2.5))      # > 1 s block period


def test_partial_read_on_timeout_is_kept_and_later_blocks_stay_contiguous():
    be, dev, clock = make()
    be.start()
    assert len(be.read_block(0.5)) == 900
    dev.stall_at = 1200                                    # the clock stops 300 samples later
    b = be.read_block(0.5)
    assert b.first_index == 900 and len(b) == 300          # DaqReadError(-200284): kept
    np.testing.assert_allclose(b.data[0], CAL.volts_to_wrench(
        np.minimum(0.001 * 901 * np.arange(1, 7), 5.0)[None])[0])
    assert be.health.ok and be.health.samples_dropped == 0
    dev.stall_at = None
    b = be.read_block(0.5)
    assert b.first_index == 1200 and len(b) == 900         # nothing shifted, nothing lost
    # the clock model's stamp: the fake delivers a sample one tick after it (acquired = ticks done)
    assert b.t0_ns == pytest.approx(T0 + round(1200 / 9000 * 1e9), abs=111_112)


def test_buffer_overrun_is_a_fault_and_restart_stamps_the_gap():
    be, dev, clock = make()
    be.start()
    assert len(be.read_block(0.5)) == 900
    clock[0] += 3 * 10**9                                 # 27000 samples behind, buffer 18000
    with pytest.raises(BackendFault, match='-200279'):
        be.read_block(0.5)
    assert not be.health.ok and be.health.overruns == 1 and 'overrun' in be.health.message
    be.restart()
    assert len(dev.tasks) == 2 and be.health.ok and be.health.reconnects == 1
    b = be.read_block(0.5)
    # the new task started 3.1 s in: placed on the device clock by the clock model's fit
    # (within the one tick by which the fake delivers late)
    assert b.first_index == pytest.approx(round(3.1 * 9000), abs=1)
    assert be.health.samples_dropped == b.first_index - 900
    assert b.t0_ns == pytest.approx(T0 + round(b.first_index / 9000 * 1e9), abs=111_112)


def test_fifo_overflow_keeps_the_samples_read_then_faults():
    be, dev, clock = make()
    be.start()
    dev.fifo_overflow_after = 500
    b = be.read_block(0.5)
    assert b.first_index == 0 and len(b) == 500            # what was read before -200361
    with pytest.raises(BackendFault, match='-200361'):
        be.read_block(0.5)
    assert be.health.overruns == 1 and 'FIFO' in be.health.message
    clock[0] += 10**9
    be.restart()
    b = be.read_block(0.5)
    assert b.first_index > 500 and be.health.samples_dropped == b.first_index - 500


def test_a_saturating_gauge_trips_saturation_while_the_wrench_looks_in_range():
    # gauge G2 at 4.9 V on a +-5 V range, the others chosen so the resolved wrench stays in range
    g = np.array([-0.269, 0.465, 4.9, 0.067, -0.277, -0.498])
    be, dev, _ = make(volts=lambda s: np.tile(g, (len(s), 1)))
    be.start()
    b = be.read_block(0.5)
    np.testing.assert_allclose(b.gauge_fraction, np.abs(g) / 5.0)
    wrench = CAL.matrix @ g
    load = np.abs(wrench) / CAL.rated_max
    assert load.max() < 0.8, load                           # the rated-load check alone passes
    mon = SaturationMonitor(CAL.rated_max, 0.8, gauge_fraction=0.95)
    assert not mon.update(b.data)                          # wrench only: not saturated
    assert mon.update(b.data, b.gauge_fraction) and mon.saturated_gauges == [2]
    assert 'G2' in mon.describe()
    np.testing.assert_allclose(mon.take_gauge_period(), np.abs(g) / 5.0)


def test_start_failure_is_a_clear_fault():
    be, dev, _ = make(device='')
    with pytest.raises(BackendFault, match='-200170'):
        be.start()
    assert dev.tasks[0].closed


def test_missing_package_or_driver_is_a_clear_fault():
    import ctypes.util
    if importlib.util.find_spec('nidaqmx') is not None and ctypes.util.find_library('nidaqmx'):
        pytest.skip('the NI-DAQmx driver is installed here')
    be = NidaqmxBackend(CAL)
    with pytest.raises(BackendFault, match='backend:=sim'):   # no package, or no NI driver
        be.start()


def _resolve(root, dotted):
    obj = root
    for part in dotted.split('.'):
        if isinstance(obj, type) and part in getattr(obj, '__members__', {}):
            obj = obj.__members__[part]
            continue
        if not hasattr(obj, part) and inspect.ismodule(obj):
            importlib.import_module(f'{obj.__name__}.{part}')
        obj = getattr(obj, part)
    return obj


def test_every_api_the_backend_uses_exists_in_the_real_nidaqmx():
    if importlib.util.find_spec('nidaqmx') is None:
        pytest.skip('nidaqmx not installed (requirements.txt pins nidaqmx==1.7.0)')
    real = nidaqmx_backend.import_nidaqmx()
    for dotted in nidaqmx_backend.API_USED:
        assert _resolve(real, dotted) is not None, dotted
    for dotted, kwargs in nidaqmx_backend.KWARGS_USED.items():
        params = inspect.signature(_resolve(real, dotted)).parameters
        for kw in kwargs:
            assert kw in params, f'{dotted} has no keyword {kw!r}'
    # the error codes the backend acts on are the documented ones
    from nidaqmx.error_codes import DAQmxErrors
    assert DAQmxErrors.SAMPLES_NO_LONGER_AVAILABLE.value == nidaqmx_backend.OVERRUN
    assert DAQmxErrors.SAMPLES_NOT_YET_AVAILABLE.value == nidaqmx_backend.TIMEOUT_CODE
    assert DAQmxErrors.INPUT_FIFO_OVERFLOW_2.value == nidaqmx_backend.FIFO_OVERFLOW
    # the fake's signatures match the real ones for every call the backend makes
    fake = fake_nidaqmx.module(fake_nidaqmx.FakeDevice([0]))
    pairs = [(fake_nidaqmx._AIChannels.add_ai_voltage_chan,
              'task.collections.AIChannelCollection.add_ai_voltage_chan'),
             (fake_nidaqmx._Timing.cfg_samp_clk_timing, 'task.Timing.cfg_samp_clk_timing'),
             (fake.stream_readers.AnalogMultiChannelReader.read_many_sample,
              'stream_readers.AnalogMultiChannelReader.read_many_sample'),
             (fake.errors.DaqReadError.__init__, 'errors.DaqReadError.__init__')]
    for mine, dotted in pairs:
        assert list(inspect.signature(mine).parameters)[:len(inspect.signature(
            _resolve(real, dotted)).parameters)] == list(inspect.signature(
                _resolve(real, dotted)).parameters)[:len(inspect.signature(mine).parameters)], dotted
    assert {m.name for m in fake.constants.TerminalConfiguration} == \
        {m.name for m in real.constants.TerminalConfiguration}


def test_a_drifting_device_clock_is_mapped_onto_the_host_timeline():
    """Issue 21: the fake's sample clock runs 100 ppm fast, starts 50 ms before the start call
    returns and delivers up to 5 ms late; the stamps are the true host times, not t0 + i / fs."""
    clock = [T0]
    dev = fake_nidaqmx.FakeDevice(clock, clock_drift_ppm=100.0, start_latency_s=0.05,
                                  delivery_jitter_s=0.005, seed=3)
    api = fake_nidaqmx.module(dev)
    be = NidaqmxBackend(CAL, 'Dev1', 'ai0:5', 9000.0, 33.0, api=lambda: api,
                        clock_ns=lambda: clock[0])
    be.start()
    start = dev.tasks[0].start_ns
    worst = 0.0
    for _ in range(33 * 600):                              # 10 min of reads
        b = be.read_block(0.5)
        true = start + (b.first_index + 1) / (9000 * (1 + 100e-6)) * 1e9   # the fake's tick
        if b.first_index > 9000 * 60:
            worst = max(worst, abs(b.t0_ns - true))
    st = be.clock.status()
    assert worst < 1e6, f'{worst / 1e6:.3f} ms from the device clock on the host timeline'
    assert st.drift_ppm == pytest.approx(100.0, abs=5.0)
    naive = T0 + 0.05e9 + b.first_index / 9000 * 1e9
    assert abs(naive - true) > 0.05e9, 'the naive stamp is off by the start latency and drift'


def test_the_clock_model_switched_off_gives_the_naive_stamps():
    clock = [T0]
    dev = fake_nidaqmx.FakeDevice(clock, clock_drift_ppm=100.0)
    api = fake_nidaqmx.module(dev)
    be = NidaqmxBackend(CAL, 'Dev1', 'ai0:5', 9000.0, 10.0, api=lambda: api,
                        clock_ns=lambda: clock[0])
    be.clock_options = {'enabled': False}
    be.start()
    for _ in range(100):
        b = be.read_block(0.5)
    assert b.t0_ns == T0 + round(b.first_index / 9000 * 1e9)
    assert be.clock.status().drift_ppm == pytest.approx(100.0, abs=20.0)   # still estimated


def test_trigger_and_pitot_inputs_share_the_task_and_its_sample_clock():
    be, dev, clock = make(aux_channels={'trigger': 'ai6', 'pitot': 'ai7'})
    dev.aux_volts['ai6'] = lambda s: np.where(s >= 450, 5.0, 0.0)
    dev.aux_volts['ai7'] = lambda s: 0.5 + 0.0 * s
    be.start()
    task = dev.tasks[0]
    assert [c[0] for c in task.channels] == ['Dev3/ai0:5', 'Dev3/ai6', 'Dev3/ai7']
    assert task.channels[1][2:] == (-10.0, 10.0)
    b = be.read_block(0.5)
    assert set(b.aux) == {'trigger', 'pitot'}
    assert np.flatnonzero(b.aux['trigger'] > 2.5)[0] == 450   # the edge at its own sample
    assert np.all(b.aux['pitot'] == 0.5)
    assert b.data[0, 0] == pytest.approx(np.dot([0.21450, -0.01841, 0.08579, -13.86796,
                                                  -0.39291, 14.01242], 0.001 * np.arange(1, 7)))
