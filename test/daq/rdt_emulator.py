"""An ATI Net F/T emulator on 127.0.0.1, written from ATI's protocol description.

- UDP RDT: on a start request (0x1234, command 2, count) it streams 36-byte records (big-endian
  uint32 rdt_sequence from 1, uint32 ft_sequence, uint32 status, 6 int32 counts), one per
  datagram; command 0 stops. Requests with another header are ignored, as the box does.
  ``drop`` lists rdt_sequence values it never sends (a lost packet), ``duplicate`` ones it sends
  twice, ``reorder`` ones it sends after their successor (swapped), ``status`` maps
  rdt_sequence -> status word (non-zero = a sensor fault bit).
- TCP 49151-style command port: a 20-byte READCALINFO request (first byte 1) gets the 24-byte
  reply (u16 0x1234, u8 force units, u8 torque units, u32 counts per force, u32 counts per
  torque, 6 x u16 scale factors); anything else is answered by closing the connection.
- HTTP: GET /netftapi2.xml returns cfgcpf, cfgcpt, scfgfu, scfgtu, comrdtrate; other paths 404.
- A clock of its own (issue 21): records are paced at ``rate_hz (1 + clock_drift_ppm 1e-6)`` of
  host time (the box's crystal), the first one ``start_latency_s`` after the start request, each
  burst (10 ms of records, at most 50) up to ``delivery_jitter_s`` (uniform) late. ``ft_sequence`` advances
  ``ft_per_record`` (4) per record, the box's internal rate over its RDT rate.
"""
from __future__ import annotations

import http.server
import socket
import struct
import threading
import time

FORCE_UNIT_NAMES = {1: 'lbf', 2: 'N', 3: 'klbf', 4: 'kN', 5: 'kgf', 6: 'gf'}
TORQUE_UNIT_NAMES = {1: 'lbf-in', 2: 'lbf-ft', 3: 'Nm', 4: 'Nmm', 5: 'kgf-cm', 6: 'kNm'}


def counts_for(seq: int) -> tuple[int, ...]:
    """Deterministic counts of record ``seq``: Fx = 1000 seq, Fy = -seq, Fz = 2e6, T = ..."""
    return (1000 * seq, -seq, 2_000_000, 7 * seq, -500_000, 3)


class RdtEmulator:
    def __init__(self, n_records: int = 3000, rate_hz: float = 7000.0, drop=(), stop_after=None,
                 duplicate=(), reorder=(), status=None, counts_per_force: int = 1_000_000,
                 counts_per_torque: int = 1_000_000, force_units: int = 2, torque_units: int = 3,
                 clock_drift_ppm: float = 0.0, start_latency_s: float = 0.0,
                 delivery_jitter_s: float = 0.0, seed: int = 0):
        import random
        self.rate_factor = 1.0 + clock_drift_ppm * 1e-6
        self.start_latency_s, self.delivery_jitter_s = start_latency_s, delivery_jitter_s
        self._rng = random.Random(seed)
        self.stream_t0: list[float] = []      # time.time() of each stream's first record
        self.burst = max(1, min(50, int(rate_hz // 100)))   # records per burst: 10 ms or 50
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.port = self.sock.getsockname()[1]
        self.n_records, self.rate_hz = n_records, rate_hz
        self.drop, self.duplicate, self.reorder = set(drop), set(duplicate), set(reorder)
        self.status = dict(status or {})
        self.cpf, self.cpt = int(counts_per_force), int(counts_per_torque)
        self.force_units, self.torque_units = int(force_units), int(torque_units)
        self.requests: list[tuple[int, int, int]] = []
        self.calinfo_requests = 0
        self.streams_started = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        # TCP command port (READCALINFO)
        self.tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.tcp.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.tcp.bind(('127.0.0.1', 0))
        self.tcp.listen(4)
        self.calinfo_port = self.tcp.getsockname()[1]
        self._tcp_thread = threading.Thread(target=self._serve_tcp, daemon=True)
        # HTTP (netftapi2.xml)
        emu = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 - http.server's name
                if self.path != '/netftapi2.xml':
                    self.send_error(404)
                    return
                body = emu.netftapi2().encode()
                self.send_response(200)
                self.send_header('Content-Type', 'text/xml')
                self.send_header('Content-Length', str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.http = http.server.HTTPServer(('127.0.0.1', 0), Handler)
        self.http_port = self.http.server_address[1]
        self._http_thread = threading.Thread(target=self.http.serve_forever,
                                             kwargs={'poll_interval': 0.05}, daemon=True)

    def netftapi2(self) -> str:
        return ('<?xml version="1.0" encoding="utf-8"?><netft>'
                f'<cfgcpf>{self.cpf}</cfgcpf><cfgcpt>{self.cpt}</cfgcpt>'
                f'<scfgfu>{FORCE_UNIT_NAMES[self.force_units]}</scfgfu>'
                f'<scfgtu>{TORQUE_UNIT_NAMES[self.torque_units]}</scfgtu>'
                f'<comrdtrate>{self.rate_hz:g}</comrdtrate></netft>')

    def __enter__(self):
        self._thread.start()
        self._tcp_thread.start()
        self._http_thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self.http.shutdown()
        self.http.server_close()
        self._thread.join(timeout=3)
        self._tcp_thread.join(timeout=3)
        self.sock.close()
        self.tcp.close()

    def _serve_tcp(self) -> None:
        self.tcp.settimeout(0.05)
        while not self._stop.is_set():
            try:
                conn, _ = self.tcp.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            with conn:
                conn.settimeout(2.0)
                data = b''
                try:
                    while len(data) < 20:
                        chunk = conn.recv(20 - len(data))
                        if not chunk:
                            break
                        data += chunk
                except socket.timeout:
                    continue
                if len(data) != 20 or data[0] != 1:
                    continue                       # not READCALINFO: hang up
                self.calinfo_requests += 1
                conn.sendall(struct.pack('>HBBII6H', 0x1234, self.force_units, self.torque_units,
                                         self.cpf, self.cpt, *([1] * 6)))

    def _serve(self) -> None:
        self.sock.settimeout(0.05)
        while not self._stop.is_set():
            try:
                data, peer = self.sock.recvfrom(64)
            except socket.timeout:
                continue
            except OSError:
                return
            if len(data) < 8:
                continue
            header, command, count = struct.unpack('>HHI', data[:8])
            self.requests.append((header, command, count))
            if header != 0x1234 or command != 2:
                continue
            self.streams_started += 1
            self._stream(peer, count or self.n_records)

    def _record(self, seq: int) -> bytes:
        return struct.pack('>III6i', seq, 4 * seq, self.status.get(seq, 0), *counts_for(seq))

    def _stream(self, peer, count: int) -> None:
        if self.start_latency_s:
            time.sleep(self.start_latency_s)
        t0 = time.monotonic()
        self.stream_t0.append(time.time())
        late = 0.0
        held = None
        for seq in range(1, count + 1):
            if self._stop.is_set():
                return
            if seq in self.reorder and held is None:
                held = seq                          # send it after the next one
            elif seq not in self.drop:
                self.sock.sendto(self._record(seq), peer)
                if seq in self.duplicate:
                    self.sock.sendto(self._record(seq), peer)
                if held is not None:
                    self.sock.sendto(self._record(held), peer)
                    held = None
            if seq % self.burst == 0:        # pace in bursts at the box's real rate
                if self.delivery_jitter_s:
                    late = self._rng.uniform(0.0, self.delivery_jitter_s)
                lag = t0 + seq / (self.rate_hz * self.rate_factor) + late - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
