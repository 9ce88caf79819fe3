"""Kollmorgen AKD Modbus TCP register map as the lab's MPS code uses it (LAB-RIG.md section 2).

Protocol (0-based) holding-register addresses; the lab's MATLAB wrote address + 1. A 32-bit
value takes two registers, a 64-bit value four, most significant word first.
"""
from __future__ import annotations

import struct

DRV_DIS = 236         # int32: write 1 to disable (the lab's Pitch_disable.m)
DRV_EN = 254          # int32: write 1 to enable; reads 1 while the drive is enabled
DRV_STATUS = 268      # uint32: bit 0 = a motion task is moving
OFFSET = 290          # uint64
MT_ACC = 526          # int64: rpm/s x RPM_SCALE
MT_CTRL = 532         # int32: 1 = relative move
MT_DEC = 536          # int64: rpm/s x RPM_SCALE
MT_LOAD = 542         # int32: 1
MT_MOVE = 544         # int32: 1 = start the motion task
MT_NUM = 548          # int32: motion task number
MT_P = 550            # int64: target [position counts]
MT_SET = 554          # int32: 1 = store the task
MT_V = 566            # int32: rpm x RPM_SCALE
POSITION = 588        # int64: position feedback [counts]
LIMIT_STATE = 618     # int32: limit switch state (0 = none active; confirm on the rig)
LIMIT_MODE = 620      # int32

STATUS_MOVING = 1 << 0
RPM_SCALE = 17476.3   # register units per rpm (and per rpm/s for ACC/DEC), the lab's factor

_FMT = {('i', 2): '>i', ('u', 2): '>I', ('i', 4): '>q', ('u', 4): '>Q'}


def to_registers(value: int, words: int, signed: bool = True) -> list[int]:
    """``value`` as ``words`` 16-bit registers, most significant first."""
    raw = struct.pack(_FMT[('i' if signed else 'u', words)], int(value))
    return [int.from_bytes(raw[i:i + 2], 'big') for i in range(0, len(raw), 2)]


def from_registers(regs: list[int], signed: bool = True) -> int:
    """Registers (most significant first) as one integer."""
    raw = b''.join(int(r).to_bytes(2, 'big') for r in regs)
    return struct.unpack(_FMT[('i' if signed else 'u', len(regs))], raw)[0]
