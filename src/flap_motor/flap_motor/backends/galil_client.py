"""Galil DMC-40x0 ASCII protocol over TCP (port 23 by default).

A command is sent terminated by a carriage return. The controller answers ``:`` when it
accepted the command, data followed by CR LF and ``:`` for queries, and a single ``?`` when it
rejected the command; ``TC1`` then returns "<code> <text>" and clears the code, which
GalilError carries (with what the code means to an operator, galil_codes).

Unsolicited output (``MG`` from an embedded program) would break that framing. At connect the
client sends ``CW1``, which makes the controller set the most significant bit of every
unsolicited character (command reference, CW); those bytes are dropped before framing.
"""
from __future__ import annotations

import re
import socket
import threading
from typing import Optional

from flap_motor.backends.galil_codes import tc_text


class GalilError(RuntimeError):
    """The controller rejected a command (``?``); ``code`` is its TC1 code (0 if unknown)."""

    def __init__(self, command: str, text: str, code: int = 0) -> None:
        super().__init__(f'Galil rejected {command!r}: {text}')
        self.command, self.text, self.code = command, text, code


class GalilConnectionError(OSError):
    """The controller cannot be reached or the connection dropped."""


_TC1 = re.compile(r'^\s*(\d+)\s*(.*)$')


class GalilClient:
    """One TCP connection to a Galil controller; ``command`` is thread-safe."""

    def __init__(self, host: str, port: int = 23, timeout_s: float = 1.0) -> None:
        self.host, self.port, self.timeout_s = host, int(port), float(timeout_s)
        self._lock = threading.Lock()
        self._sock: Optional[socket.socket] = None
        self._buf = b''
        self.connect()

    @property
    def connected(self) -> bool:
        return self._sock is not None

    def connect(self, connect_timeout_s: Optional[float] = None) -> None:
        """(Re)open the connection and mark unsolicited output (CW1); raise GalilConnectionError."""
        with self._lock:
            self._drop()
            try:
                sock = socket.create_connection(
                    (self.host, self.port), timeout=connect_timeout_s or self.timeout_s)
                sock.settimeout(self.timeout_s)
            except OSError as exc:
                raise GalilConnectionError(
                    f'cannot connect to the Galil at {self.host}:{self.port}: {exc}') from None
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._sock, self._buf = sock, b''
        self.command('CW1')

    def command(self, cmd: str) -> str:
        """Send ``cmd``; return its data (stripped, '' for plain commands); raise GalilError on '?'."""
        if any(c in cmd for c in '\r\n;'):
            raise ValueError(f'one Galil command at a time, without CR/LF/";": {cmd!r}')
        with self._lock:
            ok, data = self._exchange(cmd)
            if ok:
                return data
            try:
                ok_tc, text = self._exchange('TC1')
            except OSError as exc:
                text, ok_tc = f'(TC1 query failed: {exc})', True
            if not ok_tc:
                text = '(TC1 rejected too)'
        m = _TC1.match(text)
        code = int(m.group(1)) if m else 0
        raise GalilError(cmd, tc_text(code, text) if m else (text.strip() or 'unknown error'), code)

    def query_floats(self, cmd: str, n: int) -> list[float]:
        """A query answering ``n`` numbers (``MG _TDB,_RPB``, ``TDB``)."""
        reply = self.command(cmd)
        try:
            values = [float(v) for v in reply.replace(',', ' ').split()]
        except ValueError:
            values = []
        if len(values) != n:
            raise GalilError(cmd, f'unexpected reply {reply!r} (expected {n} number(s))')
        return values

    def query_float(self, cmd: str) -> float:
        return self.query_floats(cmd, 1)[0]

    def _exchange(self, cmd: str) -> tuple[bool, str]:
        if self._sock is None:
            raise GalilConnectionError(f'the connection to the Galil at {self.host}:{self.port} '
                                       'is closed')
        try:
            self._sock.sendall(cmd.encode('ascii') + b'\r')
            while True:
                for i, byte in enumerate(self._buf):
                    if byte in (0x3A, 0x3F):   # ':' accepted, '?' rejected
                        data, self._buf = self._buf[:i], self._buf[i + 1:]
                        return byte == 0x3A, data.decode('ascii', 'replace').strip()
                try:
                    chunk = self._sock.recv(4096)
                except socket.timeout:
                    raise GalilConnectionError(
                        f'no reply from the Galil at {self.host}:{self.port} to {cmd!r} within '
                        f'{self.timeout_s} s') from None
                if not chunk:
                    raise GalilConnectionError(
                        f'the Galil at {self.host}:{self.port} closed the connection')
                # unsolicited characters carry the MSB (CW1): not part of any reply
                self._buf += bytes(b for b in chunk if b < 0x80)
        except GalilConnectionError:
            self._drop()
            raise
        except OSError as exc:
            self._drop()
            raise GalilConnectionError(
                f'the connection to the Galil at {self.host}:{self.port} failed: {exc}') from None

    def _drop(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None

    def close(self) -> None:
        with self._lock:
            self._drop()
