"""A Modbus/TCP proxy that cuts read replies short: a broken gateway or a flaky device.

    with ShortReplyProxy(emulator.port) as proxy:      # clients connect to proxy.port
        proxy.short = True                              # from now on: one register fewer

Requests are forwarded unchanged; while ``short`` is set, every read-holding-registers reply
(function 3) loses its last register, with its byte count and MBAP length kept consistent, so
the client library decodes it as a valid, short reply (as it would from a real broken device).
"""
from __future__ import annotations

import socket
import struct
import threading


def _recv_exactly(sock: socket.socket, n: int) -> bytes:
    out = b''
    while len(out) < n:
        chunk = sock.recv(n - len(out))
        if not chunk:
            raise ConnectionError('closed')
        out += chunk
    return out


def _read_adu(sock: socket.socket) -> tuple[bytes, bytes]:
    mbap = _recv_exactly(sock, 7)
    length = struct.unpack('>H', mbap[4:6])[0]
    return mbap, _recv_exactly(sock, length - 1)


class ShortReplyProxy:
    def __init__(self, target_port: int, host: str = '127.0.0.1') -> None:
        self.target = (host, target_port)
        self.short = False
        self.cut = 0
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listen.bind((host, 0))
        self._listen.listen(4)
        self.port = self._listen.getsockname()[1]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                client, _ = self._listen.accept()
            except OSError:
                return
            threading.Thread(target=self._serve, args=(client,), daemon=True).start()

    def _serve(self, client: socket.socket) -> None:
        try:
            upstream = socket.create_connection(self.target, timeout=5)
        except OSError:
            client.close()
            return
        try:
            while not self._stop.is_set():
                mbap, pdu = _read_adu(client)
                upstream.sendall(mbap + pdu)
                rmbap, rpdu = _read_adu(upstream)
                if self.short and rpdu[:1] == b'\x03' and len(rpdu) >= 4:
                    count = rpdu[1]
                    rpdu = bytes([3, count - 2]) + rpdu[2:2 + count - 2]
                    rmbap = rmbap[:4] + struct.pack('>H', len(rpdu) + 1) + rmbap[6:]
                    self.cut += 1
                client.sendall(rmbap + rpdu)
        except (OSError, ConnectionError):
            pass
        finally:
            client.close()
            upstream.close()

    def close(self) -> None:
        self._stop.set()
        self._listen.close()

    def __enter__(self) -> 'ShortReplyProxy':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
