"""NI USB-6341 (or any DAQmx device) through the ``nidaqmx`` package (NI's nidaqmx 1.7 API).

Six AI voltage channels (lab: ``Dev1/ai0:5``, differential), continuous hardware-timed
acquisition at ``sample_rate_hz``, block reads with ``AnalogMultiChannelReader.read_many_sample``
(about ``block_rate_hz`` per s), gauge volts -> F/T through the ATI calibration matrix.

What the DAQmx reference says, and what this backend does about it:

- A read that times out raises ``DaqReadError`` (-200284) whose ``samps_per_chan_read`` samples
  were already consumed from the buffer: they are kept (a short block), never dropped.
- The read timeout is always longer than a block period (``block_rate_hz`` may be 1).
- -200279 (samples no longer available: the buffer overran) and -200361 (device FIFO
  overflow) are overruns: the samples read before the error are kept, then the fault is
  reported (BackendFault, ``health.overruns``); ``restart`` re-arms the task and places it on
  the device clock, so the gap is stamped and counted in ``samples_dropped``, never joined.
- The ``.cal``'s ``OutputRange`` is the gauge voltage span: the input range defaults to
  +-OutputRange/2 (FT43243: +-5 V, FT43242: +-10 V).
- Each block carries its per-gauge peak |V| / range, so a saturating gauge is seen even when
  the resolved wrench looks in range.
- Time: sample i is the device's i-th sample clock tick; the backend reads the host clock when
  each read returns and the clock model (``flap_daq.clock_model``) maps the index onto the host
  timeline (the task's start reading only anchors the naive mapping, ``clock.model:=false``).
- Extra inputs (``aux_channels``: the hardware trigger, e.g. ``ai6``, and the pitot transducer,
  e.g. ``ai7``) are channels of the same task after the six gauges (+-10 V, same terminal
  configuration), so they share the sample clock; the block carries their volts in ``aux``.

``nidaqmx`` is imported lazily (``import_nidaqmx``) so the package works without it; tests pass
a fake module with the same API. ``API_USED`` lists every attribute the backend touches.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Optional

import numpy as np

from flap_daq.backend import Backend, BackendFault, Block
from flap_daq.calibration import Calibration

OVERRUN = -200279           # DAQmx: samples no longer available (the buffer overran)
FIFO_OVERFLOW = -200361     # DAQmx: the device's onboard FIFO overflowed
OVERRUN_CODES = (OVERRUN, FIFO_OVERFLOW)
TIMEOUT_CODE = -200284      # DAQmx: some or all samples were not available before the timeout

# Lab terminal configuration names -> nidaqmx.constants.TerminalConfiguration members.
TERMINAL_CONFIGS = {'differential': 'DIFF', 'rse': 'RSE', 'nrse': 'NRSE',
                    'pseudo_differential': 'PSEUDO_DIFF'}

# Every attribute of the nidaqmx package this module uses (checked against the real package).
API_USED = (
    'Task', 'Task.ai_channels', 'Task.timing', 'Task.in_stream', 'Task.start', 'Task.stop',
    'Task.close',
    'task.collections.AIChannelCollection.add_ai_voltage_chan',
    'task.Timing.cfg_samp_clk_timing',
    'constants.AcquisitionType.CONTINUOUS',
    *(f'constants.TerminalConfiguration.{m}' for m in TERMINAL_CONFIGS.values()),
    'stream_readers.AnalogMultiChannelReader',
    'stream_readers.AnalogMultiChannelReader.read_many_sample',
    'errors.DaqError', 'errors.DaqError.error_code',
    'errors.DaqReadError', 'errors.DaqReadError.samps_per_chan_read',
)
# Keyword arguments the backend passes, per call (checked against the real signatures).
KWARGS_USED = {
    'task.collections.AIChannelCollection.add_ai_voltage_chan': ('terminal_config', 'min_val',
                                                                 'max_val'),
    'task.Timing.cfg_samp_clk_timing': ('sample_mode', 'samps_per_chan'),
    'stream_readers.AnalogMultiChannelReader.read_many_sample': ('number_of_samples_per_channel',
                                                                 'timeout'),
}


def import_nidaqmx() -> Any:
    """The real nidaqmx module (with its submodules loaded), or a clear BackendFault."""
    try:
        import nidaqmx
        import nidaqmx.constants
        import nidaqmx.errors
        import nidaqmx.stream_readers  # noqa: F401 - loads the submodule attribute
    except ImportError as exc:
        raise BackendFault('backend nidaqmx needs the nidaqmx Python package and NI-DAQmx '
                           'driver (pip install nidaqmx); use backend:=sim without hardware') from exc
    return nidaqmx


def _error_code(exc: BaseException) -> Optional[int]:
    code = getattr(exc, 'error_code', None)
    return int(code) if code is not None else None


class NidaqmxBackend(Backend):
    name = 'nidaqmx'

    def __init__(self, calibration: Calibration, device: str = 'Dev1', channels: str = 'ai0:5',
                 sample_rate_hz: float = 9000.0, block_rate_hz: float = 10.0,
                 buffer_s: float = 2.0, range_v: float = 0.0,
                 terminal_config: str = 'differential',
                 api: Optional[Callable[[], Any]] = None,
                 clock_ns: Callable[[], int] = time.time_ns,
                 aux_channels: Optional[dict] = None, aux_range_v: float = 10.0) -> None:
        super().__init__(sample_rate_hz, calibration.rated_max, calibration.serial)
        if terminal_config not in TERMINAL_CONFIGS:
            raise ValueError(f'nidaqmx.terminal_config {terminal_config!r} is unknown; use one '
                             f'of {sorted(TERMINAL_CONFIGS)}')
        span = calibration.output_range_v
        self.range_v = float(range_v) if range_v > 0 else (span / 2.0 if span > 0 else 10.0)
        self.cal = calibration
        self.device, self.channels, self.terminal_config = device, channels, terminal_config
        self.block_n = max(1, int(round(sample_rate_hz / block_rate_hz)))
        self.block_period_s = self.block_n / self.sample_rate_hz
        self.buffer_samples = max(int(buffer_s * sample_rate_hz), 4 * self.block_n)
        self.api = api or import_nidaqmx
        self.clock_ns = clock_ns
        self.task: Any = None
        self.reader: Any = None
        self.t0_ns: Optional[int] = None     # device clock origin (first start)
        self._epoch_index = 0                # sample index of the current task's first sample
        self._read = 0                       # samples read from the current task
        self._pending_fault: Optional[str] = None
        self.aux = dict(aux_channels or {})         # role -> 'ai6'
        self.aux_range_v = float(aux_range_v)
        self._buf = np.zeros((6 + len(self.aux), self.block_n), dtype=np.float64)

    # ---- task ---------------------------------------------------------------------------
    def _open(self) -> None:
        nidaqmx = self.api()
        task = nidaqmx.Task()
        try:
            task.ai_channels.add_ai_voltage_chan(
                f'{self.device}/{self.channels}',
                terminal_config=getattr(nidaqmx.constants.TerminalConfiguration,
                                        TERMINAL_CONFIGS[self.terminal_config]),
                min_val=-self.range_v, max_val=self.range_v)
            for chan in self.aux.values():
                task.ai_channels.add_ai_voltage_chan(
                    f'{self.device}/{chan}',
                    terminal_config=getattr(nidaqmx.constants.TerminalConfiguration,
                                            TERMINAL_CONFIGS[self.terminal_config]),
                    min_val=-self.aux_range_v, max_val=self.aux_range_v)
            task.timing.cfg_samp_clk_timing(
                self.sample_rate_hz, sample_mode=nidaqmx.constants.AcquisitionType.CONTINUOUS,
                samps_per_chan=self.buffer_samples)
            reader = nidaqmx.stream_readers.AnalogMultiChannelReader(task.in_stream)
            task.start()
        except Exception:
            task.close()
            raise
        self.task, self.reader = task, reader

    def start(self) -> None:
        try:
            self._open()
        except BackendFault:
            raise
        except Exception as exc:   # DaqError from a missing device, a bad channel, ...
            raise BackendFault(f'nidaqmx: DAQmx could not start {self.device}/{self.channels} '
                               f'(error {_error_code(exc)}): {exc}; check the NI-DAQmx driver, '
                               'nidaqmx.device and nidaqmx.channels, or use backend:=sim '
                               'without hardware') from exc
        now = int(self.clock_ns())
        if self.t0_ns is None:
            self.t0_ns = now
            self._epoch_index = 0
            self.make_clock().start(now)
        else:   # a restart: place the new task on the same device clock, count the gap
            expected = self._epoch_index + self._read
            index = max(self.make_clock().index_at(now), expected)
            with self.health.lock:
                self.health.samples_dropped += index - expected
            self._epoch_index = index
        self._read = 0
        self._pending_fault = None
        self.health.good(f'acquiring {self.device}/{self.channels} at {self.sample_rate_hz:g} Hz, '
                         f'+-{self.range_v:g} V {self.terminal_config}')

    def stop(self) -> None:
        if self.task is not None:
            try:
                self.task.stop()
            finally:
                self.task.close()
                self.task = None
                self.reader = None

    def restart(self) -> None:
        """Re-arm after a fault (overrun); the gap is counted from the device clock."""
        self.stop()
        self.start()
        with self.health.lock:
            self.health.reconnects += 1

    # ---- reading ------------------------------------------------------------------------
    def read_timeout_s(self, timeout_s: float) -> float:
        """DAQmx read timeout: never shorter than two block periods (plus slack)."""
        return max(float(timeout_s), 2.0 * self.block_period_s + 0.5)

    def read_block(self, timeout_s: float) -> Optional[Block]:
        if self._pending_fault is not None:
            msg, self._pending_fault = self._pending_fault, None
            raise BackendFault(msg)
        if self.reader is None:
            raise BackendFault('nidaqmx backend not started')
        fault = None
        try:
            n = self.reader.read_many_sample(self._buf, number_of_samples_per_channel=self.block_n,
                                             timeout=self.read_timeout_s(timeout_s))
        except Exception as exc:   # nidaqmx.errors.DaqReadError / DaqError carry error_code
            code = _error_code(exc)
            n = int(getattr(exc, 'samps_per_chan_read', 0) or 0)   # consumed: keep them
            if code in OVERRUN_CODES:
                what = 'buffer overrun' if code == OVERRUN else 'device FIFO overflow'
                fault = (f'DAQmx {what} (error {code}) on {self.device}: samples were lost; '
                         'the acquisition restarts and the gap is counted')
                with self.health.lock:
                    self.health.overruns += 1
            elif code != TIMEOUT_CODE:
                fault = f'DAQmx read failed on {self.device} (error {code}): {exc}'
            if fault is not None:
                self.health.fault(fault)
                if n <= 0:
                    raise BackendFault(fault) from exc
                self._pending_fault = fault          # hand out the good samples first
        n = int(n) if n is not None else self.block_n
        if n <= 0:
            return None
        arrival = int(self.clock_ns())
        volts = self._buf[:6, :n].T
        index = self._epoch_index + self._read
        self._read += n
        with self.health.lock:
            self.health.samples_read += n
        gauge = np.abs(volts).max(axis=0) / self.range_v
        aux = {role: self._buf[6 + k, :n].copy() for k, role in enumerate(self.aux)} or None
        return self.stamped_block(index, self.cal.volts_to_wrench(volts), arrival,
                                  gauge_fraction=gauge, aux=aux)
