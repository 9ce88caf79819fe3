"""Pitch arm on the lab's Kollmorgen AKD servo drive over Modbus TCP (``akd`` pitch backend).

At connect: wait until no motion task runs, enable the drive (DRV.EN = 1), read the position.
A move is motion task 1 relative to the measured position, written in the lab's order (MT.NUM,
MT.LOAD, ACC, DEC, V, P, MT.CTRL, MT.SET, MT.MOVE). It is complete when the drive's moving bit
is clear and the measured angle is within ``tolerance_deg`` of the target (the lab only waited
3 s). The angle is always the position register: angle = (POS + offset_counts) / counts_per_deg.
A limit switch, a refused write (a drive fault answers with a Modbus exception) and a move
that does not complete within ``timeout_s`` are faults.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from flap_motor.backends import akd_registers as R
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


class AkdPitchArm:
    """Body pitch on the AKD; ``update`` polls the drive and returns a fault text ('' if none)."""

    simulated = False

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
        self._pos = self._angle()
        self.setpoint = self._pos
        self._target: Optional[float] = None       # angle of the running move [rad]
        self._pending: Optional[float] = None
        self._move_ns = 0
        self._arrived_ns: Optional[int] = int(t_ns) - self.settle_ns
        self._next_poll_ns = 0
        self._stopped_off_ns: Optional[int] = None   # moving bit clear, outside tolerance since
        self.hold = ''                               # a condition that blocks /motor/reset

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

    # -- PitchArm -----------------------------------------------------------------------------
    def command(self, t_ns: int, pitch_rad: float) -> None:
        self.setpoint, self._arrived_ns = pitch_rad, None
        if self._target is not None or self._status() & R.STATUS_MOVING:
            self._pending = pitch_rad          # one motion task at a time: after this one
        else:
            self._begin(t_ns, pitch_rad)

    def _begin(self, t_ns: int, pitch_rad: float) -> None:
        c = self.cfg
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
        self._stopped_off_ns = None

    def update(self, t_ns: int) -> str:
        """Poll the drive (at most every poll_interval_s); return a new fault text or ''."""
        if t_ns < self._next_poll_ns:
            return ''
        self._next_poll_ns = int(t_ns + self.cfg.poll_interval_s * NS)
        try:
            return self._poll(t_ns)
        except AkdError as exc:
            return f'pitch arm: {exc}'

    def _poll(self, t_ns: int) -> str:
        c = self.cfg
        moving = bool(self._status() & R.STATUS_MOVING)
        self._pos = self._angle()
        limit = self._read(R.LIMIT_STATE, 2, True, 'limit switch state')
        self.hold = (f'pitch arm: AKD limit switch active (register {R.LIMIT_STATE} = {limit}): '
                     'check the arm before resetting') if limit else ''
        if limit:
            self._target, self._pending = None, None
            return self.hold
        if self._target is None:
            if self._pending is not None:
                self._begin(t_ns, self._pending)
            return ''
        off_deg = abs(math.degrees(self._pos - self._target))
        if not moving and off_deg <= c.tolerance_deg:
            self._target, self._arrived_ns = None, int(t_ns)
            if self._pending is not None:
                self._arrived_ns = None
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

    def position(self, t_ns: int) -> float:
        return self._pos

    def settled(self, t_ns: int) -> bool:
        return (self._target is None and self._pending is None and self._arrived_ns is not None
                and t_ns >= self._arrived_ns + self.settle_ns)

    def close(self) -> None:
        self.client.close()
