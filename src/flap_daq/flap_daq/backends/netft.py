"""ATI Net F/T over UDP RDT: configuration from the box, sequence accounting, sensor status.

At start, what is not given as a parameter is read from the box: counts per force / torque
and units by TCP 49151 READCALINFO, the RDT output rate from ``netftapi2.xml`` (comrdtrate).
Units other than N and N-m are refused (this backend does not convert counts in other units).

Sample index = records since start, counted from the box's ``rdt_sequence``: a gap is counted
as lost samples (``samples_dropped``) and advances the index; a duplicate or reordered record
(difference 0, or >= 2^31 modulo 2^32) is dropped and counted (``samples_duplicate``); only a
real restart (our reconnect) resets the sequence. A non-zero status word is a sensor fault:
counted, latched in ``health.last_status``, and health is not ok for ``status_hold_s``.
RDT carries no time stamps: the box's ``rdt_sequence`` is its own sample clock (records at
``comrdtrate``), so the sample index is mapped onto the host timeline by the clock model from
when the datagrams arrive (``flap_daq.clock_model``). The model's fitted drift is the box's real
rate against comrdtrate: beyond ``rate_tolerance`` (1 %) the box is not streaming at the rate it
reports (or was configured for) and the stream is a fault naming both rates. ``ft_sequence`` (the
box's internal sample counter) advances ``ft_per_record`` per record: its internal rate over the
RDT rate, reported for diagnosis.

The rate: ``netftapi2.xml``'s comrdtrate is always read when the box answers HTTP; a rate given
(``sample_rate_hz``) that differs from it is refused naming the box's value. Without HTTP the
given rate is used.
"""
from __future__ import annotations

import socket
import time
import urllib.request
from typing import Callable, Optional

import numpy as np

from flap_daq import rdt
from flap_daq.backend import Backend, BackendFault, Block



def read_calinfo(host: str, port: int = rdt.CALINFO_PORT, timeout_s: float = 3.0) -> rdt.CalInfo:
    """READCALINFO over TCP: counts per force / torque and units."""
    with socket.create_connection((host, port), timeout=timeout_s) as s:
        s.sendall(rdt.CALINFO_REQUEST)
        reply = b''
        while len(reply) < rdt.CALINFO_REPLY.size:
            chunk = s.recv(rdt.CALINFO_REPLY.size - len(reply))
            if not chunk:
                break
            reply += chunk
    return rdt.parse_calinfo(reply)


def read_rdt_rate(host: str, port: int = 80, timeout_s: float = 3.0) -> float:
    """The RDT output rate [Hz] from the box's ``netftapi2.xml`` (comrdtrate)."""
    with urllib.request.urlopen(f'http://{host}:{port}/netftapi2.xml', timeout=timeout_s) as r:
        fields = rdt.parse_netftapi2(r.read().decode('utf-8', 'replace'))
    if not fields['comrdtrate']:
        raise ValueError('netftapi2.xml has no comrdtrate')
    return float(fields['comrdtrate'])


class NetFTBackend(Backend):
    name = 'netft'

    def __init__(self, host: str, port: int = rdt.RDT_PORT,
                 sample_rate_hz: Optional[float] = None,
                 counts_per_force: Optional[float] = None,
                 counts_per_torque: Optional[float] = None,
                 rated_max: Optional[np.ndarray] = None, serial: str = '',
                 block_rate_hz: float = 10.0, stale_s: float = 1.0,
                 calinfo_port: int = rdt.CALINFO_PORT, http_port: int = 80,
                 status_hold_s: float = 2.0,
                 clock_ns: Callable[[], int] = time.time_ns,
                 rate_tolerance: float = 0.01) -> None:
        if not host or not str(host).strip():
            raise ValueError('Net F/T needs the box\'s address (netft.host); there is no default')
        if sample_rate_hz is not None:
            self._check_rate(sample_rate_hz)
        for name, v in (('counts_per_force', counts_per_force), ('counts_per_torque', counts_per_torque)):
            if v is not None and v <= 0:
                raise ValueError(f'{name} must be positive (or not given: read from the box)')
        super().__init__(sample_rate_hz or 0.0,
                         rated_max if rated_max is not None else np.full(6, np.inf), serial)
        self.host = host
        self.address = (host, int(port))
        self.calinfo_port, self.http_port = int(calinfo_port), int(http_port)
        self.cpf = float(counts_per_force) if counts_per_force else None
        self.cpt = float(counts_per_torque) if counts_per_torque else None
        self.calinfo: Optional[rdt.CalInfo] = None
        self.block_rate_hz = float(block_rate_hz)
        self.block_n = 1
        self.stale_s = stale_s
        self.status_hold_s = status_hold_s
        self.clock_ns = clock_ns
        self.sock: Optional[socket.socket] = None
        self._last_seq: Optional[int] = None
        self._next_index = 0
        self.t0_ns: Optional[int] = None
        self._last_rx = 0.0
        self._status_until = 0.0
        self._old_run = 0                       # consecutive duplicate/reordered records
        self._pending: Optional[tuple[int, np.ndarray]] = None
        self._reanchor = False
        self._configured = False
        self.rate_tolerance = float(rate_tolerance)
        self.box_rate_hz: Optional[float] = None      # comrdtrate as the box reports it
        self.ft_per_record = float('nan')             # ft_sequence steps per rdt_sequence step
        self._last_ft: Optional[int] = None
        self._rate_fault = ''
        self._last_arrival = 0

    @staticmethod
    def _check_rate(rate: float) -> None:
        if not 0 < rate <= rdt.MAX_RATE_HZ:
            raise ValueError(f'Net F/T RDT streams at most {rdt.MAX_RATE_HZ:.0f} Hz; '
                             f'set the rate <= {rdt.MAX_RATE_HZ:.0f} (got {rate})')

    # ---- configuration ------------------------------------------------------------------
    def configure(self) -> None:
        """Read from the box what was not given (READCALINFO, netftapi2.xml); refuse non-SI."""
        if self.cpf is None or self.cpt is None:
            try:
                info = read_calinfo(self.host, self.calinfo_port)
            except (OSError, ValueError) as exc:
                raise BackendFault(f'Net F/T {self.host}: READCALINFO on TCP {self.calinfo_port} '
                                   f'failed ({exc}); check netft.host, or give '
                                   'netft.counts_per_force and netft.counts_per_torque') from exc
            if not info.is_si:
                raise BackendFault(f'Net F/T {self.host} reports units {info.units}; this node '
                                   'does not convert: set the box to N and N-m (its Settings '
                                   'page) and restart')
            if info.counts_per_force <= 0 or info.counts_per_torque <= 0:
                raise BackendFault(f'Net F/T {self.host}: READCALINFO gave counts per force '
                                   f'{info.counts_per_force}, per torque {info.counts_per_torque}')
            self.calinfo = info
            self.cpf = self.cpf or float(info.counts_per_force)
            self.cpt = self.cpt or float(info.counts_per_torque)
        try:
            self.box_rate_hz = read_rdt_rate(self.host, self.http_port)
        except (OSError, ValueError) as exc:
            if not self.sample_rate_hz:
                raise BackendFault(f'Net F/T {self.host}: could not read the RDT rate from '
                                   f'http://{self.host}:{self.http_port}/netftapi2.xml ({exc}); '
                                   'give netft.rdt_rate_hz') from exc
        if self.sample_rate_hz and self.box_rate_hz and \
                abs(self.sample_rate_hz - self.box_rate_hz) > 1e-6 * self.box_rate_hz:
            raise BackendFault(f'Net F/T {self.host} streams RDT at {self.box_rate_hz:g} Hz '
                               f'(comrdtrate), not the {self.sample_rate_hz:g} Hz asked for: set '
                               f'the rate to {self.box_rate_hz:g} (or leave it unset: the box\'s '
                               'is used), or change comrdtrate on the box\'s Settings page')
        if not self.sample_rate_hz:
            rate = self.box_rate_hz
            try:
                self._check_rate(rate)
            except ValueError as exc:
                raise BackendFault(f'Net F/T {self.host}: {exc}') from exc
            self.sample_rate_hz = rate
        self.block_n = max(1, int(round(self.sample_rate_hz / self.block_rate_hz)))
        self._configured = True

    # ---- stream -------------------------------------------------------------------------
    def _open(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.connect(self.address)
        self.sock.send(rdt.request(rdt.CMD_START_REALTIME, rdt.INFINITE))
        self._last_rx = time.monotonic()

    def start(self) -> None:
        if not self._configured:
            self.configure()
        self._open()
        self.health.good(f'requested RDT stream from {self.address[0]}:{self.address[1]} at '
                         f'{self.sample_rate_hz:g} Hz')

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
        self._last_ft = None
        self._old_run = 0
        self._reanchor = True       # place its first record on the host clock
        with self.health.lock:
            self.health.reconnects += 1

    def restart(self) -> None:
        self.reconnect()

    def _accept(self, recs: np.ndarray) -> tuple[int, np.ndarray]:
        """Sequence accounting of one datagram: (records lost before the first kept one,
        kept records). Duplicates / reordered records are dropped and counted."""
        keep = np.ones(len(recs), dtype=bool)
        gap_before = 0
        seen_kept = False
        for i, seq in enumerate(recs['rdt_sequence'].tolist()):
            if self._last_seq is None:
                step = 1
            else:
                step = rdt.sequence_step(self._last_seq, seq)
            if step == 0:
                keep[i] = False
                self._old_run += 1
                continue
            self._old_run = 0
            if step > 1:
                if seen_kept:       # a gap inside a datagram (buffered mode): keep it simple
                    with self.health.lock:
                        self.health.samples_dropped += step - 1
                    self._next_index += step - 1
                else:
                    gap_before = step - 1
            seen_kept = True
            self._last_seq = seq
        if keep.any():
            ft = recs['ft_sequence'][keep].astype(np.int64)
            if self._last_ft is not None or len(ft) > 1:
                prev = self._last_ft if self._last_ft is not None else int(ft[0])
                steps = np.diff(np.concatenate([[prev], ft])) % (1 << 32)
                steps = steps[steps > 0]
                if steps.size:
                    self.ft_per_record = float(np.median(steps))
            self._last_ft = int(ft[-1])
        dup = int(np.count_nonzero(~keep))
        if dup:
            with self.health.lock:
                self.health.samples_duplicate += dup
        return gap_before, recs[keep]

    def _check_status(self, recs: np.ndarray) -> int:
        status = recs['status']
        bad = np.nonzero(status)[0]
        if bad.size == 0:
            return 0
        word = int(status[bad[-1]])
        with self.health.lock:
            self.health.status_errors += int(bad.size)
            self.health.last_status = word
        self._status_until = time.monotonic() + self.status_hold_s
        self.health.fault(f'Net F/T sensor fault: status word 0x{word:08x} '
                          '(see the Net F/T manual; check the sensor, cable and the box)')
        return int(np.bitwise_or.reduce(status))

    def read_block(self, timeout_s: float) -> Optional[Block]:
        """Up to one block of contiguous records; a gap ends the block (next call continues)."""
        assert self.sock is not None, 'start() first'
        deadline = time.monotonic() + timeout_s
        chunks: list[np.ndarray] = []
        first_index = None
        got = 0
        status = 0
        if self._pending is not None:          # records that arrived after a gap last time
            gap, recs = self._pending
            self._pending = None
            self._next_index += gap
            with self.health.lock:
                self.health.samples_dropped += gap
            first_index = self._next_index
            chunks.append(rdt.counts_to_si(recs['counts'], self.cpf, self.cpt))
            status |= self._check_status(recs)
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
            arrival = self._last_arrival = int(self.clock_ns())
            if self.t0_ns is None:
                self.t0_ns = arrival
                self.make_clock().start(arrival)
                self._reanchor = False
            if self._reanchor:
                # after a reconnect the box sampled on while we were not listening: those
                # samples are lost; index the new stream by elapsed host time
                self._reanchor = False
                index = self.make_clock().index_at(arrival)
                gap_now, kept = self._accept(recs)
                if got:
                    self._pending = (max(0, index - self._next_index), kept)
                    break
                if index > self._next_index:
                    with self.health.lock:
                        self.health.samples_dropped += index - self._next_index
                    self._next_index = index
                recs, gap = kept, 0
            else:
                gap, recs = self._accept(recs)
                if self._old_run > max(self.block_n, 100):
                    # only old records for a while: the box restarted its sequence without us
                    self.health.fault(f'Net F/T {self.address[0]}: {self._old_run} records older '
                                      'than the last one; restarting the stream')
                    self._try_reconnect()
                    break
            if len(recs) == 0:
                continue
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
            status |= self._check_status(recs)
            got += len(recs)
            self._next_index += len(recs)
        if not chunks:
            if time.monotonic() - self._last_rx > self.stale_s:
                self.health.fault(f'Net F/T {self.address[0]}: no data for {self.stale_s} s; '
                                  'reconnecting')
                self._try_reconnect()
            return None
        data = np.concatenate(chunks)
        with self.health.lock:
            self.health.samples_read += data.shape[0]
        block = self.stamped_block(first_index, data, self._last_arrival, status=status)
        self._check_measured_rate()
        if status == 0 and time.monotonic() >= self._status_until and not self._rate_fault:
            self.health.good('streaming')
        return block

    def _check_measured_rate(self) -> None:
        """The box's real rate (its rdt_sequence against the host clock) against comrdtrate."""
        drift = self.clock.status().drift_ppm
        if not np.isfinite(drift) or self.clock.status().bins < 5:
            return
        if abs(drift) * 1e-6 > self.rate_tolerance:
            real = self.sample_rate_hz * (1 + drift * 1e-6)
            new = not self._rate_fault
            self._rate_fault = (f'Net F/T {self.address[0]}: records arrive at {real:.1f} Hz by '
                                f'rdt_sequence, not the {self.sample_rate_hz:g} Hz of comrdtrate '
                                f'(ft_sequence {self.ft_per_record:g} per record): the box\'s rate '
                                'is not what it reports; check its Settings page and restart')
            if new:
                self.health.fault(self._rate_fault)
        elif self._rate_fault and abs(drift) * 1e-6 < 0.5 * self.rate_tolerance:
            self._rate_fault = ''

    def _try_reconnect(self) -> None:
        try:
            self.reconnect()
        except OSError as exc:
            self.health.fault(f'Net F/T {self.address[0]}: reconnect failed: {exc}')
            raise BackendFault(self.health.message) from exc
