"""A minimal Foxglove WebSocket protocol client for the tests (websockets' sync client).

Protocol (foxglove.sdk.v1 / ws-protocol v1): text frames are JSON ops (serverInfo, advertise,
unadvertise, ...); binary frames with opcode 0x01 carry messages as
``uint8 op, uint32 subscription id, uint64 log time [ns], payload`` (little-endian).
"""
from __future__ import annotations

import json
import struct
import time
from typing import Iterable

from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']


class FoxgloveTestClient:
    def __init__(self, url: str, open_timeout: float = 30.0) -> None:
        self._connection = connect(url, subprotocols=SUBPROTOCOLS, open_timeout=open_timeout,
                                   max_size=None, compression=None)
        self.ws = self._connection.__enter__()
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}          # topic -> advertised channel
        self._sub_topic: dict[int, str] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {}   # topic -> [(log time, payload)]

    def _handle(self, frame) -> None:
        if isinstance(frame, str):
            op = json.loads(frame)
            if op.get('op') == 'serverInfo':
                self.server_info = op
            elif op.get('op') == 'advertise':
                for ch in op['channels']:
                    self.channels[ch['topic']] = ch
        elif frame[0] == 0x01:
            sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
            topic = self._sub_topic.get(sub_id)
            if topic is not None:
                self.messages.setdefault(topic, []).append((log_time, bytes(frame[13:])))

    def pump(self, seconds: float) -> None:
        """Read frames for ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self._handle(self.ws.recv(timeout=left))
            except TimeoutError:
                return

    def wait(self, predicate, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}')
            self.pump(0.1)

    def subscribe(self, topics: Iterable[str]) -> None:
        subs = []
        for topic in topics:
            sub_id = len(self._sub_topic) + 1
            self._sub_topic[sub_id] = topic
            subs.append({'id': sub_id, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def close(self) -> None:
        self._connection.__exit__(None, None, None)

    def __enter__(self) -> 'FoxgloveTestClient':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
