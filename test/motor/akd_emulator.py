"""A Kollmorgen AKD pitch drive emulator on 127.0.0.1: Modbus TCP on pymodbus's server.

Holding registers as the lab's MPS code uses them (LAB-RIG.md section 2; 32-bit values in two
registers, 64-bit in four, most significant word first). The drive's state machine:
DRV.EN enables (reads back 1 while enabled), DRV.DIS (236, write 1) disables; a motion task is stored with MT.NUM=1, MT.LOAD, MT.ACC/DEC/V/P, MT.CTRL
(1 relative, 0 absolute) and MT.SET, and started by MT.MOVE=1: then the moving bit (bit 0 of
register 268) is set and the position feedback (588) ramps at MT.V to the target, where the bit
clears. Refusals (Modbus exception ILLEGAL_VALUE / DEVICE_FAILURE): MT.MOVE with the drive
disabled, with no stored task, while a task moves, at an active limit, or in a drive fault.
Injectable: a drive fault (motion stops, the drive disables, writes fail; with ``droop`` the
arm then sinks, as an unpowered arm does), a limit switch (register 618; motion stops), a stall
(the next move never completes), a hang (requests get no answer: an unreachable drive).
"""
from __future__ import annotations

import asyncio
import socket
import struct
import threading
import time
from typing import Optional

from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import SimData, SimDevice
from pymodbus.simulator.simutils import DataType

RPM_SCALE = 17476.3
# register: (name, words, signed)
REGISTERS = {236: ('DRV.DIS', 2, True), 254: ('DRV.EN', 2, True), 268: ('STATUS', 2, False), 290: ('OFFSET', 4, False),
             526: ('MT.ACC', 4, True), 532: ('MT.CTRL', 2, True), 536: ('MT.DEC', 4, True),
             542: ('MT.LOAD', 2, True), 544: ('MT.MOVE', 2, True), 548: ('MT.NUM', 2, True),
             550: ('MT.P', 4, True), 554: ('MT.SET', 2, True), 566: ('MT.V', 2, True),
             588: ('POSITION', 4, True), 618: ('LIMIT', 2, True), 620: ('LIMIT.MODE', 2, True)}
_FMT = {(2, True): '>i', (2, False): '>I', (4, True): '>q', (4, False): '>Q'}


def _regs(value: int, words: int, signed: bool) -> list[int]:
    raw = struct.pack(_FMT[(words, signed)], int(value))
    return [int.from_bytes(raw[i:i + 2], 'big') for i in range(0, len(raw), 2)]


def _value(regs: list[int], signed: bool) -> int:
    raw = b''.join(int(r).to_bytes(2, 'big') for r in regs)
    return struct.unpack(_FMT[(len(regs), signed)], raw)[0]


class AkdEmulator:
    def __init__(self, position_counts: int = 0, counts_per_s_per_rpm: float = 47761.0) -> None:
        self._lock = threading.Lock()
        self.enabled = False
        self.pos = float(position_counts)
        self.counts_per_s_per_rpm = counts_per_s_per_rpm   # arm speed per rpm (confirm on the rig)
        self.task: dict[str, int] = {}
        self.stored: Optional[dict[str, int]] = None
        self.target: Optional[float] = None
        self.speed = 0.0
        self.fault = False
        self.limit = 0
        self.stall = False
        self.writes: list[tuple[str, int]] = []
        self.droop = 0.0                       # counts/s the arm sinks once faulted
        self.write_times: list[tuple[float, str, int]] = []   # (wall clock, name, value)
        self._hang = threading.Event()
        self.refusals: list[tuple[str, int]] = []
        self._t = time.monotonic()
        with socket.socket() as s:
            s.bind(('127.0.0.1', 0))
            self.port = s.getsockname()[1]
        self._loop = asyncio.new_event_loop()
        self._server: Optional[ModbusTcpServer] = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 20
        while True:
            try:
                socket.create_connection(('127.0.0.1', self.port), timeout=1).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError('the AKD emulator did not start')
                time.sleep(0.05)

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._loop.run_until_complete(self._serve())

    async def _serve(self) -> None:
        device = SimDevice(id=1, simdata=[SimData(0, count=700, values=0,
                                                  datatype=DataType.REGISTERS)],
                           action=self._action)
        self._server = ModbusTcpServer(device, address=('127.0.0.1', self.port))
        await self._server.serve_forever()

    # -- test controls --------------------------------------------------------------------
    def inject_fault(self, droop_counts_per_s: float = 0.0) -> None:
        """A drive fault: motion stops where it is, the drive disables, writes are refused;
        the arm sinks at ``droop_counts_per_s`` (0: a brake holds it)."""
        with self._lock:
            self._advance()
            self.fault, self.enabled, self.target = True, False, None
            self.droop = float(droop_counts_per_s)

    def hang(self, on: bool) -> None:
        """Requests get no answer while on (the client times out)."""
        if on:
            self._hang.set()
        else:
            self._hang.clear()

    def set_limit(self, value: int) -> None:
        """Register 618 (limit switch state); non-zero stops the motion at once."""
        with self._lock:
            self._advance()
            self.limit = int(value)
            if value:
                self.target = None

    def stall_next_move(self) -> None:
        """The next move starts (moving bit set) but never gets anywhere."""
        with self._lock:
            self.stall = True

    @property
    def moving(self) -> bool:
        with self._lock:
            self._advance()
            return self.target is not None

    def position(self) -> float:
        with self._lock:
            self._advance()
            return self.pos

    def enabled_at(self, t_wall: float) -> bool:
        """Whether the drive was enabled at wall-clock time ``t_wall`` (DRV.EN/DRV.DIS log)."""
        with self._lock:
            state = False
            for t, name, value in self.write_times:
                if t > t_wall:
                    break
                if name == 'DRV.EN':
                    state = value == 1
                elif name == 'DRV.DIS' and value == 1:
                    state = False
            return state

    def written(self, name: str) -> list[int]:
        with self._lock:
            return [v for n, v in self.writes if n == name]

    def close(self) -> None:
        if self._server is not None:
            fut = asyncio.run_coroutine_threadsafe(self._server.shutdown(), self._loop)
            try:
                fut.result(timeout=10)
            except Exception:
                pass
        self._thread.join(timeout=10)

    # -- drive ------------------------------------------------------------------------------
    def _advance(self) -> None:
        now = time.monotonic()
        dt, self._t = now - self._t, now
        if self.fault and self.droop:
            self.pos -= self.droop * dt
        if self.target is None or self.stall_active:
            return
        step = self.speed * dt
        if abs(self.target - self.pos) <= step:
            self.pos, self.target = self.target, None
        else:
            self.pos += step if self.target > self.pos else -step

    stall_active = False

    def _status(self) -> int:
        return 1 if self.target is not None else 0

    def _read_value(self, address: int) -> int:
        name = REGISTERS[address][0]
        if name == 'STATUS':
            return self._status()
        if name == 'POSITION':
            return int(round(self.pos))
        if name == 'LIMIT':
            return self.limit
        if name == 'DRV.EN':
            return int(self.enabled)
        return self.task.get(name, 0)

    async def _action(self, function_code: int, start_address: int, address: int, count: int,
                      registers: list[int], set_values) -> Optional[ExcCodes]:
        while self._hang.is_set():
            await asyncio.sleep(0.05)
        with self._lock:
            self._advance()
            if set_values is None:        # a read: refresh the registers it covers
                for reg, (_name, words, signed) in REGISTERS.items():
                    if reg < address + count and reg + words > address:
                        off = reg - start_address
                        registers[off:off + words] = _regs(self._read_value(reg), words, signed)
                return None
            values = list(set_values)
            if address not in REGISTERS or REGISTERS[address][1] != len(values):
                self.refusals.append((f'register {address} x{len(values)}', ExcCodes.ILLEGAL_ADDRESS))
                return ExcCodes.ILLEGAL_ADDRESS
            name, _words, signed = REGISTERS[address]
            value = _value(values, signed)
            self.writes.append((name, value))
            self.write_times.append((time.time(), name, value))
            refusal = self._write(name, value)
            if refusal is not None:
                self.refusals.append((name, refusal))
            return refusal

    def _write(self, name: str, value: int) -> Optional[ExcCodes]:
        if self.fault:
            return ExcCodes.DEVICE_FAILURE
        if name == 'DRV.EN':
            self.enabled = value == 1
            return None
        if name == 'DRV.DIS':
            if value == 1:
                self.enabled = False
            return None
        if name in ('STATUS', 'POSITION', 'OFFSET', 'LIMIT'):
            return ExcCodes.ILLEGAL_ADDRESS       # read-only
        if name == 'MT.SET':
            if self.task.get('MT.NUM') != 1:
                return ExcCodes.ILLEGAL_VALUE
            self.stored = dict(self.task)
            return None
        if name == 'MT.MOVE':
            if value != 1:
                return ExcCodes.ILLEGAL_VALUE
            if not self.enabled or self.stored is None or self.limit:
                return ExcCodes.DEVICE_FAILURE
            if self.target is not None:
                return ExcCodes.DEVICE_BUSY
            t = self.stored
            rel = t.get('MT.CTRL', 0) == 1
            self.target = self.pos + t.get('MT.P', 0) if rel else float(t.get('MT.P', 0))
            self.speed = abs(t.get('MT.V', 0)) / RPM_SCALE * self.counts_per_s_per_rpm
            self.stall_active, self.stall = self.stall, False
            if self.target == self.pos:
                self.target = None
            return None
        self.task[name] = value
        return None
