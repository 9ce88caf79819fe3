"""foxglove_node (flap-foxglove): serve the graph's topics to the Foxglove app over the Foxglove
WebSocket protocol (foxglove-sdk's server), as foxglove_bridge would on a full ROS install.

Every channel carries raw CDR (message encoding ``cdr``) with a ``ros2msg`` schema (the full
definition with its dependencies), so the app decodes flap_msgs types itself. Messages are
forwarded as received (rclpy ``raw=True``: no decode/encode per message). /ft/wrench at 9 kHz
is too much for a browser plot: /ft/wrench_preview carries its block means at
``preview_rate_hz``, computed from the 10 Hz /ft/wrench_block; the full rate is opt-in
(``full_rate_wrench``). A client that subscribes to a latched topic (/rig/description,
/sweep/status, /ft/tare_offsets, /robot_description, /tf_static) gets its last message at once.
/robot_description and /joint_states are forwarded; /tf_static and /tf too where tf2_msgs is
importable, else derived from those two (flap_analysis.foxglove.rig_frames), as
robot_state_publisher would, so the 3D panel draws the rig live.

    ros2 run flap_analysis foxglove_node [--ros-args -p port:=8765 -p address:=127.0.0.1]
"""
from __future__ import annotations

import threading
from typing import Optional

import foxglove
from foxglove import Channel, Schema
from rclpy.node import Node
from rclpy.qos import QoSProfile

from flap_analysis.foxglove.block_cdr import BlockCdrError, decode_block
from flap_analysis.foxglove.channels import (BLOCK_TYPE, DERIVED_TF, FULL_RATE, LATCHED, PREVIEW, SENSOR,
                                             STATE, ChannelSpec, served_channels)
from flap_analysis.foxglove.rig_frames import RigFrames
from flap_analysis.foxglove.decimator import BlockMeanDecimator
from flap_analysis.foxglove.schemas import MESSAGE_ENCODING, SCHEMA_ENCODING, Ros2MsgSchemas, SchemaError
from flap_common import topics
from flap_common.ros import qos
from flap_common.ros.inbox import Inbox
from flap_common.ros.main import run
from flap_common.ros.params import ParameterError, declare
from flap_common.wrench_cdr import encode_wrench_stamped

LOOPBACK = ('127.0.0.1', 'localhost', '::1')

try:
    import tf2_msgs.msg  # noqa: F401  (only whether it is there)
    HAVE_TF2 = True
except ImportError:      # pragma: no cover - the PyPI install: /tf_static and /tf derived here
    HAVE_TF2 = False


def _qos(kind: str, full_rate: bool = False) -> QoSProfile:
    """A viewer's QoS: best effort for everything periodic or high-rate (the app only watches, and
    a stalled browser or node must never hold a writer back: docs/qos.md); reliable only for
    the latched configuration and the sparse events, which must not be missed."""
    if kind == LATCHED:
        return qos.LATCHED
    if kind == STATE:
        return qos.viewer(qos.STATE)
    if kind == SENSOR and not full_rate:      # 10 Hz blocks: a few seconds of history is plenty
        return qos.viewer(qos.blocks(10.0, 10.0))
    return qos.SENSOR_DATA if kind == SENSOR else qos.EVENTS


def _ros_type(msgtype: str):
    """The rclpy class of ``pkg/msg/Name`` (needed to create a subscription, raw or not)."""
    import importlib
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


class FoxgloveNode(Node):
    def __init__(self) -> None:
        super().__init__('foxglove_node')
        address = declare(self, 'address', '127.0.0.1', 'interface the WebSocket server binds to; '
                          '0.0.0.0 opens the live view to the network', read_only=True)
        port = declare(self, 'port', 8765, 'WebSocket port (0: any free port, logged)',
                       range=(0, 65535), read_only=True)
        rate = declare(self, 'preview_rate_hz', 500.0, '/ft/wrench_preview rate: block means of '
                       '/ft/wrench_block samples [Hz]', range=(1.0, 10000.0), read_only=True)
        self.full_rate = declare(self, 'full_rate_wrench', False, 'also serve /ft/wrench at the full '
                                 'sample rate (9 kHz: heavy for the node and the browser)',
                                 read_only=True)
        backlog = declare(self, 'client_queue', 20000, 'messages queued per client before the oldest '
                          'are dropped (a browser that stalls; 20000 = 40 s of preview)',
                          range=(64, 10_000_000), read_only=True)
        try:
            schemas = Ros2MsgSchemas()
            specs = served_channels(self.full_rate)
            defs = schemas.all({s.msgtype for s in (*specs, PREVIEW)})
        except SchemaError as exc:
            raise ParameterError(f'foxglove_node: {exc}') from exc
        self._ctx = foxglove.Context()
        self._latched: dict[str, bytes] = {}
        self._lock = threading.Lock()
        self._channels: dict[str, Channel] = {}
        for spec in (*specs, PREVIEW):
            self._channels[spec.topic] = Channel(
                spec.topic, message_encoding=MESSAGE_ENCODING, context=self._ctx,
                schema=Schema(name=spec.msgtype, encoding=SCHEMA_ENCODING,
                              data=defs[spec.msgtype].encode('utf-8')))
        self._latched_topics = {s.topic for s in specs if s.latched}
        self._frames = None if HAVE_TF2 else RigFrames(schemas.store)
        self._decimator = BlockMeanDecimator(rate)
        self._preview = self._channels[PREVIEW.topic]
        self._bad_blocks = 0
        self.inbox = Inbox(self)    # a message that breaks a callback is dropped and reported
        try:
            self.server = foxglove.start_server(name='flap', host=address, port=port,
                                                context=self._ctx, server_listener=_Listener(self),
                                                message_backlog_size=backlog)
        except RuntimeError as exc:
            if 'in use' in str(exc).lower():
                raise ParameterError(
                    f'foxglove_node: {address}:{port} is already in use (another flap-foxglove, '
                    f'foxglove_bridge or flap-demo?): stop it or give another port, e.g. '
                    f'--ros-args -p port:={port + 1}') from exc
            raise ParameterError(f'foxglove_node: cannot serve on {address}:{port}: {exc}') from exc
        self.port = self.server.port
        for spec in specs:
            if self._frames is not None and spec.topic in DERIVED_TF:
                continue            # derived from /robot_description and /joint_states
            self._subscribe(spec)
        log = self.get_logger()
        if address not in LOOPBACK:
            log.warning(f'address {address}: the live view is open to the network (anyone who can '
                        'reach this port sees the rig\'s data, unauthenticated)')
        log.info(f'foxglove_node: serving {len(self._channels)} channels on ws://{address}:{self.port} '
                 f'(preview {rate:g} Hz, full-rate /ft/wrench {"on" if self.full_rate else "off"}); '
                 f'open {self.server.app_url()} with the layout flap_rig.json')

    def _subscribe(self, spec: ChannelSpec) -> None:
        channel = self._channels[spec.topic]
        if spec.msgtype == BLOCK_TYPE:
            def callback(data: bytes, channel=channel) -> None:
                channel.log(data, log_time=self._now())
                self._on_block(data)
        elif spec.latched:
            def callback(data: bytes, channel=channel, topic=spec.topic) -> None:
                with self._lock:
                    self._latched[topic] = data
                    channel.log(data, log_time=self._now())
                if topic == topics.ROBOT_DESCRIPTION and self._frames is not None:
                    self._derive_tf_static(data)
        elif spec.topic == topics.JOINT_STATES and not HAVE_TF2:
            def callback(data: bytes, channel=channel) -> None:
                channel.log(data, log_time=self._now())
                record = self._frames.on_joint_states(data)
                if record is not None:
                    self._channels[topics.TF].log(record, log_time=self._now())
        else:
            def callback(data: bytes, channel=channel) -> None:
                channel.log(data, log_time=self._now())
        self.inbox.subscribe(_ros_type(spec.msgtype), topics.relative(spec.topic), callback,
                             _qos(spec.qos_kind, full_rate=spec is FULL_RATE), raw=True)

    def _derive_tf_static(self, description: bytes) -> None:
        try:
            record = self._frames.on_description(description, self._now())
        except (ValueError, KeyError) as exc:
            self.get_logger().error(f'{topics.ROBOT_DESCRIPTION}: no /tf_static derived from it: {exc}')
            return
        with self._lock:
            self._latched[topics.TF_STATIC] = record
            self._channels[topics.TF_STATIC].log(record, log_time=self._now())

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_block(self, data: bytes) -> None:
        try:
            block = decode_block(data)
        except BlockCdrError as exc:     # counted, logged and on /diagnostics by the inbox
            self._bad_blocks += 1
            self.inbox.drop(self.resolve_topic_name(topics.relative(topics.FT_BLOCK)), 'undecodable', exc)
            return
        t, w = self._decimator.add(block.stamp_ns, block.sample_rate_hz, block.first_index, block.wrench,
                                       block.device_rate_hz)
        if len(t) == 0:
            return
        # log time = the point's sample time: the 50 points of a block arrive at once, and a
        # plot by receive time would draw them as a vertical stroke every 100 ms
        for stamp, record in zip(t.tolist(), encode_wrench_stamped(t, w, block.frame_id or topics.FT_FRAME)):
            self._preview.log(record, log_time=stamp)

    def send_latched(self, topic: str) -> None:
        """Send a latched topic's last message (to every subscriber of that channel: the SDK
        server is one sink, so a client already subscribed sees it once more)."""
        if topic in self._latched_topics:
            with self._lock:
                data: Optional[bytes] = self._latched.get(topic)
                if data is not None:
                    self._channels[topic].log(data, log_time=self._now())

    def safe_shutdown(self, executor) -> None:
        self.server.stop()


class _Listener:
    """foxglove ServerListener (called on the server's thread)."""

    def __init__(self, node: FoxgloveNode) -> None:
        self.node = node

    def on_subscribe(self, client, channel) -> None:
        self.node.send_latched(channel.topic)


def main(args=None) -> int:
    return run(FoxgloveNode, args=args, events_executor=True)


if __name__ == '__main__':
    raise SystemExit(main())
