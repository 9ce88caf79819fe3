"""Tunnel fan on an ABB drive (ABB Drives profile over Modbus TCP, pymodbus client).

What the driver does, following the lab's VFD_*.m and the ABB Drives profile:
- connect: accel/decel time 1 written (and read back), REF1 MAX read, status word read; a fan
  found running (e.g. a previous tunnel_node died) is ramp-stopped at once.
- ``set_rpm(r > 0)``: REF1 = round(r x ref1_per_rpm) written; if the drive is not driving the
  fan, the start sequence 0x047E -> 0x0406 -> 0x047F runs, step by step on ``poll`` (``step_s``
  apart, each step checked against the status word, so the node never blocks on it).
- ``set_rpm(0)`` / ``stop``: ramp stop, control word 0x047E (the drive ramps with its decel time).
- ``poll``: status word and actual values; a tripped drive, LOCAL control, a start that does
  not reach OPERATION ENABLED within ``start_timeout_s`` or a drive that stops driving by
  itself is reported in ``AbbStatus.fault``. Any Modbus error raises ``FanError``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

from flap_motor.backends.abb_profile import (CW_RAMP_STOP, CW_READY, CW_RESET_BIT, CW_RUN,
                                             MODBUS_EXCEPTIONS, N_ACTUALS, REF1_FULL_SCALE,
                                             COMM_FAULT_FUNC_FAULT, REG_ACCEL_TIME_1,
                                             REG_ACTUALS, REG_COMM_FAULT_FUNC,
                                             REG_COMM_FAULT_TIME, REG_CONTROL_WORD,
                                             REG_DECEL_TIME_1, REG_REF1, REG_REF1_MAX,
                                             REG_STATUS_WORD, Actuals, StatusWord)

from flap_common.timeutil import NS


class FanError(RuntimeError):
    """The drive could not be reached or refused a request; the message names what."""


class FanRefused(FanError):
    """A command refused before anything was sent (limits, not connected)."""


class DriveRefused(FanError):
    """The drive answered a request with a Modbus exception (the link itself works)."""


COMM_FAULT_DEFAULT_S = 3.0
NO_SUPERVISION_RISK = ('if tunnel_node or its host dies, the fan runs on at its last speed '
                       'until someone stops it at the drive')


@dataclass(frozen=True)
class AbbConfig:
    host: str = '192.168.1.1'
    port: int = 502
    unit_id: int = 1
    ref1_per_rpm: float = 16.8
    accel_time_s: float = 20.0
    decel_time_s: float = 20.0
    max_rpm: float = 500.0
    timeout_s: float = 0.5
    step_s: float = 0.3
    start_timeout_s: float = 5.0
    comm_fault_time_s: float = COMM_FAULT_DEFAULT_S   # > 0: the drive trips when the fieldbus
                                                      # is silent this long; 0 leaves the drive's

    def __post_init__(self) -> None:
        if not (self.ref1_per_rpm > 0 and math.isfinite(self.ref1_per_rpm)):
            raise ValueError(f'abb.ref1_per_rpm must be > 0, got {self.ref1_per_rpm!r}')
        if self.max_rpm * self.ref1_per_rpm > REF1_FULL_SCALE:
            raise ValueError(f'abb.max_rpm = {self.max_rpm:g} rpm needs REF1 = '
                             f'{self.max_rpm * self.ref1_per_rpm:.0f} > {REF1_FULL_SCALE} (REF1 MAX) '
                             f'with abb.ref1_per_rpm = {self.ref1_per_rpm:g}; lower abb.max_rpm')
        if not (0.0 <= self.comm_fault_time_s <= 60.0):
            raise ValueError(f'abb.comm_fault_time_s must be 0..60 s (0 = leave the drive\'s '
                             f'setting), got {self.comm_fault_time_s!r}')
        for name in ('accel_time_s', 'decel_time_s'):
            v = getattr(self, name)
            if not (0.0 <= v <= 1800.0):
                raise ValueError(f'abb.{name} must be 0..1800 s (drive parameter range), got {v!r}')


@dataclass(frozen=True)
class AbbStatus:
    status: StatusWord
    actuals: Actuals
    commanded_rpm: float
    phase: str                       # stopped | starting | running | stopping
    fault: str = ''
    logs: list = field(default_factory=list)

    @property
    def driving(self) -> bool:
        return self.status.ready_ref and not self.status.tripped

    @property
    def at_reference(self) -> bool:
        return self.phase == 'running' and self.status.at_setpoint and self.driving


def _default_client(cfg: AbbConfig):
    from pymodbus.client import ModbusTcpClient
    return ModbusTcpClient(cfg.host, port=cfg.port, timeout=cfg.timeout_s, retries=0,
                           reconnect_delay=0, reconnect_delay_max=0)


class AbbFan:
    """One ABB drive; all times are int nanoseconds from the caller's clock."""

    def __init__(self, cfg: AbbConfig, client_factory: Optional[Callable] = None) -> None:
        self.cfg = cfg
        self._factory = client_factory or _default_client
        self._client = None
        self.commanded_rpm = 0.0
        self.phase = 'stopped'
        self._step, self._step_ns, self._start_ns = 0, 0, 0
        self.ref1_max: Optional[int] = None
        self.comm_supervision = 'not connected'   # what the drive does on a silent fieldbus
        self.comm_supervised = False
        self._logs: list[tuple[str, str]] = []

    @property
    def where(self) -> str:
        return f'ABB drive {self.cfg.host}:{self.cfg.port} unit {self.cfg.unit_id}'

    # -- Modbus -------------------------------------------------------------------------------
    def _call(self, what: str, fn, *args, **kw):
        if self._client is None:
            raise FanError(f'{self.where}: not connected ({what})')
        try:
            resp = fn(*args, device_id=self.cfg.unit_id, **kw)
        except Exception as exc:   # pymodbus raises ModbusException/ConnectionException/IOError
            self.close()
            raise FanError(f'{self.where}: {what} failed: {exc} (cable, drive power, or the '
                           'fieldbus adapter?)') from exc
        if resp.isError():
            code = getattr(resp, 'exception_code', None)
            raise DriveRefused(f'{self.where}: {what} refused by the drive: Modbus exception {code} '
                           f'({MODBUS_EXCEPTIONS.get(code, "unknown")})')
        return resp

    def _read(self, reg: int, count: int = 1) -> list[int]:
        what = f'read register {reg} (+{count})'
        resp = self._call(what, lambda *a, **k: self._client.read_holding_registers(*a, **k),
                          reg, count=count)
        regs = list(getattr(resp, 'registers', None) or [])
        if len(regs) != count:      # a short (or long) reply is a device fault, not a crash
            raise FanError(f'{self.where}: {what}: the drive answered {len(regs)} register(s) '
                           f'instead of {count}: a broken reply (cable, fieldbus adapter?)')
        return regs

    def _write(self, reg: int, value: int) -> None:
        what = f'write {value} (0x{value:04X}) to register {reg}'
        self._call(what, lambda *a, **k: self._client.write_register(*a, **k), reg, int(value))

    # -- lifecycle ----------------------------------------------------------------------------
    def connect(self, t_ns: int) -> list[tuple[str, str]]:
        """Open the connection and configure the drive (raises FanError)."""
        self.close()
        self._client = self._factory(self.cfg)
        try:
            ok = self._client.connect()
        except Exception as exc:
            ok = False
            err = exc
        else:
            err = None
        if not ok:
            self._client = None
            raise FanError(f'{self.where}: cannot connect ({err or "no answer"}): is the drive '
                           'powered and on the network, host/port right?')
        logs: list[tuple[str, str]] = []
        for reg, secs, name in ((REG_ACCEL_TIME_1, self.cfg.accel_time_s, 'accel'),
                                (REG_DECEL_TIME_1, self.cfg.decel_time_s, 'decel')):
            value = int(round(secs * 10))
            self._write(reg, value)
            back = self._read(reg)[0]
            if back != value:
                raise FanError(f'{self.where}: {name} time written {value} (0.1 s) but reads back {back}')
        logs += self._supervise_comm()
        self.ref1_max = self._read(REG_REF1_MAX)[0]
        implied = REF1_FULL_SCALE / self.cfg.ref1_per_rpm
        if abs(self.ref1_max - implied) > 0.02 * implied:
            logs.append(('warn', f'{self.where}: parameter 1105 REF1 MAX = {self.ref1_max}, but '
                                 f'abb.ref1_per_rpm = {self.cfg.ref1_per_rpm:g} implies {implied:.0f} rpm: '
                                 'the fan will not run at the rpm commanded; set abb.ref1_per_rpm '
                                 f'= 20000 / REF1 MAX (confirm the unit of 1105 on the drive)'))
        sw = StatusWord(self._read(REG_STATUS_WORD)[0])
        if not sw.remote:
            logs.append(('warn', f'{self.where}: drive is in LOCAL control ({sw.describe()}): '
                                 'switch it to REMOTE on the panel, or it ignores the fan commands'))
        # Ramp stop first, always: the fan is ours to start, and the control word with
        # REMOTE_CMD set is what makes the drive take REF1 from the fieldbus.
        self._write(REG_CONTROL_WORD, CW_RAMP_STOP)
        if sw.ready_ref and not sw.tripped:
            logs.append(('warn', f'{self.where}: found the fan running at connect ({sw.describe()}): '
                                 'ramp stop sent (a new set_wind_speed starts it again)'))
        self._write(REG_REF1, 0)
        self.commanded_rpm, self.phase = 0.0, 'stopped'
        logs.append(('info', f'{self.where}: connected; accel {self.cfg.accel_time_s:g} s, decel '
                             f'{self.cfg.decel_time_s:g} s, REF1 MAX {self.ref1_max}, '
                             f'{self.comm_supervision}, {sw.describe()}'))
        return logs

    def _supervise_comm(self) -> list[tuple[str, str]]:
        """The drive's own watchdog (3018 COMM FAULT FUNC = 1 FAULT, 3019 COMM FAULT TIME): if
        this node dies (kill -9, a host crash, a cable) the drive trips once the fieldbus is
        silent that long and the fan coasts down. Written, read back and reported; a drive
        that refuses them runs on, and the log says so."""
        secs = self.cfg.comm_fault_time_s
        self.comm_supervised = False
        if secs <= 0:
            self.comm_supervision = ('comm-loss supervision left as set on the drive '
                                     '(abb.comm_fault_time_s = 0)')
            return [('warn', f'{self.where}: abb.comm_fault_time_s = 0: parameters 3018/3019 '
                             f'not written; unless the drive has them set, {NO_SUPERVISION_RISK}')]
        want = (COMM_FAULT_FUNC_FAULT, int(round(secs * 10)))
        try:
            self._write(REG_COMM_FAULT_FUNC, want[0])
            self._write(REG_COMM_FAULT_TIME, want[1])
            back = tuple(self._read(REG_COMM_FAULT_FUNC, 2))
        except DriveRefused as exc:
            self.comm_supervision = 'NO comm-loss supervision (the drive refused 3018/3019)'
            return [('warn', f'{exc}: parameters 3018 COMM FAULT FUNC / 3019 COMM FAULT TIME '
                             f'could not be set: {NO_SUPERVISION_RISK}. Set them on the drive '
                             'panel (3018 = FAULT, 3019 = a few seconds), or check the model')]
        if back != want:
            self.comm_supervision = (f'NO comm-loss supervision (3018/3019 read back {back}, '
                                     f'written {want})')
            return [('warn', f'{self.where}: parameters 3018/3019 written {want} but read back '
                             f'{back}: {NO_SUPERVISION_RISK}')]
        self.comm_supervised = True
        self.comm_supervision = (f'comm-loss trip after {secs:g} s (3018 = {back[0]}, '
                                 f'3019 = {back[1]} x 0.1 s, read back)')
        return []

    def close(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            try:
                client.close()
            except Exception:
                pass

    @property
    def connected(self) -> bool:
        return self._client is not None

    # -- commands -----------------------------------------------------------------------------
    def ref1_for(self, rpm: float) -> int:
        if not (math.isfinite(rpm) and 0.0 <= rpm <= self.cfg.max_rpm):
            raise FanRefused(f'fan speed {rpm:.1f} rpm refused: outside 0..abb.max_rpm = '
                           f'{self.cfg.max_rpm:g} rpm')
        return int(round(rpm * self.cfg.ref1_per_rpm))

    def set_rpm(self, t_ns: int, rpm: float) -> str:
        ref1 = self.ref1_for(rpm)
        if rpm == 0.0:
            return self.stop(t_ns)
        starting = self.phase in ('stopped', 'stopping')
        if starting:
            self._write(REG_CONTROL_WORD, CW_RAMP_STOP)      # start step 1 (the lab's 1150)
        self._write(REG_REF1, ref1)
        self.commanded_rpm = float(rpm)
        if starting:
            self.phase, self._step, self._step_ns, self._start_ns = 'starting', 1, int(t_ns), int(t_ns)
            return f'starting the fan: REF1 {ref1} for {rpm:.1f} rpm'
        return f'fan to {rpm:.1f} rpm (REF1 {ref1})'

    def stop(self, t_ns: int) -> str:
        """Ramp stop (0x047E) and REF1 0."""
        self._write(REG_CONTROL_WORD, CW_RAMP_STOP)
        self.commanded_rpm = 0.0
        self.phase = 'stopping' if self.phase != 'stopped' else 'stopped'
        try:
            self._write(REG_REF1, 0)
        except FanError:
            pass   # the stop itself went through
        return f'ramp stop (control word 0x{CW_RAMP_STOP:04X}), decel {self.cfg.decel_time_s:g} s'

    def reset_fault(self, t_ns: int) -> StatusWord:
        """Reset pulse (bit 7 rising edge) with OFF1 kept, then read the status word."""
        self._write(REG_CONTROL_WORD, CW_RAMP_STOP)
        self._write(REG_CONTROL_WORD, CW_RAMP_STOP | CW_RESET_BIT)
        self._write(REG_CONTROL_WORD, CW_RAMP_STOP)
        self.phase, self.commanded_rpm = 'stopped', 0.0
        return StatusWord(self._read(REG_STATUS_WORD)[0])

    # -- periodic -----------------------------------------------------------------------------
    def poll(self, t_ns: int) -> AbbStatus:
        sw = StatusWord(self._read(REG_STATUS_WORD)[0])
        act = Actuals.from_registers(self._read(REG_ACTUALS, N_ACTUALS))
        fault = ''
        if sw.tripped:
            fault = f'{self.where} tripped: status word {sw.describe()} (read the fault code on the panel)'
        elif self.phase == 'starting':
            fault = self._advance_start(int(t_ns), sw)
        elif self.phase == 'running' and not sw.ready_ref:
            fault = (f'{self.where} stopped driving the fan by itself: status word {sw.describe()} '
                     '(panel stop, run-enable input, OFF2/OFF3 or LOCAL control)')
        elif self.phase == 'stopping' and not sw.ready_ref and abs(act.speed_rpm) < 1.0:
            self.phase = 'stopped'
        if self.phase in ('starting', 'running') and not sw.remote:
            fault = fault or f'{self.where} is in LOCAL control ({sw.describe()}): it ignores the fieldbus'
        logs, self._logs = self._logs, []
        return AbbStatus(sw, act, self.commanded_rpm, self.phase, fault, logs)

    def _advance_start(self, t_ns: int, sw: StatusWord) -> str:
        if t_ns - self._start_ns > self.cfg.start_timeout_s * NS:
            return (f'{self.where} did not start within {self.cfg.start_timeout_s:g} s: status word '
                    f'{sw.describe()} at start step {self._step} (run enable, LOCAL control?)')
        if t_ns - self._step_ns < self.cfg.step_s * NS:
            return ''
        if self._step == 1 and sw.ready_on and not sw.switch_on_inhibited:
            self._write(REG_CONTROL_WORD, CW_READY)            # step 2 (the lab's 1030)
            self._step, self._step_ns = 2, t_ns
        elif self._step == 2:
            self._write(REG_CONTROL_WORD, CW_RUN)              # step 3 (the lab's 1151)
            self._step, self._step_ns = 3, t_ns
        elif self._step == 3 and sw.ready_ref:
            self.phase = 'running'
            self._logs.append(('info', f'{self.where}: running ({sw.describe()})'))
        return ''
