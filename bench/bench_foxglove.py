#!/usr/bin/env python3
"""CPU of foxglove_node at 9 kHz (target: under 10 % of one core with the defaults).

Starts daq_node (sim, --rate Hz) and foxglove_node, connects one Foxglove WebSocket client
(websockets) subscribed to every advertised channel and reading all it is sent, then measures
foxglove_node's CPU time (from /proc) over --duration seconds, with the preview message rate
the client saw (over the span of the preview's sample stamps).

    python bench/bench_foxglove.py                    # defaults: 9 kHz, 500 Hz preview, 20 s
    python bench/bench_foxglove.py --full-rate        # also /ft/wrench at the full rate
"""
from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DAQ = ROOT / 'install' / 'flap_daq' / 'lib' / 'flap_daq' / 'daq_node'
FOX = ROOT / 'install' / 'flap_analysis' / 'lib' / 'flap_analysis' / 'foxglove_node'
PORT_RE = re.compile(r'serving \d+ channels on ws://[^:]+:(\d+)')


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def wait_port(log: Path, proc: subprocess.Popen, timeout: float = 90.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = PORT_RE.search(log.read_text(errors='replace'))
        if m:
            return int(m.group(1))
        if proc.poll() is not None:
            sys.exit(f'foxglove_node exited ({proc.returncode}):\n{log.read_text(errors="replace")}')
        time.sleep(0.1)
    sys.exit(f'foxglove_node did not start within {timeout} s')


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rate', type=float, default=9000.0, help='F/T sample rate [Hz]')
    p.add_argument('--duration', type=float, default=20.0, help='measured seconds')
    p.add_argument('--full-rate', action='store_true', help='full_rate_wrench:=true')
    args = p.parse_args()
    from websockets.sync.client import connect

    env = {**os.environ, 'ROS_DOMAIN_ID': os.environ.get('BENCH_DOMAIN_ID', str(random.randint(100, 110))),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'PYTHONUNBUFFERED': '1'}
    logs = Path(os.environ.get('FLAP_TEST_LOGS', '/tmp/flap-bench-logs'))
    logs.mkdir(parents=True, exist_ok=True)
    procs: list[subprocess.Popen] = []

    def start(cmd: list[str], name: str) -> tuple[subprocess.Popen, Path]:
        log = logs / f'bench_foxglove-{name}-{os.getpid()}.log'
        proc = subprocess.Popen(cmd, stdout=open(log, 'wb'), stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)
        procs.append(proc)
        return proc, log
    try:
        start([str(DAQ), '--ros-args', '-p', 'backend:=sim', '-p', f'sample_rate_hz:={args.rate}'], 'daq')
        fox, fox_log = start([str(FOX), '--ros-args', '-p', 'port:=0', '-p',
                              f'full_rate_wrench:={"true" if args.full_rate else "false"}'], 'fox')
        port = wait_port(fox_log, fox)
        with connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1'], max_size=None,
                     compression=None, open_timeout=30) as ws:
            channels: dict[int, str] = {}
            end = time.monotonic() + 5.0
            while time.monotonic() < end:            # collect the advertisements
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                if isinstance(frame, str) and json.loads(frame).get('op') == 'advertise':
                    channels.update({c['id']: c['topic'] for c in json.loads(frame)['channels']})
            subs = [{'id': i, 'channelId': cid} for i, cid in enumerate(channels)]
            topic_of = {i: channels[cid] for i, cid in enumerate(channels)}
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
            counts: dict[str, int] = {}
            preview_stamps: list[int] = []

            def read(seconds: float) -> None:
                end = time.monotonic() + seconds
                while (left := end - time.monotonic()) > 0:
                    try:
                        frame = ws.recv(timeout=left)
                    except TimeoutError:
                        return
                    if isinstance(frame, bytes) and frame[0] == 1:
                        topic = topic_of[struct.unpack_from('<I', frame, 1)[0]]
                        counts[topic] = counts.get(topic, 0) + 1
                        if topic == '/ft/wrench_preview':   # header.stamp right after the CDR header
                            sec, nsec = struct.unpack_from('<iI', frame, 13 + 4)
                            preview_stamps.append(sec * 10**9 + nsec)
            read(5.0)                                 # warm up: discovery, first blocks
            counts.clear(), preview_stamps.clear()
            c0, t0 = cpu_seconds(fox.pid), time.monotonic()
            read(args.duration)
            c1, t1 = cpu_seconds(fox.pid), time.monotonic()
        cpu = 100.0 * (c1 - c0) / (t1 - t0)
        span = (max(preview_stamps) - min(preview_stamps)) / 1e9 if len(preview_stamps) > 1 else 0.0
        rate = (len(set(preview_stamps)) - 1) / span if span > 0 else 0.0
        print(f'foxglove_node at {args.rate:g} Hz ({"full rate on" if args.full_rate else "defaults"}): '
              f'CPU {cpu:.1f} % of one core over {t1 - t0:.1f} s (target < 10 %)')
        print(f'  preview /ft/wrench_preview: {rate:.1f} Hz over {span:.1f} s of sample stamps')
        print('  messages received per topic: ' + ', '.join(f'{k} {v}' for k, v in sorted(counts.items())))
        return 0
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()


if __name__ == '__main__':
    sys.exit(main())
