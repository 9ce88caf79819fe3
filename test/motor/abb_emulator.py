"""An ABB drive (ACS550 family, ABB Drives profile) on pymodbus's Modbus TCP server, 127.0.0.1.

Written from the ABB Drives profile as the drive manuals describe it, independently of the
driver under test (no import from flap_motor):
- holding registers (0-based): 0 control word, 1 REF1 (-20000..20000), 2 REF2, 3 status word
  (read-only), 101..105 actual values 0102..0106 (read-only), 1104 parameter 1105 REF1 MAX
  (rpm), 2201/2202 ACCELER/DECELER TIME 1 (0.1 s, 0..18000), 3017/3018 parameters 3018 COMM
  FAULT FUNC (0..3) / 3019 COMM FAULT TIME (0.1 s, 0..600: with 3018 = 1 a fieldbus silent that
  long trips the drive, fault 28; ``comm_params=False`` models a drive without them, exception
  2); anything else: exception 2;
  values out of range: exception 3.
- control word -> state machine: power-up SWITCH-ON INHIBITED; bit 0 = 0 with OFF2/OFF3
  inactive -> READY TO SWITCH ON; bit 0 = 1 from there (only) -> READY TO OPERATE; bit 3 ->
  OPERATION ENABLED; bits 4..6 all set -> OPERATING (follows REF1 on the accel/decel ramps).
  bit 0 = 0 while driving -> OFF1 ACTIVE (decel ramp) -> READY TO SWITCH ON at zero speed;
  bit 1 = 0 -> OFF2 (coast), bit 2 = 0 -> OFF3 (fast ramp), both end SWITCH-ON INHIBITED;
  bit 3 = 0 -> operation inhibited (coast). A fault latches FAULT (coast) until a rising edge of
  bit 7. Without bit 10 (REMOTE_CMD) only the stop bits act; in LOCAL control the fieldbus
  control word is ignored.
- test hooks: ``trip(code)``, ``hang(True)`` (requests get no answer: a comms timeout),
  ``set_local(True)``, ``disconnect()``; ``history`` lists the control words written.
"""
from __future__ import annotations

import asyncio
import socket
import threading
import time
from typing import Optional

from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice

CW, REF1, REF2, SW = 0, 1, 2, 3
ACT0 = 101
REF1MAX_REG = 1104
ACC_REG, DEC_REG = 2201, 2202
COMM_FUNC_REG, COMM_TIME_REG = 3017, 3018     # parameters 3018 COMM FAULT FUNC, 3019 COMM FAULT TIME
FULL = 20000

S_INHIBITED = 'SWITCH-ON INHIBITED'
S_READY_ON = 'READY TO SWITCH ON'
S_READY_RUN = 'READY TO OPERATE'
S_ENABLED = 'OPERATION ENABLED'
S_OFF1 = 'OFF1 ACTIVE'
S_OFF2 = 'OFF2 ACTIVE'
S_OFF3 = 'OFF3 ACTIVE'
S_FAULT = 'FAULT'


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class AbbDriveEmulator:
    """Run with ``with AbbDriveEmulator() as drive: ...`` (serves on ``drive.port``)."""

    def __init__(self, port: Optional[int] = None, unit_id: int = 1, ref1_max_rpm: int = 1190,
                 coast_time_s: float = 3.0, off3_time_s: float = 1.0,
                 comm_params: bool = True) -> None:
        self.port = port or free_port()
        self.comm_params = comm_params       # False: a model without 3018/3019 (exception 2)
        self.unit_id = unit_id
        self.ref1_max = ref1_max_rpm
        self.coast_time_s, self.off3_time_s = coast_time_s, off3_time_s
        self.lock = threading.RLock()
        self.state = S_INHIBITED
        self.cw = 0
        self.ref1 = 0
        self.acc, self.dec = 50, 50          # power-up values (0.1 s), overwritten by the driver
        self.speed = 0.0                     # rpm
        self.fault_code = 0
        self.fault_persistent = False
        self.remote = True
        self.alarm = False
        self.comm_func, self.comm_time = 0, 30   # power-up: no comm-loss supervision
        self._last_request = time.monotonic()
        self.history: list[int] = []
        self._t = time.monotonic()
        self._hang = threading.Event()
        self._loop: Optional[asyncio.AbstractEventLoop] = None
        self._server: Optional[ModbusTcpServer] = None
        self._thread: Optional[threading.Thread] = None

    # -- physics ------------------------------------------------------------------------------
    def _target(self) -> Optional[float]:
        """Speed the ramp goes to; None = coasting (no torque)."""
        if self.state in (S_FAULT, S_OFF2, S_INHIBITED, S_READY_ON, S_READY_RUN):
            return None
        if self.state in (S_OFF1, S_OFF3):
            return 0.0
        if not (self.cw & 0x10 and self.cw & 0x40):   # RFG output / input forced to zero
            return 0.0
        return self.ref1 / FULL * self.ref1_max

    def _operating(self) -> bool:
        return self.state == S_ENABLED and (self.cw & 0x70) == 0x70

    def _update(self) -> None:
        now = time.monotonic()
        dt, self._t = now - self._t, now
        target = self._target()
        if target is None:
            rate, target = self.ref1_max / self.coast_time_s, 0.0
        elif self.state == S_OFF3:
            rate = self.ref1_max / self.off3_time_s
        elif self._operating() and not self.cw & 0x20:     # ramp hold
            rate = 0.0
        else:
            secs = (self.acc if abs(target) > abs(self.speed) else self.dec) / 10.0
            rate = float('inf') if secs == 0 else self.ref1_max / secs
        step = rate * dt
        if abs(target - self.speed) <= step:
            self.speed = target
        else:
            self.speed += step if target > self.speed else -step
        if abs(self.speed) < 1e-6:
            self.speed = 0.0
            if self.state == S_OFF1:
                self.state = S_READY_ON
            elif self.state in (S_OFF2, S_OFF3):
                self.state = S_INHIBITED

    def _status_word(self) -> int:
        st = self.state
        sw = 0
        if st in (S_READY_ON, S_READY_RUN, S_ENABLED, S_OFF1):
            sw |= 1 << 0
        if st in (S_READY_RUN, S_ENABLED):
            sw |= 1 << 1
        if st == S_ENABLED:
            sw |= 1 << 2
        if st == S_FAULT:
            sw |= 1 << 3
        if st != S_OFF2:
            sw |= 1 << 4
        if st != S_OFF3:
            sw |= 1 << 5
        if st == S_INHIBITED:
            sw |= 1 << 6
        if self.alarm:
            sw |= 1 << 7
        target = self._target()
        if self._operating() and target is not None and abs(self.speed - target) <= 0.01 * self.ref1_max:
            sw |= 1 << 8
        if self.remote:
            sw |= 1 << 9
        sw |= 1 << 12                       # external run enable present
        return sw

    def _actuals(self) -> list[int]:
        n = self.speed / self.ref1_max
        vals = [round(self.speed), round(self.speed / 30.0 * 10), round((2.0 + 18.0 * n * n) * 10),
                round(80.0 * n * n * 10) if self._target() is not None else 0,
                round(7.5 * abs(n) ** 3 * 10)]
        return [v & 0xFFFF for v in vals]

    # -- control word -------------------------------------------------------------------------
    def _control(self, cw: int) -> None:
        prev, self.history = self.cw, self.history + [cw]
        if not self.remote:
            return                                        # LOCAL: the fieldbus is ignored
        if not cw & 0x0400:                               # no REMOTE_CMD: stop bits only
            cw = self.cw & ~(~cw & 0x7)
        self.cw = cw
        if self.state == S_FAULT:
            if cw & 0x80 and not prev & 0x80 and not self.fault_persistent:
                self.state, self.fault_code = S_INHIBITED, 0
            return
        if not cw & 0x2:
            if self.state != S_INHIBITED:
                self.state = S_OFF2
            return
        if not cw & 0x4:
            if self.state in (S_ENABLED, S_OFF1):
                self.state = S_OFF3
            elif self.state != S_OFF3:
                self.state = S_INHIBITED
            return
        if self.state in (S_OFF2, S_OFF3):
            return                                         # finish the stop first
        if not cw & 0x1:
            if self.state in (S_READY_RUN, S_ENABLED):
                self.state = S_OFF1 if self.speed != 0 else S_READY_ON
            elif self.state == S_INHIBITED:
                self.state = S_READY_ON
            return
        if self.state in (S_READY_ON, S_OFF1):             # bit 0 = 1 only from here
            self.state = S_READY_RUN
        if self.state == S_READY_RUN and cw & 0x8:
            self.state = S_ENABLED
        elif self.state == S_ENABLED and not cw & 0x8:
            self.state = S_READY_RUN                       # operation inhibited: coast

    # -- Modbus -------------------------------------------------------------------------------
    def _supervise(self) -> None:
        """Parameter 3018 = 1 (FAULT): a silent fieldbus for 3019 trips the drive (fault 28)."""
        if (self.comm_func == 1 and self.state not in (S_FAULT, S_INHIBITED, S_READY_ON)
                and time.monotonic() - self._last_request > self.comm_time / 10.0):
            self.state, self.fault_code = S_FAULT, 28      # SERIAL 1 ERR

    async def _watch(self) -> None:
        while True:
            with self.lock:
                self._update()
                self._supervise()
            await asyncio.sleep(0.05)

    async def _action(self, fc, start, address, count, registers, values):
        while self._hang.is_set():
            await asyncio.sleep(0.05)
        with self.lock:
            self._update()
            self._supervise()
            self._last_request = time.monotonic()
            if values is None and not self.comm_params and \
                    start <= COMM_TIME_REG and COMM_FUNC_REG < start + count:
                return ExcCodes.ILLEGAL_ADDRESS
            if values is None:                  # read: refresh the live registers
                registers[SW - start] = self._status_word()
                registers[ACT0 - start:ACT0 - start + 5] = self._actuals()
                registers[CW - start], registers[REF1 - start] = self.cw, self.ref1 & 0xFFFF
                registers[ACC_REG - start], registers[DEC_REG - start] = self.acc, self.dec
                registers[COMM_FUNC_REG - start] = self.comm_func
                registers[COMM_TIME_REG - start] = self.comm_time
                return None
            for i, v in enumerate(values):
                addr = address + i
                signed = v - 0x10000 if v & 0x8000 else v
                if addr == REF1 and not -FULL <= signed <= FULL:
                    return ExcCodes.ILLEGAL_VALUE
                if addr in (ACC_REG, DEC_REG) and not 0 <= v <= 18000:
                    return ExcCodes.ILLEGAL_VALUE
                if (addr == COMM_FUNC_REG and v > 3) or (addr == COMM_TIME_REG and v > 600):
                    return ExcCodes.ILLEGAL_VALUE
                if addr == REF1MAX_REG:
                    return ExcCodes.ILLEGAL_ADDRESS     # not writable here (set on the panel)
                if addr in (COMM_FUNC_REG, COMM_TIME_REG) and not self.comm_params:
                    return ExcCodes.ILLEGAL_ADDRESS
            for i, v in enumerate(values):
                addr = address + i
                if addr == CW:
                    self._control(v)
                elif addr == REF1:
                    if self.remote and (self.cw & 0x0400):
                        self.ref1 = v - 0x10000 if v & 0x8000 else v
                elif addr == ACC_REG:
                    self.acc = v
                elif addr == DEC_REG:
                    self.dec = v
                elif addr == COMM_FUNC_REG:
                    self.comm_func = v
                elif addr == COMM_TIME_REG:
                    self.comm_time = v
            return None

    def _device(self) -> SimDevice:
        R = DataType.REGISTERS
        return SimDevice(id=self.unit_id, action=self._action, simdata=[
            SimData(0, count=3, values=0, datatype=R),
            SimData(3, count=1, values=0, datatype=R, readonly=True),
            SimData(4, count=2, values=0, datatype=R, readonly=True),
            SimData(101, count=5, values=0, datatype=R, readonly=True),
            SimData(1104, count=1, values=self.ref1_max, datatype=R),
            SimData(2201, count=2, values=0, datatype=R),
            SimData(3017, count=2, values=0, datatype=R)])

    # -- lifecycle and hooks ------------------------------------------------------------------
    def start(self) -> 'AbbDriveEmulator':
        ready = threading.Event()

        async def serve() -> None:
            self._server = ModbusTcpServer(self._device(), address=('127.0.0.1', self.port))
            asyncio.get_running_loop().call_soon(ready.set)
            watch = asyncio.ensure_future(self._watch())
            try:
                await self._server.serve_forever()
            finally:
                watch.cancel()

        def run() -> None:
            self._loop = asyncio.new_event_loop()
            try:
                self._loop.run_until_complete(serve())
            except (asyncio.CancelledError, Exception):
                pass
            finally:
                self._loop.close()

        self._thread = threading.Thread(target=run, name='abb-emulator', daemon=True)
        self._thread.start()
        if not ready.wait(10):
            raise RuntimeError('ABB emulator did not start')
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:      # wait until it accepts connections
            try:
                socket.create_connection(('127.0.0.1', self.port), timeout=0.5).close()
                return self
            except OSError:
                time.sleep(0.05)
        raise RuntimeError(f'ABB emulator not listening on {self.port}')

    def stop(self) -> None:
        self._hang.clear()
        if self._loop is not None and self._server is not None and self._loop.is_running():
            fut = asyncio.run_coroutine_threadsafe(self._server.shutdown(), self._loop)
            try:
                fut.result(timeout=10)
            except Exception:
                pass
        if self._thread is not None:
            self._thread.join(timeout=10)

    def __enter__(self) -> 'AbbDriveEmulator':
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def trip(self, code: int = 16, persistent: bool = False) -> None:
        """A drive fault (e.g. 16 EARTH FAULT): FAULT, the fan coasts. A persistent fault's
        cause stays until ``clear_fault_cause``, so a reset pulse does not clear it."""
        with self.lock:
            self._update()
            self.state, self.fault_code, self.fault_persistent = S_FAULT, code, persistent

    def clear_fault_cause(self) -> None:
        with self.lock:
            self.fault_persistent = False

    def hang(self, on: bool) -> None:
        """Stop answering (on) / answer again (off)."""
        (self._hang.set if on else self._hang.clear)()

    def set_local(self, on: bool) -> None:
        with self.lock:
            self.remote = not on

    def snapshot(self) -> dict:
        with self.lock:
            self._update()
            return {'state': self.state, 'speed_rpm': self.speed, 'ref1': self.ref1,
                    'acc': self.acc, 'dec': self.dec, 'sw': self._status_word(), 'cw': self.cw}
