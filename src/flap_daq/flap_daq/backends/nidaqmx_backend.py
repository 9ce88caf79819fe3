"""NI USB-6341 (or any DAQmx device) through the ``nidaqmx`` package.

Six differential AI channels, continuous hardware-timed acquisition at ``sample_rate_hz``,
block reads with ``AnalogMultiChannelReader.read_many_sample`` (about ``block_rate_hz`` per s),
gauge volts -> F/T through the ATI calibration matrix. A buffer overrun (DAQmx error -200279)
is a fault: it is reported (BackendFault, health) and never swallowed; ``restart`` re-arms the
task and the lost samples are counted from the device clock.

``nidaqmx`` is imported lazily in ``open_nidaqmx_task`` so the package works without it.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Optional

import numpy as np

from flap_daq.backend import Backend, BackendFault, Block
from flap_daq.calibration import Calibration

NS = 1_000_000_000
OVERRUN = -200279           # DAQmx: the application is not keeping up with the hardware
TIMEOUT_CODE = -200284      # DAQmx: some or all samples were not available before the timeout


def open_nidaqmx_task(device: str, channels: str, sample_rate_hz: float, buffer_samples: int,
                      range_v: float) -> tuple[Any, Any]:
    """Create, configure and start a DAQmx task; returns (task, AnalogMultiChannelReader)."""
    try:
        import nidaqmx
        from nidaqmx.constants import AcquisitionType, TerminalConfiguration
        from nidaqmx.stream_readers import AnalogMultiChannelReader
    except ImportError as exc:
        raise BackendFault('backend nidaqmx needs the nidaqmx Python package and NI-DAQmx '
                           'driver (pip install nidaqmx); use backend:=sim without hardware') from exc
    task = nidaqmx.Task()
    try:
        task.ai_channels.add_ai_voltage_chan(
            f'{device}/{channels}', terminal_config=TerminalConfiguration.DIFF,
            min_val=-range_v, max_val=range_v)
        task.timing.cfg_samp_clk_timing(sample_rate_hz, sample_mode=AcquisitionType.CONTINUOUS,
                                        samps_per_chan=buffer_samples)
        reader = AnalogMultiChannelReader(task.in_stream)
        task.start()
    except Exception:
        task.close()
        raise
    return task, reader


def _error_code(exc: BaseException) -> Optional[int]:
    code = getattr(exc, 'error_code', None)
    return int(code) if code is not None else None


class NidaqmxBackend(Backend):
    name = 'nidaqmx'

    def __init__(self, calibration: Calibration, device: str = 'Dev1', channels: str = 'ai0:5',
                 sample_rate_hz: float = 9000.0, block_rate_hz: float = 10.0,
                 buffer_s: float = 2.0, open_task: Callable[..., tuple[Any, Any]] = open_nidaqmx_task,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        super().__init__(sample_rate_hz, calibration.rated_max, calibration.serial)
        self.cal = calibration
        self.device, self.channels = device, channels
        self.block_n = max(1, int(round(sample_rate_hz / block_rate_hz)))
        self.buffer_samples = max(int(buffer_s * sample_rate_hz), 4 * self.block_n)
        self.open_task = open_task
        self.clock_ns = clock_ns
        self.task: Any = None
        self.reader: Any = None
        self.t0_ns: Optional[int] = None     # device clock origin (first start)
        self._epoch_ns = 0                   # when the current task started
        self._epoch_index = 0                # sample index of the current task's first sample
        self._read = 0                       # samples read from the current task
        self._buf = np.zeros((6, self.block_n), dtype=np.float64)

    def start(self) -> None:
        range_v = self.cal.output_range_v if self.cal.output_range_v > 0 else 10.0
        self.task, self.reader = self.open_task(self.device, self.channels, self.sample_rate_hz,
                                                self.buffer_samples, range_v)
        now = int(self.clock_ns())
        if self.t0_ns is None:
            self.t0_ns = now
            self._epoch_index = 0
        else:   # a restart: place the new task on the same device clock, count the gap
            expected = self._epoch_index + self._read
            index = int(round((now - self.t0_ns) * self.sample_rate_hz / NS))
            index = max(index, expected)
            with self.health.lock:
                self.health.samples_dropped += index - expected
            self._epoch_index = index
        self._epoch_ns = now
        self._read = 0
        self.health.good(f'acquiring {self.device}/{self.channels} at {self.sample_rate_hz:g} Hz')

    def stop(self) -> None:
        if self.task is not None:
            try:
                self.task.stop()
            finally:
                self.task.close()
                self.task = None

    def restart(self) -> None:
        """Re-arm after a fault (overrun)."""
        self.stop()
        self.start()
        with self.health.lock:
            self.health.reconnects += 1

    def read_block(self, timeout_s: float) -> Optional[Block]:
        if self.reader is None:
            raise BackendFault('nidaqmx backend not started')
        try:
            n = self.reader.read_many_sample(self._buf, number_of_samples_per_channel=self.block_n,
                                             timeout=timeout_s)
        except Exception as exc:   # nidaqmx.errors.DaqReadError / DaqError carry error_code
            code = _error_code(exc)
            if code == TIMEOUT_CODE:
                return None
            if code == OVERRUN:
                msg = (f'DAQmx buffer overrun (error {OVERRUN}) on {self.device}: samples were '
                       'lost; the node did not read fast enough (lower sample_rate_hz or load)')
            else:
                msg = f'DAQmx read failed on {self.device} (error {code}): {exc}'
            self.health.fault(msg)
            raise BackendFault(msg) from exc
        n = int(n) if n is not None else self.block_n
        if n <= 0:
            return None
        volts = self._buf[:, :n].T
        index = self._epoch_index + self._read
        self._read += n
        with self.health.lock:
            self.health.samples_read += n
        t0 = self.t0_ns + int(round(index * NS / self.sample_rate_hz))
        return Block(index, t0, self.sample_rate_hz, self.cal.volts_to_wrench(volts))
