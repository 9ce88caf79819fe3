"""ATI Net F/T protocols: RDT (raw data transfer, UDP) and READCALINFO (TCP): packing, parsing.

Request (8 bytes, big-endian): uint16 header 0x1234, uint16 command, uint32 sample count
(0 = stream until stopped). Response records (36 bytes, big-endian): uint32 rdt_sequence,
uint32 ft_sequence, uint32 status, int32 Fx Fy Fz Tx Ty Tz in counts. Forces are
counts / counts_per_force, torques counts / counts_per_torque (both set on the Net F/T,
read from its configuration page; ATI's typical values 1,000,000 counts per N / per N m).
"""
from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Optional

import numpy as np

RDT_PORT = 49152
HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_RESET_THRESHOLD_LATCH = 0x0041
CMD_SET_SOFTWARE_BIAS = 0x0042
INFINITE = 0
REQUEST = struct.Struct('>HHI')
RECORD_SIZE = 36
RECORD_DTYPE = np.dtype([('rdt_sequence', '>u4'), ('ft_sequence', '>u4'), ('status', '>u4'),
                         ('counts', '>i4', (6,))])
MAX_RATE_HZ = 7000.0


def request(command: int, sample_count: int = INFINITE) -> bytes:
    return REQUEST.pack(HEADER, command, sample_count)


def parse_records(payload: bytes) -> np.ndarray:
    """Structured array of the records in one UDP datagram (a multiple of 36 bytes)."""
    if len(payload) == 0 or len(payload) % RECORD_SIZE:
        raise ValueError(f'RDT datagram of {len(payload)} bytes is not a multiple of {RECORD_SIZE}')
    return np.frombuffer(payload, dtype=RECORD_DTYPE)


def counts_to_si(counts: np.ndarray, counts_per_force: float, counts_per_torque: float) -> np.ndarray:
    """(n, 6) counts -> (n, 6) N and N m."""
    scale = np.array([counts_per_force] * 3 + [counts_per_torque] * 3, dtype=np.float64)
    return counts.astype(np.float64) / scale


def sequence_gap(previous: int, current: int) -> int:
    """Records missing between two rdt_sequence values (uint32 wrap-around aware)."""
    return ((current - previous) & 0xFFFFFFFF) - 1


def sequence_step(previous: int, current: int) -> int:
    """How ``current`` follows ``previous``: 1 = next, k > 1 = k - 1 records lost, and
    0 = a duplicate or reordered (older) record: difference 0 or >= 2^31 modulo 2^32."""
    d = (current - previous) & 0xFFFFFFFF
    return 0 if d == 0 or d >= 0x80000000 else d


# ---- TCP 49151: READCALINFO -----------------------------------------------------------
CALINFO_PORT = 49151
CMD_READCALINFO = 1
CALINFO_REQUEST = bytes([CMD_READCALINFO]) + bytes(19)        # command byte + 19 reserved
CALINFO_REPLY = struct.Struct('>HBBII6H')                    # 24 bytes
FORCE_UNITS = {1: 'lbf', 2: 'N', 3: 'klbf', 4: 'kN', 5: 'kgf', 6: 'gf'}
TORQUE_UNITS = {1: 'lbf-in', 2: 'lbf-ft', 3: 'N-m', 4: 'N-mm', 5: 'kgf-cm', 6: 'kN-m'}
SI_FORCE, SI_TORQUE = 2, 3


@dataclass(frozen=True)
class CalInfo:
    """What READCALINFO returns."""

    force_units: int
    torque_units: int
    counts_per_force: int
    counts_per_torque: int
    scale_factors: tuple[int, ...]

    @property
    def units(self) -> str:
        return (f'{FORCE_UNITS.get(self.force_units, f"code {self.force_units}")} / '
                f'{TORQUE_UNITS.get(self.torque_units, f"code {self.torque_units}")}')

    @property
    def is_si(self) -> bool:
        return self.force_units == SI_FORCE and self.torque_units == SI_TORQUE


def parse_calinfo(reply: bytes) -> CalInfo:
    if len(reply) != CALINFO_REPLY.size:
        raise ValueError(f'READCALINFO reply of {len(reply)} bytes, expected {CALINFO_REPLY.size}')
    header, fu, tu, cpf, cpt, *scale = CALINFO_REPLY.unpack(reply)
    if header != HEADER:
        raise ValueError(f'READCALINFO reply header 0x{header:04x}, expected 0x{HEADER:04x}')
    return CalInfo(fu, tu, cpf, cpt, tuple(scale))


def pack_calinfo(info: CalInfo) -> bytes:
    return CALINFO_REPLY.pack(HEADER, info.force_units, info.torque_units, info.counts_per_force,
                              info.counts_per_torque, *info.scale_factors)


# ---- HTTP: netftapi2.xml ------------------------------------------------------------------
def parse_netftapi2(xml_text: str) -> dict[str, Optional[str]]:
    """The fields of ``netftapi2.xml`` the backend reads (cfgcpf, cfgcpt, scfgfu, scfgtu,
    comrdtrate); missing ones are None. A page that is not XML raises ValueError."""
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:     # a SyntaxError: it would pass every device-fault handler
        raise ValueError(f'netftapi2.xml is not valid XML ({exc}): a different device at that '
                         'address, or a firmware answering an error page?') from None
    return {k: (root.findtext(k).strip() if root.findtext(k) is not None else None)
            for k in ('cfgcpf', 'cfgcpt', 'scfgfu', 'scfgtu', 'comrdtrate')}
