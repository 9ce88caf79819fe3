"""A fake of the ``nidaqmx`` package (the parts the backend uses), behaving as NI documents it.

- ``Task().ai_channels.add_ai_voltage_chan(physical_channel, terminal_config, min_val, max_val)``
  records the channels; ``timing.cfg_samp_clk_timing(rate, sample_mode, samps_per_chan)`` sets the
  rate and the buffer size; ``start`` starts the sample clock (a fake clock the test advances).
- ``AnalogMultiChannelReader(task.in_stream).read_many_sample(data, n, timeout)`` fills ``data``
  (channels x n, C-contiguous float64) with the next n samples of each channel and returns n.
  If fewer than n are acquired before the timeout it waits out the timeout (the fake clock
  advances by it), copies what there is and raises ``DaqReadError(-200284)`` whose
  ``samps_per_chan_read`` says how many it consumed. If the acquisition got more than the buffer
  holds ahead of the reader, it raises -200279 (samples no longer available) with none read.
  ``fifo_overflow_after`` raises -200361 once that many samples were read.
- Voltages are clipped to the channel range, as an ADC does.
- Several ``add_ai_voltage_chan`` calls add channels to the task in order (the six gauges, then
  e.g. the trigger ``ai6`` and the pitot ``ai7``); ``FakeDevice.aux_volts[name](s)`` gives an
  extra channel's volts.
- A clock of its own (issue 21): the sample clock runs ``clock_drift_ppm`` fast against the host
  clock (``clock``), ``Task.start`` returns ``start_latency_s`` after the sample clock started,
  and each read that returns samples returns up to ``delivery_jitter_s`` (uniform) late.
"""
from __future__ import annotations

import enum
import math
import types
from typing import Callable, Optional

import numpy as np

READ_ALL_AVAILABLE = -1


class DaqError(Exception):
    def __init__(self, message, error_code, task_name=''):
        super().__init__(message)
        self._error_code = int(error_code)

    @property
    def error_code(self):
        return self._error_code


class DaqReadError(DaqError):
    def __init__(self, message, error_code, samps_per_chan_read, task_name=''):
        super().__init__(message, error_code, task_name)
        self._samps_per_chan_read = samps_per_chan_read

    @property
    def samps_per_chan_read(self):
        return self._samps_per_chan_read


class TerminalConfiguration(enum.Enum):
    RSE = 10083
    NRSE = 10078
    DIFF = 10106
    PSEUDO_DIFF = 12529
    DEFAULT = -1


class AcquisitionType(enum.Enum):
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class FakeDevice:
    """The hardware: a clock [ns] and a signal volts(sample_indices) -> (n, 6)."""

    def __init__(self, clock: list, volts: Optional[Callable[[np.ndarray], np.ndarray]] = None,
                 channels_available: int = 6, clock_drift_ppm: float = 0.0,
                 start_latency_s: float = 0.0, delivery_jitter_s: float = 0.0,
                 seed: int = 0) -> None:
        self.clock = clock
        self.rate_factor = 1.0 + clock_drift_ppm * 1e-6
        self.start_latency_ns = int(start_latency_s * 1e9)
        self.delivery_jitter_s = delivery_jitter_s
        self.rng = np.random.default_rng(seed)
        self.aux_volts: dict = {}
        self.volts = volts or (lambda s: 0.001 * (s + 1)[:, None] * (np.arange(6) + 1)[None, :])
        self.tasks: list['Task'] = []
        self.fifo_overflow_after: Optional[int] = None
        self.stall_at: Optional[int] = None          # the sample clock stops after this many
        self.reads: list[tuple[int, float]] = []     # (samples requested, timeout) per read


class _AIChannels:
    def __init__(self, task: 'Task') -> None:
        self.task = task

    def add_ai_voltage_chan(self, physical_channel, name_to_assign_to_channel='',
                            terminal_config=TerminalConfiguration.DEFAULT, min_val=-5.0,
                            max_val=5.0, units=None, custom_scale_name=''):
        if self.task.started:
            raise DaqError('Task is running: channels cannot be added', -200479)
        dev, _, chans = physical_channel.partition('/')
        if not dev or not chans:
            raise DaqError(f'Physical channel {physical_channel!r} is invalid', -200170)
        if not isinstance(terminal_config, TerminalConfiguration):
            raise TypeError('terminal_config must be a TerminalConfiguration')
        if not min_val < max_val:
            raise DaqError('Maximum value must be greater than the minimum value', -200082)
        if self.task.channel is None:
            self.task.channel = (physical_channel, terminal_config, float(min_val), float(max_val))
        self.task.channels.append((physical_channel, terminal_config, float(min_val), float(max_val)))


class _Timing:
    def __init__(self, task: 'Task') -> None:
        self.task = task

    def cfg_samp_clk_timing(self, rate, source='', active_edge=None,
                            sample_mode=AcquisitionType.FINITE, samps_per_chan=1000):
        if not isinstance(sample_mode, AcquisitionType):
            raise TypeError('sample_mode must be an AcquisitionType')
        self.task.rate, self.task.mode, self.task.buffer = float(rate), sample_mode, int(samps_per_chan)


class Task:
    def __init__(self, new_task_name=''):
        self.device: FakeDevice = CURRENT['device']
        self.device.tasks.append(self)
        self.channel = None          # the first add_ai_voltage_chan (the six gauges)
        self.channels: list = []
        self.rate = self.mode = self.buffer = None
        self.started = self.closed = False
        self.start_ns = 0
        self.consumed = 0
        self.ai_channels = _AIChannels(self)
        self.timing = _Timing(self)
        self.in_stream = types.SimpleNamespace(_task=self)

    def start(self):
        if self.channel is None or self.rate is None:
            raise DaqError('Task has no channels or no timing', -200478)
        self.started = True
        self.start_ns = self.device.clock[0]
        self.device.clock[0] += self.device.start_latency_ns     # the call returns late

    def stop(self):
        self.started = False

    def close(self):
        self.closed = True
        self.started = False

    def acquired(self) -> int:
        n = int((self.device.clock[0] - self.start_ns) * self.rate * self.device.rate_factor
                // 1_000_000_000)
        return n if self.device.stall_at is None else min(n, self.device.stall_at)


class AnalogMultiChannelReader:
    def __init__(self, task_in_stream):
        self._task: Task = task_in_stream._task

    def read_many_sample(self, data, number_of_samples_per_channel=READ_ALL_AVAILABLE,
                         timeout=10.0):
        t = self._task
        if not t.started:
            raise DaqError('Task is not running', -200473)
        dev = t.device
        n = number_of_samples_per_channel
        if n == READ_ALL_AVAILABLE:
            n = t.acquired() - t.consumed
        rows = 6 + len(t.channels) - 1
        if not (isinstance(data, np.ndarray) and data.dtype == np.float64 and data.ndim == 2
                and data.shape[0] == rows and data.shape[1] >= n and data.flags['C_CONTIGUOUS']):
            raise DaqError('Read buffer is too small or not (channels x samples) float64', -200229)
        dev.reads.append((n, float(timeout)))
        if t.acquired() - t.consumed > t.buffer:
            raise DaqReadError('Attempted to read samples that are no longer available '
                               '(the buffer overran)', -200279, 0)
        if t.acquired() - t.consumed < n:           # wait up to the timeout
            need_ns = t.start_ns + int(math.ceil((t.consumed + n) * 1e9 / (t.rate * dev.rate_factor)))
            if dev.stall_at is not None and t.consumed + n > dev.stall_at:
                need_ns = dev.clock[0] + int(timeout * 1e9)      # never comes: full timeout
            dev.clock[0] = min(max(dev.clock[0], need_ns), dev.clock[0] + int(timeout * 1e9))
        k = min(n, t.acquired() - t.consumed)
        if dev.fifo_overflow_after is not None and t.consumed + k > dev.fifo_overflow_after:
            k = max(0, dev.fifo_overflow_after - t.consumed)
            self._fill(data, k)
            dev.fifo_overflow_after = None
            raise DaqReadError('Onboard device memory overflow', -200361, k)
        self._fill(data, k)
        if k and dev.delivery_jitter_s:
            dev.clock[0] += int(dev.rng.uniform(0.0, dev.delivery_jitter_s) * 1e9)
        if k < n:
            raise DaqReadError('Some or all of the samples requested have not yet been acquired',
                               -200284, k)
        return k

    def _fill(self, data: np.ndarray, k: int) -> None:
        t = self._task
        s = np.arange(t.consumed, t.consumed + k)
        lo, hi = t.channel[2], t.channel[3]
        data[:6, :k] = np.clip(t.device.volts(s), lo, hi).T
        for row, (name, _cfg, lo, hi) in enumerate(t.channels[1:], start=6):
            f = t.device.aux_volts.get(name.partition('/')[2], lambda s: np.zeros(len(s)))
            data[row, :k] = np.clip(f(s), lo, hi)
        t.consumed += k


CURRENT: dict = {}


def module(device: FakeDevice) -> types.SimpleNamespace:
    """A stand-in for ``import nidaqmx`` bound to ``device``."""
    CURRENT['device'] = device
    return types.SimpleNamespace(
        Task=Task,
        constants=types.SimpleNamespace(TerminalConfiguration=TerminalConfiguration,
                                        AcquisitionType=AcquisitionType,
                                        READ_ALL_AVAILABLE=READ_ALL_AVAILABLE),
        stream_readers=types.SimpleNamespace(AnalogMultiChannelReader=AnalogMultiChannelReader),
        errors=types.SimpleNamespace(DaqError=DaqError, DaqReadError=DaqReadError))
