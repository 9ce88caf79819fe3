"""A Galil DMC-41x3 emulator on 127.0.0.1 for the tests: the ASCII protocol over TCP.

Understands what flap_motor sends: AC/DC/JG/SP/PR/PA<axis>=n, BG/ST/MO/SH<axis>,
TP/TV<axis>, MG _BG<axis>, TC1. Accepted commands answer ':', queries 'value\\r\\n:', rejected ones '?'
with the reason available from TC1 ("<code> <text>"). Axes integrate jog motion with the
AC/DC rates on the monotonic clock; position moves (PR/PA) run at the SP speed (without
the accel/decel phases of a real profile). Every received command is recorded.
"""
from __future__ import annotations

import re
import socket
import threading
import time
from dataclasses import dataclass


@dataclass
class Axis:
    pos: float = 0.0
    vel: float = 0.0
    target: float = 0.0
    jog: float = 0.0
    ac: float = 256000.0
    dc: float = 256000.0
    moving: bool = False
    servo: bool = False
    sp: float = 25000.0
    mode: str = 'jog'               # jog | pos (after PR/PA)
    rel: float = 0.0
    absolute: float | None = None
    goal: float | None = None

    def advance(self, dt: float) -> None:
        if dt <= 0:
            return
        if self.goal is not None:       # position move at constant SP speed
            step = self.sp * dt
            if abs(self.goal - self.pos) <= step:
                self.pos, self.vel, self.goal, self.moving = self.goal, 0.0, None, False
            else:
                s = 1.0 if self.goal > self.pos else -1.0
                self.pos += s * step
                self.vel = s * self.sp
            return
        speeding_up = abs(self.target) > abs(self.vel) and self.target * self.vel >= 0
        a = self.ac if speeding_up else self.dc
        diff = self.target - self.vel
        s = 1.0 if diff > 0 else -1.0
        t_r = abs(diff) / a if a > 0 else float('inf')
        if dt <= t_r:
            self.pos += self.vel * dt + 0.5 * s * a * dt * dt
            self.vel += s * a * dt
        else:
            self.pos += self.vel * t_r + 0.5 * s * a * t_r * t_r + self.target * (dt - t_r)
            self.vel = self.target
        if self.vel == 0 and self.target == 0:
            self.moving = False


_SET = re.compile(r'^(AC|DC|JG|SP|PR|PA)([A-H])=(-?\d+(?:\.\d+)?)$')
_ACT = re.compile(r'^(BG|ST|MO|SH)([A-H])$')
_TELL = re.compile(r'^(TP|TV)([A-H])$')
_MGBG = re.compile(r'^MG _BG([A-H])$')


class GalilEmulator:
    def __init__(self) -> None:
        self.axes = {a: Axis() for a in 'ABCD'}
        self.commands: list[str] = []
        self._err = (0, 'no error')
        self._inject: dict[str, tuple[int, str]] = {}
        self._lock = threading.Lock()
        self._conns: list[socket.socket] = []
        self._t = time.monotonic()
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind(('127.0.0.1', 0))
        self._srv.listen(4)
        self.port = self._srv.getsockname()[1]
        self._stop = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    # -- test controls --------------------------------------------------------------------
    def inject_error(self, prefix: str, code: int, text: str) -> None:
        """The next command starting with ``prefix`` is rejected with TC1 = '<code> <text>'."""
        with self._lock:
            self._inject[prefix] = (code, text)

    def sent(self, prefix: str = '') -> list[str]:
        with self._lock:
            return [c for c in self.commands if c.startswith(prefix)]

    def axis(self, name: str) -> Axis:
        with self._lock:
            self._update()
            return Axis(**vars(self.axes[name]))

    def drop_clients(self) -> None:
        """Close every client connection (a cable pulled, a controller reset)."""
        with self._lock:
            conns, self._conns = self._conns, []
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            c.close()

    def close(self) -> None:
        self._stop.set()
        try:
            self._srv.shutdown(socket.SHUT_RDWR)   # wakes the blocked accept
        except OSError:
            pass
        self._srv.close()

    # -- protocol ---------------------------------------------------------------------------
    def _update(self) -> None:
        now = time.monotonic()
        for ax in self.axes.values():
            ax.advance(now - self._t)
        self._t = now

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._srv.accept()
            except OSError:
                return
            with self._lock:
                self._conns.append(conn)
            threading.Thread(target=self._client, args=(conn,), daemon=True).start()

    def _client(self, conn: socket.socket) -> None:
        buf = b''
        with conn:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(4096)
                except OSError:
                    return
                if not chunk:
                    return
                buf += chunk
                while b'\r' in buf:
                    line, buf = buf.split(b'\r', 1)
                    for cmd in line.decode('ascii', 'replace').strip().split(';'):
                        if cmd:
                            conn.sendall(self._handle(cmd.strip()).encode('ascii'))

    def _reject(self, code: int, text: str) -> str:
        self._err = (code, text)
        return '?'

    def _handle(self, cmd: str) -> str:
        with self._lock:
            self.commands.append(cmd)
            self._update()
            if cmd == 'TC1':
                code, text = self._err
                self._err = (0, 'no error')
                return f'{code} {text}\r\n:'
            for prefix, (code, text) in list(self._inject.items()):
                if cmd.startswith(prefix):
                    del self._inject[prefix]
                    return self._reject(code, text)
            if m := _SET.match(cmd):
                op, a, value = m.group(1), self.axes[m.group(2)], float(m.group(3))
                if op in ('AC', 'DC') and value <= 0:
                    return self._reject(6, 'Number out of range')
                if op == 'AC':
                    a.ac = value
                elif op == 'DC':
                    a.dc = value
                elif op == 'SP':
                    a.sp = value
                elif op in ('PR', 'PA'):
                    if a.moving:
                        return self._reject(7, 'Command not valid while running')
                    a.mode = 'pos'
                    a.rel, a.absolute = (value, None) if op == 'PR' else (0.0, value)
                elif op == 'JG':
                    if a.moving and a.mode == 'pos':
                        return self._reject(7, 'Command not valid while running')
                    a.jog, a.mode = value, 'jog'
                    if a.moving:
                        a.target = value
                return ':'
            if m := _ACT.match(cmd):
                op, a = m.group(1), self.axes[m.group(2)]
                if op == 'SH':
                    a.servo = True
                elif op == 'MO':
                    a.servo, a.vel, a.target, a.moving = False, 0.0, 0.0, False
                elif op == 'ST':
                    if a.goal is not None:   # abandon the position move, decelerate
                        a.goal = None
                    a.target = 0.0
                elif op == 'BG':
                    if not a.servo:
                        return self._reject(20, 'Begin not valid with motor off')
                    if a.moving:
                        return self._reject(22, 'Begin not valid while running')
                    if a.mode == 'pos':
                        a.goal = a.absolute if a.absolute is not None else a.pos + a.rel
                        a.moving = True
                    else:
                        a.moving, a.target = True, a.jog
                return ':'
            if m := _TELL.match(cmd):
                a = self.axes[m.group(2)]
                value = a.pos if m.group(1) == 'TP' else a.vel
                return f' {int(round(value))}\r\n:'
            if m := _MGBG.match(cmd):
                return f' {1.0 if self.axes[m.group(1)].moving else 0.0:.4f}\r\n:'
            return self._reject(1, 'Unrecognized command')
