"""Galil DMC-41x3 ASCII protocol over TCP (port 23 by default).

A command is sent terminated by a carriage return. The controller answers ``:`` when it
accepted the command, data followed by CR LF and ``:`` for queries (TP, TV, MG, TC1), and a
single ``?`` when it rejected the command; ``TC1`` then returns the error code and its text
("<code> <message>"), which GalilError carries.
"""
from __future__ import annotations

import socket
import threading
from typing import Optional


class GalilError(RuntimeError):
    """The controller rejected a command (``?``) or could not be reached."""

    def __init__(self, command: str, text: str) -> None:
        super().__init__(f'Galil rejected {command!r}: {text}')
        self.command = command
        self.text = text


class GalilClient:
    """One TCP connection to a Galil controller; ``command`` is thread-safe."""

    def __init__(self, host: str, port: int = 23, timeout_s: float = 1.0) -> None:
        self.host, self.port, self.timeout_s = host, int(port), float(timeout_s)
        self._lock = threading.Lock()
        self._sock: Optional[socket.socket] = socket.create_connection(
            (host, self.port), timeout=self.timeout_s)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._buf = b''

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
                text = f'(TC1 query failed: {exc})'
            else:
                text = text if ok_tc else '(TC1 rejected too)'
        raise GalilError(cmd, text.strip() or 'unknown error')

    def query_float(self, cmd: str) -> float:
        """A query answering one number (TPA, TVA, MG _BGA)."""
        reply = self.command(cmd)
        try:
            return float(reply.split()[0].rstrip(','))
        except (IndexError, ValueError):
            raise GalilError(cmd, f'unexpected reply {reply!r} (expected a number)') from None

    def _exchange(self, cmd: str) -> tuple[bool, str]:
        if self._sock is None:
            raise OSError('Galil connection is closed')
        self._sock.sendall(cmd.encode('ascii') + b'\r')
        while True:
            for i, byte in enumerate(self._buf):
                if byte in (0x3A, 0x3F):   # ':' accepted, '?' rejected
                    data, self._buf = self._buf[:i], self._buf[i + 1:]
                    return byte == 0x3A, data.decode('ascii', 'replace').strip()
            try:
                chunk = self._sock.recv(4096)
            except socket.timeout:
                raise OSError(f'no reply from the Galil at {self.host}:{self.port} to {cmd!r} '
                              f'within {self.timeout_s} s') from None
            if not chunk:
                raise OSError(f'the Galil at {self.host}:{self.port} closed the connection')
            self._buf += chunk

    def close(self) -> None:
        with self._lock:
            if self._sock is not None:
                self._sock.close()
                self._sock = None
