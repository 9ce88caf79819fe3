"""Pitch arm on the lab's Kollmorgen AKD servo drive over Modbus TCP (``akd`` pitch backend).

At connect: wait until no motion task runs, enable the drive (DRV.EN = 1), read the position.
A move is motion task 1 relative to the measured position, written in the lab's order (MT.NUM,
MT.LOAD, ACC, DEC, V, P, MT.CTRL, MT.SET, MT.MOVE). It is complete when the drive's moving bit
is clear and the measured angle is within ``tolerance_deg`` of the target (the lab only waited
3 s). The angle is always the position register: angle = (POS + offset_counts) / counts_per_deg.

As the lab runs it (``run_trials.m``, ``Pitch_disable.m``): with ``disable_while_measuring``
the drive is disabled (register 236 DRV.DIS = 1) once the arm has arrived and settled, and only
then is the arm reported settled (so the tare and the trial see no servo dither or PWM noise);
it is enabled (DRV.EN = 1) before the next move. While the arm stands, it is supervised: the
angle is read and a drift beyond ``tolerance_deg`` from the target, or a drive that reads back
disabled while it should hold, is a fault. A limit switch, a refused write (a drive fault
answers with a Modbus exception) and a move that does not complete within ``timeout_s`` are
faults too.

All Modbus I/O runs in a thread of its own: the node's tick (the Galil's wingbeat loop) only
reads the newest values, so an unreachable drive cannot slow it down.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Optional

from flap_motor.backends import akd_registers as R
from flap_motor.backends.base import no_confirmation
from flap_motor.ramp import NS


class AkdError(RuntimeError):
    """The AKD refused a request or cannot be reached."""


@dataclass(frozen=True)
class AkdConfig:
    host: str = '192.168.1.202'
    port: int = 502
    unit_id: int = 1
    counts_per_deg: float = 16 * 29850.74
    offset_counts: float = 52238083.0
    velocity_rpm: float = 100.0
    accel_rpmps: float = 1000.0
    tolerance_deg: float = 0.05
    timeout_s: float = 30.0
    io_timeout_s: float = 1.0
    poll_interval_s: float = 0.05
    disable_while_measuring: bool = True


class AkdPitchArm:
    """Body pitch on the AKD; ``update`` returns the fault texts the I/O thread found."""

    simulated = False
    prompts: list[str] = []       # never any: the drive moves the arm

    def __init__(self, config: AkdConfig, settle_s: float, t_ns: int, client=None) -> None:
        if not (config.counts_per_deg != 0 and math.isfinite(config.counts_per_deg)):
            raise ValueError('akd.counts_per_deg must be a non-zero number')
        self.cfg = config
        self.settle_ns = int(round(settle_s * NS))
        if client is None:
            from pymodbus.client import ModbusTcpClient
            client = ModbusTcpClient(config.host, port=config.port, timeout=config.io_timeout_s,
                                     retries=0)
        self.client = client
        if not self.client.connect():
            raise AkdError(f'cannot connect to the AKD pitch drive at {config.host}:{config.port} '
                           '(check akd.host/akd.port, the drive power and the network)')
        if self._status() & R.STATUS_MOVING:
            raise AkdError('the AKD pitch drive runs a motion task at start-up; wait for it to '
                           'finish and start again')
        self._write(R.DRV_EN, 1, 2, 'DRV.EN')
        self._enabled = True
        self._pos = self._angle()
        self.setpoint = self._pos
        self._target: Optional[float] = None       # angle of the running move [rad]
        self._pending: Optional[float] = None
        self._request: Optional[float] = None      # a command the I/O thread has yet to take
        self._move_ns = 0
        self._arrived_ns: Optional[int] = self._now() - self.settle_ns
        self._settled = False
        self._stopped_off_ns: Optional[int] = None   # moving bit clear, outside tolerance since
        self._drift_reported = False
        self.hold = ''                               # a condition that blocks /motor/reset
        self._faults: list[str] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._io_loop, name='akd-io', daemon=True)
        self._thread.start()

    @staticmethod
    def _now() -> int:
        return time.monotonic_ns()

    # -- the I/O thread -----------------------------------------------------------------------
    def _io_loop(self) -> None:
        while not self._stop.is_set():
            t0 = self._now()
            try:
                fault = self._cycle(t0)
            except AkdError as exc:
                fault = f'pitch arm: {exc}'
            except Exception as exc:   # the drive's I/O: a fault, never a dead thread
                fault = f'pitch arm: unexpected error talking to the AKD: {exc!r}'
            if fault:
                with self._lock:
                    self._faults.append(fault)
            spent = (self._now() - t0) / NS
            self._stop.wait(max(0.0, self.cfg.poll_interval_s - spent))

    def _cycle(self, t_ns: int) -> str:
        with self._lock:
            request, self._request = self._request, None
        if request is not None:
            if self._target is not None or self._status() & R.STATUS_MOVING:
                self._pending = request            # one motion task at a time: after this one
            else:
                self._begin(t_ns, request)
        return self._poll(t_ns)

    # -- Modbus -------------------------------------------------------------------------------
    # -- Modbus -------------------------------------------------------------------------------
    def _read(self, address: int, words: int, signed: bool, name: str) -> int:
        try:
            rr = self.client.read_holding_registers(address, count=words,
                                                    device_id=self.cfg.unit_id)
        except Exception as exc:
            raise AkdError(f'reading {name} (register {address}) from the AKD failed: {exc}') from None
        if rr.isError():
            raise AkdError(f'the AKD refused reading {name} (register {address}): {rr}')
        regs = list(getattr(rr, 'registers', None) or [])
        if len(regs) != words:      # a short (or long) reply is a device fault, not a crash
            raise AkdError(f'the AKD answered reading {name} (register {address}) with {len(regs)} '
                           f'register(s) instead of {words}: a broken reply (cable, gateway?)')
        return R.from_registers(regs, signed)

    def _write(self, address: int, value: int, words: int, name: str) -> None:
        try:
            rr = self.client.write_registers(address, R.to_registers(value, words),
                                             device_id=self.cfg.unit_id)
        except Exception as exc:
            raise AkdError(f'writing {name} (register {address}) to the AKD failed: {exc}') from None
        if rr.isError():
            code = getattr(rr, 'exception_code', '?')
            raise AkdError(f'the AKD refused writing {name} = {value} (register {address}, Modbus '
                           f'exception {code}): a drive fault? Check the drive display')

    def _status(self) -> int:
        return self._read(R.DRV_STATUS, 2, False, 'drive status')

    def _counts(self) -> int:
        return self._read(R.POSITION, 4, True, 'position feedback')

    def _angle(self) -> float:
        return math.radians((self._counts() + self.cfg.offset_counts) / self.cfg.counts_per_deg)

    # -- PitchArm (called from the node's tick: no I/O here) ----------------------------------
    def command(self, t_ns: int, pitch_rad: float) -> None:
        with self._lock:
            self.setpoint, self._request, self._settled = pitch_rad, pitch_rad, False

    def update(self, t_ns: int) -> str:
        """The faults the I/O thread found since the last call ('' if none)."""
        with self._lock:
            faults, self._faults = self._faults, []
        return '; '.join(faults)

    def position(self, t_ns: int) -> float:
        return self._pos

    def settled(self, t_ns: int) -> bool:
        """Arrived, settled for settle_s and (disable_while_measuring) the drive disabled."""
        with self._lock:
            return self._settled and self._request is None

    def confirm(self, t_ns: int) -> str:
        raise RuntimeError(no_confirmation('akd'))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5 * self.cfg.io_timeout_s + 1.0)
        self.client.close()

    # -- the I/O thread's steps ---------------------------------------------------------------
    def _begin(self, t_ns: int, pitch_rad: float) -> None:
        c = self.cfg
        if not self._enabled:
            self._write(R.DRV_EN, 1, 2, 'DRV.EN')   # the lab's Pitch_enable before a move
            self._enabled = True
        pos = self._counts()
        target_counts = math.degrees(pitch_rad) * c.counts_per_deg - c.offset_counts
        acc = int(round(c.accel_rpmps * R.RPM_SCALE))
        self._write(R.MT_NUM, 1, 2, 'MT.NUM')
        self._write(R.MT_LOAD, 1, 2, 'MT.LOAD')
        self._write(R.MT_ACC, acc, 4, 'MT.ACC')
        self._write(R.MT_DEC, acc, 4, 'MT.DEC')
        self._write(R.MT_V, int(round(c.velocity_rpm * R.RPM_SCALE)), 2, 'MT.V')
        self._write(R.MT_P, int(round(target_counts - pos)), 4, 'MT.P')
        self._write(R.MT_CTRL, 1, 2, 'MT.CTRL')
        self._write(R.MT_SET, 1, 2, 'MT.SET')
        self._write(R.MT_MOVE, 1, 2, 'MT.MOVE')
        self._target, self._pending, self._move_ns = pitch_rad, None, int(t_ns)
        self._arrived_ns, self._stopped_off_ns, self._drift_reported = None, None, False
        with self._lock:
            self._settled = False

    def _poll(self, t_ns: int) -> str:
        c = self.cfg
        moving = bool(self._status() & R.STATUS_MOVING)
        self._pos = self._angle()
        limit = self._read(R.LIMIT_STATE, 2, True, 'limit switch state')
        self.hold = (f'pitch arm: AKD limit switch active (register {R.LIMIT_STATE} = {limit}): '
                     'check the arm before resetting') if limit else ''
        if limit:
            self._target, self._pending, self._settled = None, None, False
            return self.hold
        if self._target is None:
            if self._pending is not None:
                self._begin(t_ns, self._pending)
                return ''
            return self._standing(t_ns)
        off_deg = abs(math.degrees(self._pos - self._target))
        if not moving and off_deg <= c.tolerance_deg:
            self._target, self._arrived_ns = None, int(t_ns)
            if self._pending is not None:
                self._begin(t_ns, self._pending)
            return ''
        target = self._target
        if moving:
            self._stopped_off_ns = None
        elif self._stopped_off_ns is None:
            self._stopped_off_ns = int(t_ns)
        elif t_ns - self._stopped_off_ns > 0.5 * NS and t_ns - self._move_ns > NS:
            self._target, self._pending = None, None
            return (f'pitch arm: the AKD ended the move to {math.degrees(target):.2f} deg at '
                    f'{math.degrees(self._pos):.3f} deg, outside akd.tolerance_deg = '
                    f'{c.tolerance_deg} deg (a drive fault? check the drive display)')
        if t_ns - self._move_ns > c.timeout_s * NS:
            self._target, self._pending = None, None
            return (f'pitch arm: the move to {math.degrees(target):.2f} deg did not complete within '
                    f'akd.timeout_s = {c.timeout_s} s (at {math.degrees(self._pos):.3f} deg, '
                    f'moving bit {int(moving)}, tolerance {c.tolerance_deg} deg)')
        return ''

    def _standing(self, t_ns: int) -> str:
        """The arm stands: settle, disable (as the lab does), and supervise it."""
        c = self.cfg
        if self._arrived_ns is None:
            return ''
        if not self._settled:
            if t_ns < self._arrived_ns + self.settle_ns:
                return ''
            if c.disable_while_measuring and self._enabled:
                self._write(R.DRV_DIS, 1, 2, 'DRV.DIS')   # the lab's Pitch_disable
                self._enabled = False
            with self._lock:
                self._settled = self._request is None   # a newer command is not settled
            return ''
        fault = ''
        drift = abs(math.degrees(self._pos - self.setpoint))
        if drift > c.tolerance_deg and not self._drift_reported:
            self._drift_reported = True
            fault = (f'pitch arm: drifted to {math.degrees(self._pos):.3f} deg, {drift:.3f} deg '
                     f'from the target {math.degrees(self.setpoint):.2f} deg (beyond '
                     f'akd.tolerance_deg = {c.tolerance_deg} deg) while it should stand '
                     f'({"drive disabled for measuring" if not self._enabled else "holding"})')
        if self._enabled and not self._read(R.DRV_EN, 2, True, 'DRV.EN'):
            self._enabled = False
            fault = fault or ('pitch arm: the AKD disabled itself while holding (a drive fault? '
                              'check the drive display)')
        if fault:
            with self._lock:
                self._settled = False
        return fault
