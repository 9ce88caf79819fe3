"""nidaqmx backend against a fake that behaves like nidaqmx's AnalogMultiChannelReader."""
from pathlib import Path

import numpy as np
import pytest

from flap_daq.backend import BackendFault
from flap_daq.backends.nidaqmx_backend import NidaqmxBackend
from flap_daq.calibration import load_calibration

CAL = load_calibration(Path(__file__).resolve().parents[1] / 'fixtures' / 'ati'
                       / 'FT43243-gamma-ip65-SI-65-5.cal')


class DaqReadError(Exception):
    """Shaped like nidaqmx.errors.DaqReadError: message + error_code."""

    def __init__(self, message, error_code):
        super().__init__(message)
        self.error_code = error_code


class FakeReader:
    """read_many_sample fills a (channels, n) float64 buffer in place and returns n.

    Gauge g of sample s reads 0.001 * (s + 1) * (g + 1) V; ``overrun_on`` raises -200279.
    """

    def __init__(self, overrun_on=()):
        self.calls = 0
        self.sample = 0
        self.overrun_on = set(overrun_on)

    def read_many_sample(self, data, number_of_samples_per_channel, timeout=10.0):
        self.calls += 1
        assert data.shape[0] == 6 and data.dtype == np.float64 and data.flags['C_CONTIGUOUS']
        if self.calls in self.overrun_on:
            raise DaqReadError('The application is not able to keep up with the hardware '
                               'acquisition. Increasing the buffer size...', -200279)
        n = number_of_samples_per_channel
        s = self.sample + np.arange(n)
        data[:, :n] = 0.001 * (s + 1)[None, :] * (np.arange(6) + 1)[:, None]
        self.sample += n
        return n


class FakeTask:
    def __init__(self):
        self.stopped = self.closed = False

    def stop(self):
        self.stopped = True

    def close(self):
        self.closed = True


def make(overrun_on=(), clock=None):
    opened = []
    reader = FakeReader(overrun_on)

    def open_task(device, channels, rate, buffer, range_v):
        opened.append((device, channels, rate, buffer, range_v))
        return FakeTask(), reader

    clock = clock or [1_000_000_000_000]
    be = NidaqmxBackend(CAL, 'Dev3', 'ai0:5', 9000.0, 10.0, open_task=open_task,
                        clock_ns=lambda: clock[0])
    return be, opened, reader, clock


def test_blocks_volts_to_forces_and_indices():
    be, opened, reader, clock = make()
    be.start()
    assert opened == [('Dev3', 'ai0:5', 9000.0, 18000, 10.0)]
    b1, b2 = be.read_block(1.0), be.read_block(1.0)
    assert len(b1) == 900 and b1.first_index == 0 and b2.first_index == 900
    assert b2.t0_ns - b1.t0_ns == 100_000_000                     # 900 samples at 9 kHz
    # sample 0: gauges (1..6) mV; Fx = sum_g UserAxisFx[g] * v_g, computed from the file by hand
    v = 0.001 * np.arange(1, 7)
    fx = np.dot([0.21450, -0.01841, 0.08579, -13.86796, -0.39291, 14.01242], v)
    ty = np.dot([0.83625, 0.00556, -0.42263, 0.30917, -0.41667, -0.31901], v)
    assert b1.data[0, 0] == pytest.approx(fx) and b1.data[0, 4] == pytest.approx(ty)
    assert b2.data[0, 0] == pytest.approx(901 * fx)
    be.stop()


def test_overrun_is_a_fault_and_restart_counts_the_loss():
    be, opened, reader, clock = make(overrun_on={2})
    be.start()
    assert len(be.read_block(1.0)) == 900
    with pytest.raises(BackendFault, match='-200279'):
        be.read_block(1.0)
    assert not be.health.ok and be.health.faults == 1 and 'overrun' in be.health.message
    clock[0] += 500_000_000                            # restarted 0.5 s after the start
    be.restart()
    assert len(opened) == 2 and be.health.ok and be.health.reconnects == 1
    b = be.read_block(1.0)
    assert b.first_index == 4500                       # placed on the device clock
    assert be.health.samples_dropped == 4500 - 900
    assert b.t0_ns == 1_000_000_000_000 + 500_000_000


def test_missing_driver_is_a_clear_fault():
    import importlib.util
    if importlib.util.find_spec('nidaqmx') is not None:
        pytest.skip('nidaqmx installed here')
    be = NidaqmxBackend(CAL)
    with pytest.raises(BackendFault, match='pip install nidaqmx'):
        be.start()
