"""A small process supervisor for the flap graph (pure Python, no rclpy).

It starts each node as its own process (own session, so a terminal Ctrl+C reaches only
the supervisor), logs each to ``<log_dir>/<name>.log``, waits until each is up (a regex
on its log and/or a predicate, e.g. "its topics appear"), notices when one dies, and stops
everything in a safe order: ascending ``stop_group`` (sweep first, then the motors, which
ramp their wings down, then the DAQ, analysis, the recorder last). Each group gets SIGINT
and ``stop_timeout_s``; what still runs gets SIGTERM, then SIGKILL on its whole process
group. Children also get SIGTERM from the kernel if the supervisor itself dies
(PR_SET_PDEATHSIG), so no exit path leaves a node running.

    with Supervisor(log_dir) as sup, sup.signals_raise():
        sup.start_all([ProcessSpec('recorder', [...], ready_pattern='recording '), ...])
        ...                      # sup.check() raises ProcessDied if a node died
    # leaving the block stops everything in order (also on Ctrl+C / SIGTERM / errors)
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Mapping, Optional, Sequence, TextIO

PR_SET_PDEATHSIG = 1


class StartupError(RuntimeError):
    """A process did not come up; ``name`` and ``log_tail`` say which and why."""

    def __init__(self, name: str, reason: str, log_tail: str, log_path: Path) -> None:
        super().__init__(f'{name} {reason} (log: {log_path})\n--- last lines of {name} ---\n'
                         f'{log_tail}')
        self.name, self.reason, self.log_tail, self.log_path = name, reason, log_tail, log_path


class ProcessDied(RuntimeError):
    """A supervised process exited while it should be running."""

    def __init__(self, name: str, returncode: int, log_tail: str, log_path: Path) -> None:
        super().__init__(f'{name} exited unexpectedly with code {returncode} (log: {log_path})\n'
                         f'--- last lines of {name} ---\n{log_tail}')
        self.name, self.returncode, self.log_tail, self.log_path = name, returncode, log_tail, log_path


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM reached the supervisor (``signum`` says which)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@dataclass
class ProcessSpec:
    name: str
    argv: Sequence[str]
    ready_pattern: Optional[str] = None            # regex searched in the process log
    ready_check: Optional[Callable[[], bool]] = None   # polled until true
    ready_timeout_s: float = 60.0
    stop_group: int = 0                            # lower groups are stopped first
    stop_timeout_s: float = 15.0                   # grace after SIGINT before SIGTERM/SIGKILL
    env: Optional[Mapping[str, str]] = None        # added to the supervisor's environment


@dataclass
class Managed:
    spec: ProcessSpec
    proc: subprocess.Popen
    log_path: Path
    started_at: float
    stopped: bool = False
    outcome: str = ''                              # 'exited <rc>' | 'terminated' | 'killed'

    @property
    def name(self) -> str:
        return self.spec.name

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def tail(self, lines: int = 20) -> str:
        return '\n'.join(self.log().rstrip('\n').splitlines()[-lines:])


def _pdeathsig_preexec() -> Optional[Callable[[], None]]:
    """A preexec_fn that asks the kernel to SIGTERM the child when the supervisor dies."""
    if not sys.platform.startswith('linux'):
        return None
    try:
        prctl = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()

    def preexec() -> None:
        prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent:      # parent already gone between fork and prctl
            os._exit(1)
    return preexec


class Supervisor:
    """Starts, watches and stops a set of processes; see the module docstring."""

    def __init__(self, log_dir: Path, env: Optional[Mapping[str, str]] = None,
                 out: Optional[TextIO] = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.out = out or sys.stderr
        self.processes: list[Managed] = []
        self._stopping = False
        self._lock = threading.Lock()
        self.interrupted: Optional[int] = None     # the signal that interrupted us, if any

    # -- starting -------------------------------------------------------------------------
    def start(self, spec: ProcessSpec) -> Managed:
        """Start one process (not waiting for it to be ready)."""
        if any(m.name == spec.name for m in self.processes):
            raise ValueError(f'a process named {spec.name!r} is already supervised')
        log_path = self.log_dir / f'{spec.name}.log'
        env = {**self.env, 'PYTHONUNBUFFERED': '1', **(spec.env or {})}
        with open(log_path, 'wb') as log:
            try:
                proc = subprocess.Popen(list(spec.argv), stdout=log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, env=env,
                                        start_new_session=True, preexec_fn=_pdeathsig_preexec())
            except OSError as exc:
                raise StartupError(spec.name, f'could not be started: {exc}', '', log_path) from exc
        managed = Managed(spec, proc, log_path, time.monotonic())
        with self._lock:
            self.processes.append(managed)
        return managed

    def wait_ready(self, managed: Managed, poll_s: float = 0.05) -> float:
        """Block until ``managed`` is up; return the seconds it took. Raises StartupError."""
        spec = managed.spec
        pattern = re.compile(spec.ready_pattern) if spec.ready_pattern else None
        deadline = managed.started_at + spec.ready_timeout_s
        while True:
            if not managed.alive():
                raise StartupError(managed.name, f'exited during start-up with code '
                                   f'{managed.proc.returncode}', managed.tail(), managed.log_path)
            log_ok = pattern is None or bool(pattern.search(managed.log()))
            if log_ok and (spec.ready_check is None or spec.ready_check()):
                return time.monotonic() - managed.started_at
            if time.monotonic() > deadline:
                what = []
                if pattern is not None and not log_ok:
                    what.append(f'its log never matched {spec.ready_pattern!r}')
                if log_ok and spec.ready_check is not None:
                    what.append('its readiness check never passed')
                raise StartupError(managed.name, f'did not come up within '
                                   f'{spec.ready_timeout_s:g} s: ' + '; '.join(what),
                                   managed.tail(), managed.log_path)
            time.sleep(poll_s)

    def start_all(self, specs: Sequence[ProcessSpec],
                  on_ready: Optional[Callable[[str, float], None]] = None,
                  together: bool = False) -> None:
        """Start ``specs`` in order, each after the previous is ready; ``together``: start them
        all at once and return when every one is ready (for nodes that need none of the others
        to come up: their imports then overlap on the cores)."""
        if together:
            started = [self.start(spec) for spec in specs]
            for managed in started:
                took = self.wait_ready(managed)
                if on_ready is not None:
                    on_ready(managed.name, took)
            return
        for spec in specs:
            managed = self.start(spec)
            took = self.wait_ready(managed)
            if on_ready is not None:
                on_ready(spec.name, took)

    # -- watching -------------------------------------------------------------------------
    def check(self) -> None:
        """Raise ProcessDied if a supervised process has exited on its own."""
        for m in self.processes:
            if not m.stopped and not m.alive():
                raise ProcessDied(m.name, m.proc.returncode, m.tail(), m.log_path)

    def get(self, name: str) -> Managed:
        for m in self.processes:
            if m.name == name:
                return m
        raise KeyError(name)

    # -- stopping -------------------------------------------------------------------------
    def _signal_group(self, m: Managed, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(m.proc.pid, sig)

    def stop_all(self) -> dict[str, str]:
        """Stop every process, group by group; return name -> outcome. Never raises."""
        with self._lock:
            if self._stopping:
                return {m.name: m.outcome for m in self.processes}
            self._stopping = True
        try:
            groups = sorted({m.spec.stop_group for m in self.processes})
            for group in groups:
                members = [m for m in self.processes if m.spec.stop_group == group and not m.stopped]
                self._stop_group(members)
        finally:
            for m in self.processes:          # belt and braces: nothing may survive
                if m.proc.poll() is None:
                    self._signal_group(m, signal.SIGKILL)
                    with contextlib.suppress(subprocess.TimeoutExpired):
                        m.proc.wait(timeout=5)
                    m.outcome = m.outcome or 'killed'
                self._signal_group(m, signal.SIGKILL)   # stray children of an exited node
                m.stopped = True
            self._stopping = False
        return {m.name: m.outcome for m in self.processes}

    def _stop_group(self, members: list[Managed]) -> None:
        for m in members:
            if m.alive():
                m.proc.send_signal(signal.SIGINT)
            else:
                m.outcome = f'had exited ({m.proc.returncode})'
        deadline = time.monotonic() + max((m.spec.stop_timeout_s for m in members), default=0)
        self._wait(members, deadline)
        late = [m for m in members if m.alive()]
        for m in late:
            self._say(f'[supervisor] {m.name} did not stop within {m.spec.stop_timeout_s:g} s '
                      f'of SIGINT: sending SIGTERM')
            self._signal_group(m, signal.SIGTERM)
        self._wait(late, time.monotonic() + 3.0)
        for m in late:
            if m.alive():
                self._say(f'[supervisor] {m.name} ignored SIGTERM: killing it')
                self._signal_group(m, signal.SIGKILL)
                with contextlib.suppress(subprocess.TimeoutExpired):
                    m.proc.wait(timeout=5)
                m.outcome = 'killed'
            else:
                m.outcome = 'terminated'
        for m in members:
            if not m.outcome:
                m.outcome = f'exited {m.proc.returncode}'
            m.stopped = True

    def _say(self, text: str) -> None:
        """Report on ``out``; a vanished terminal (SIGHUP, closed pipe) must not stop the stop."""
        try:
            print(text, file=self.out, flush=True)
        except (OSError, ValueError):
            pass

    @staticmethod
    def _wait(members: list[Managed], deadline: float) -> None:
        while any(m.alive() for m in members) and time.monotonic() < deadline:
            time.sleep(0.05)

    # -- signals and context ----------------------------------------------------------------
    @contextlib.contextmanager
    def signals_raise(self) -> Iterator[None]:
        """While active, SIGINT/SIGTERM/SIGHUP raise Interrupted in the main thread (once: during the
        ordered stop further signals are reported and ignored, the timeouts bound the stop)."""
        def handler(signum, _frame):
            if self._stopping or self.interrupted is not None:
                self._say(f'[supervisor] {signal.Signals(signum).name}: already stopping '
                          'safely, please wait')
                return
            self.interrupted = signum
            raise Interrupted(signum)
        previous = {s: signal.signal(s, handler)
                    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
        try:
            yield
        finally:
            self.stop_all()
            for s, h in previous.items():
                signal.signal(s, h)

    def __enter__(self) -> 'Supervisor':
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()

    def running(self) -> list[str]:
        return [m.name for m in self.processes if m.alive()]
