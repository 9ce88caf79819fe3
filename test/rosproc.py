"""Test helpers: real node processes and an in-process probe node, on an isolated domain.

Every pytest session gets its own ROS_DOMAIN_ID and localhost-only discovery (set in
conftest.py before rclpy loads), so tests never see another graph on the machine.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Callable, Iterable, Mapping, Optional

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'install'


def executable(package: str, name: str) -> str:
    """Path of a ROS executable as `ros2 run package name` would find it."""
    path = INSTALL / package / 'lib' / package / name
    if not path.exists():
        raise FileNotFoundError(f'{path} is missing: run `make setup` (colcon build) first')
    return str(path)


def param_args(params: Mapping[str, object]) -> list[str]:
    """Turn {'a': 1, 'b': True} into ['--ros-args', '-p', 'a:=1', '-p', 'b:=true']."""
    args: list[str] = []
    for key, value in params.items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            value = '[' + ','.join(repr(v) if isinstance(v, str) else str(v) for v in value) + ']'
        args += ['-p', f'{key}:={value}']
    return ['--ros-args', *args] if args else []


class NodeProcess:
    """A node run as its own process (as `ros2 run` would), logs captured to a file.

    Use as a context manager; on exit it sends SIGINT, waits, and kills if it hangs.
    """

    def __init__(self, package: str, name: str, params: Optional[Mapping[str, object]] = None,
                 extra_args: Iterable[str] = (), log_dir: Optional[Path] = None,
                 env: Optional[Mapping[str, str]] = None) -> None:
        self.cmd = [executable(package, name), *param_args(params or {}), *extra_args]
        self.log_dir = Path(log_dir or os.environ.get('FLAP_TEST_LOGS', '/tmp/flap-test-logs'))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = self.log_dir / f'{name}-{os.getpid()}-{time.monotonic_ns()}.log'
        self.env = {**os.environ, 'PYTHONUNBUFFERED': '1', **(env or {})}
        self.proc: Optional[subprocess.Popen] = None

    def start(self) -> 'NodeProcess':
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(self.cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=self.env, start_new_session=True)
        return self

    def log(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path.exists() else ''

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def send_signal(self, sig: int) -> None:
        if self.alive():
            self.proc.send_signal(sig)

    def wait(self, timeout: float) -> int:
        assert self.proc is not None
        return self.proc.wait(timeout=timeout)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> Optional[int]:
        """Ask the node to exit; kill it (and say so) if it does not in ``timeout`` s."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
                raise AssertionError(f'{self.cmd[0]} ignored signal {sig} for {timeout} s\n{self.log()}')
        self._log.close()
        return self.proc.returncode

    def __enter__(self) -> 'NodeProcess':
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def thread_nices(pid: int) -> list[int]:
    """The nice value of every thread of process ``pid`` (field 19 of /proc/pid/task/tid/stat)."""
    out = []
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/stat') as fh:
                out.append(int(fh.read().rsplit(')', 1)[1].split()[16]))
        except FileNotFoundError:       # the thread ended meanwhile
            pass
    return out


def wait_for(predicate: Callable[[], bool], timeout: float, what: str, interval: float = 0.02) -> None:
    """Poll ``predicate`` until true or fail with a message naming ``what``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(interval)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


class Probe:
    """An in-process rclpy node for tests, spun by a background thread.

    Its own rclpy Context, so several probes and the tests' processes never interfere.
    """

    def __init__(self, name: str = 'test_probe', events_executor: bool = True) -> None:
        import rclpy
        from rclpy.context import Context
        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        if events_executor:
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.context)
        else:
            from rclpy.executors import SingleThreadedExecutor
            self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # context shut down under us
                break

    def collect(self, msg_type, topic: str, qos=None, raw: bool = False) -> list:
        """Subscribe and return the live list that received messages are appended to."""
        from flap_common.ros import qos as flap_qos
        got: list = []
        self.node.create_subscription(msg_type, topic, got.append, qos or flap_qos.EVENTS, raw=raw)
        return got

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """Call a service and wait for its response (fails with the service name on timeout)."""
        client = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise AssertionError(f'service {name} did not appear within {timeout} s')
        future = client.call_async(request)
        wait_for(future.done, timeout, f'response from {name}')
        return future.result()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)

    def __enter__(self) -> 'Probe':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def have_built_workspace() -> bool:
    return (INSTALL / 'setup.bash').exists() and shutil.which('python') is not None
