"""ABB Drives profile (ACS550-family drives over Modbus): registers, control words, status word.

Register numbers are Modbus protocol (0-based) addresses; ABB's manuals and the lab's MATLAB
number holding registers from 1 (4xxxx). Drive parameter GGII sits at protocol address GGII - 1.
"""
from __future__ import annotations

from dataclasses import dataclass

REG_CONTROL_WORD = 0
REG_REF1 = 1
REG_STATUS_WORD = 3
REG_ACTUALS = 101          # parameters 0102..0106: speed, output frequency, current, torque, power
N_ACTUALS = 5
REG_REF1_MAX = 1104        # parameter 1105 REF1 MAX
REG_ACCEL_TIME_1 = 2201    # parameter 2202 ACCELER TIME 1 [0.1 s]
REG_DECEL_TIME_1 = 2202    # parameter 2203 DECELER TIME 1 [0.1 s]
REG_COMM_FAULT_FUNC = 3017  # parameter 3018 COMM FAULT FUNC (1 = FAULT: trip, the fan coasts)
REG_COMM_FAULT_TIME = 3018  # parameter 3019 COMM FAULT TIME [0.1 s]
COMM_FAULT_FUNC_FAULT = 1
REF1_FULL_SCALE = 20000    # REF1 20000 = parameter 1105 REF1 MAX

# Control words (bit 10 REMOTE_CMD set: fieldbus control)
CW_RAMP_STOP = 0x047E      # OFF1: ramp to stop with the decel time -> READY TO SWITCH ON
CW_READY = 0x0406          # OFF1, operation inhibited (the lab's middle start step)
CW_RUN = 0x047F            # ON, operation enabled, ramp generator released -> OPERATING
CW_COAST_STOP = 0x047C     # OFF2 (coast); not used by the driver
CW_RESET_BIT = 0x0080      # rising edge resets a fault

MODBUS_EXCEPTIONS = {1: 'illegal function', 2: 'illegal data address (no such register, or read-only)',
                     3: 'illegal data value (out of range)', 4: 'device failure', 6: 'device busy'}


@dataclass(frozen=True)
class StatusWord:
    """The drive's status word, bit by bit (ABB Drives profile)."""

    raw: int

    def bit(self, n: int) -> bool:
        return bool(self.raw >> n & 1)

    ready_on = property(lambda s: s.bit(0))            # READY TO SWITCH ON
    ready_run = property(lambda s: s.bit(1))           # READY TO OPERATE (0: OFF1 active)
    ready_ref = property(lambda s: s.bit(2))           # OPERATION ENABLED: the fan is driven
    tripped = property(lambda s: s.bit(3))             # FAULT
    off2_active = property(lambda s: not s.bit(4))
    off3_active = property(lambda s: not s.bit(5))
    switch_on_inhibited = property(lambda s: s.bit(6))
    alarm = property(lambda s: s.bit(7))
    at_setpoint = property(lambda s: s.bit(8))         # OPERATING and actual = reference
    remote = property(lambda s: s.bit(9))              # 0: LOCAL (panel) control

    @property
    def state(self) -> str:
        if self.tripped:
            return 'FAULT'
        if self.off2_active:
            return 'OFF2 ACTIVE'
        if self.off3_active:
            return 'OFF3 ACTIVE'
        if self.switch_on_inhibited:
            return 'SWITCH-ON INHIBITED'
        if self.ready_ref:
            return 'OPERATING' if self.at_setpoint else 'OPERATION ENABLED'
        if self.ready_run:
            return 'READY TO OPERATE'
        if self.ready_on:
            return 'READY TO SWITCH ON'
        return 'NOT READY TO SWITCH ON'

    def describe(self) -> str:
        flags = [n for n, on in (('alarm', self.alarm), ('LOCAL control', not self.remote)) if on]
        return f'0x{self.raw:04X} {self.state}' + (f' ({", ".join(flags)})' if flags else '')


@dataclass(frozen=True)
class Actuals:
    """Parameters 0102..0106 (units per the ACS550 manual: confirm on the rig)."""

    speed_rpm: float
    output_frequency_hz: float
    current_a: float
    torque_pct: float
    power_kw: float

    @classmethod
    def from_registers(cls, regs: list[int]) -> 'Actuals':
        s = [r - 0x10000 if r & 0x8000 else r for r in regs]   # signed 16-bit
        return cls(float(s[0]), s[1] / 10.0, s[2] / 10.0, s[3] / 10.0, s[4] / 10.0)
