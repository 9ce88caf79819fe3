"""An ATI Net F/T RDT emulator on 127.0.0.1, written from ATI's protocol description.

Listens on UDP; on a start request (0x1234, command 2, count) it streams 36-byte records
(big-endian uint32 rdt_sequence from 1, uint32 ft_sequence, uint32 status, 6 int32 counts),
one per datagram. ``drop`` lists rdt_sequence values it will not send (a lost packet).
"""
from __future__ import annotations

import socket
import struct
import threading
import time


def counts_for(seq: int) -> tuple[int, ...]:
    """Deterministic counts of record ``seq``: Fx = 1000 seq, Fy = -seq, Fz = 2e6, T = ..."""
    return (1000 * seq, -seq, 2_000_000, 7 * seq, -500_000, 3)


class RdtEmulator:
    def __init__(self, n_records: int = 3000, rate_hz: float = 7000.0, drop=(), stop_after=None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.port = self.sock.getsockname()[1]
        self.n_records, self.rate_hz = n_records, rate_hz
        self.drop = set(drop)
        self.requests: list[tuple[int, int, int]] = []
        self.streams_started = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=3)
        self.sock.close()

    def _serve(self) -> None:
        self.sock.settimeout(0.05)
        while not self._stop.is_set():
            try:
                data, peer = self.sock.recvfrom(64)
            except socket.timeout:
                continue
            except OSError:
                return
            header, command, count = struct.unpack('>HHI', data[:8])
            self.requests.append((header, command, count))
            if header != 0x1234 or command != 2:
                continue
            self.streams_started += 1
            self._stream(peer, count or self.n_records)

    def _stream(self, peer, count: int) -> None:
        t0 = time.monotonic()
        for seq in range(1, count + 1):
            if self._stop.is_set():
                return
            if seq not in self.drop:
                rec = struct.pack('>III6i', seq, 4 * seq, 0, *counts_for(seq))
                self.sock.sendto(rec, peer)
            if seq % 50 == 0:        # pace in bursts of 50 at the nominal rate
                lag = t0 + seq / self.rate_hz - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
