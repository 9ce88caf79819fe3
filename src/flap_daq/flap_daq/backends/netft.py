"""ATI Net F/T over UDP RDT: streaming, sequence-gap loss counting, reconnect.

Sample index = records since start, counted from the box's ``rdt_sequence`` (so a lost
datagram advances the index and is counted as dropped). RDT carries no time stamps: sample k
is stamped t0 + k / fs with t0 the host clock when the first record arrived.
"""
from __future__ import annotations

import socket
import time
from typing import Callable, Optional

import numpy as np

from flap_daq import rdt
from flap_daq.backend import Backend, BackendFault, Block

NS = 1_000_000_000


class NetFTBackend(Backend):
    name = 'netft'

    def __init__(self, host: str, port: int = rdt.RDT_PORT, sample_rate_hz: float = 7000.0,
                 counts_per_force: float = 1e6, counts_per_torque: float = 1e6,
                 rated_max: Optional[np.ndarray] = None, serial: str = '',
                 block_rate_hz: float = 10.0, stale_s: float = 1.0,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        if sample_rate_hz > rdt.MAX_RATE_HZ:
            raise ValueError(f'Net F/T RDT streams at most {rdt.MAX_RATE_HZ:.0f} Hz; '
                             f'set sample_rate_hz <= {rdt.MAX_RATE_HZ:.0f} (got {sample_rate_hz})')
        if counts_per_force <= 0 or counts_per_torque <= 0:
            raise ValueError('counts_per_force and counts_per_torque must be positive')
        super().__init__(sample_rate_hz,
                         rated_max if rated_max is not None else np.full(6, np.inf), serial)
        self.address = (host, int(port))
        self.cpf, self.cpt = float(counts_per_force), float(counts_per_torque)
        self.block_n = max(1, int(round(sample_rate_hz / block_rate_hz)))
        self.stale_s = stale_s
        self.clock_ns = clock_ns
        self.sock: Optional[socket.socket] = None
        self._last_seq: Optional[int] = None
        self._next_index = 0
        self.t0_ns: Optional[int] = None
        self._last_rx = 0.0
        self.status_errors = 0
        self._pending: Optional[tuple[int, np.ndarray]] = None
        self._reanchor = False

    def _open(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.connect(self.address)
        self.sock.send(rdt.request(rdt.CMD_START_REALTIME, rdt.INFINITE))
        self._last_rx = time.monotonic()

    def start(self) -> None:
        self._open()
        self.health.good(f'requested RDT stream from {self.address[0]}:{self.address[1]}')

    def stop(self) -> None:
        if self.sock is not None:
            try:
                self.sock.send(rdt.request(rdt.CMD_STOP, 0))
            except OSError:
                pass
            self.sock.close()
            self.sock = None

    def reconnect(self) -> None:
        """Close and re-request the stream (the box may have rebooted or the link dropped)."""
        self.stop()
        self._open()
        self._last_seq = None       # a new stream restarts rdt_sequence at 1
        self._reanchor = True       # place its first record on the host clock
        with self.health.lock:
            self.health.reconnects += 1

    def restart(self) -> None:
        self.reconnect()

    def read_block(self, timeout_s: float) -> Optional[Block]:
        """Up to one block of contiguous records; a gap ends the block (next call continues)."""
        assert self.sock is not None, 'start() first'
        deadline = time.monotonic() + timeout_s
        chunks: list[np.ndarray] = []
        first_index = None
        got = 0
        if self._pending is not None:          # records that arrived after a gap last time
            gap, recs = self._pending
            self._pending = None
            self._next_index += gap
            with self.health.lock:
                self.health.samples_dropped += gap
            first_index = self._next_index
            chunks.append(rdt.counts_to_si(recs['counts'], self.cpf, self.cpt))
            got = len(recs)
            self._next_index += got
        while got < self.block_n:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            self.sock.settimeout(remaining)
            try:
                payload = self.sock.recv(65536)
            except socket.timeout:
                break
            except OSError as exc:            # e.g. ICMP port unreachable on loopback
                self.health.fault(f'Net F/T {self.address[0]}: {exc}; reconnecting')
                self._try_reconnect()
                break
            try:
                recs = rdt.parse_records(payload)
            except ValueError as exc:
                self.health.fault(f'Net F/T: {exc}')
                continue
            self._last_rx = time.monotonic()
            if self.t0_ns is None:
                self.t0_ns = int(self.clock_ns())
            elif self._reanchor:
                # after a reconnect the box sampled on while we were not listening: those
                # samples are lost; index the new stream by elapsed host time
                self._reanchor = False
                index = int(round((self.clock_ns() - self.t0_ns) * self.sample_rate_hz / NS))
                if got:
                    self._pending = (max(0, index - self._next_index), recs)
                    self._last_seq = int(recs['rdt_sequence'][-1])
                    break
                if index > self._next_index:
                    with self.health.lock:
                        self.health.samples_dropped += index - self._next_index
                    self._next_index = index
            if np.any(recs['status'] != 0):
                self.status_errors += int(np.count_nonzero(recs['status']))
            gap = 0
            if self._last_seq is not None:
                gap = rdt.sequence_gap(self._last_seq, int(recs['rdt_sequence'][0]))
                if gap < 0 or gap > 1_000_000:   # stream restarted: not a loss
                    gap = 0
            self._last_seq = int(recs['rdt_sequence'][-1])
            if gap and got:
                # close this block before the gap; keep the new records for the next call
                self._pending = (gap, recs)
                break
            if gap:
                self._next_index += gap
                with self.health.lock:
                    self.health.samples_dropped += gap
            if first_index is None:
                first_index = self._next_index
            chunks.append(rdt.counts_to_si(recs['counts'], self.cpf, self.cpt))
            got += len(recs)
            self._next_index += len(recs)
        if not chunks:
            if time.monotonic() - self._last_rx > self.stale_s:
                self.health.fault(f'Net F/T {self.address[0]}: no data for {self.stale_s} s; '
                                  'reconnecting')
                self._try_reconnect()
            return None
        self.health.good('streaming')
        data = np.concatenate(chunks)
        with self.health.lock:
            self.health.samples_read += data.shape[0]
        return Block(first_index, self._time_of(first_index), self.sample_rate_hz, data)

    def _time_of(self, index: int) -> int:
        return int(self.t0_ns + round(index * NS / self.sample_rate_hz))

    def _try_reconnect(self) -> None:
        try:
            self.reconnect()
        except OSError as exc:
            self.health.fault(f'Net F/T {self.address[0]}: reconnect failed: {exc}')
            raise BackendFault(self.health.message) from exc
