"""The sim rig as the lab runs it, each node its own process, for fault injection.

``FaultRig(tmp)`` starts tunnel_node, motor_node, daq_node, recorder_node and sweep_node (each
restartable, ``kill9(name)`` is a real SIGKILL), a probe that hears /sweep/status,
/tunnel/state and /motor/state, and runs plans with the ``flap-sweep`` command line. After the
sweep: ``analyze()`` runs flap-analyze on the bag, ``journal()`` reads the journal, and
``window_samples_ok`` checks from the bag itself that a window has all its samples.
"""
from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Optional

from rosproc import NodeProcess, Probe, wait_for

WATCHDOG_S = 1.0
SAMPLE_RATE_HZ = 1000.0

PLAN = textwrap.dedent("""
    name: {name}
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [4.0]
    frequencies_hz: [4.0]
    angles_deg: [-4, 0, 4]
    n_wingbeats: 6
    gliding_window_s: 0.5
    order: [body_config, wings, angle, wind_speed, frequency]
    spin_down_between_trials: false
    wind_off_at_end: true
    settle: {{wind_s: 0.3, pitch_s: 0.2, wingbeat_s: 0.3, tare_s: 0.3, resume_s: 1.0, rig_change_s: 0.1}}
    tare: {{when: new_angle, post_trial: false}}
    suspenders: {{sensor_stale_s: 5.0, max_trips_per_trial: 5}}
    estimate: {{wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
                tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}}
    """)
N_TRIALS = 3


def node_specs(out: Path, sample_rate_hz: float = SAMPLE_RATE_HZ) -> dict[str, tuple[str, str, dict, str]]:
    """name -> (package, executable, parameters, ready line pattern); 'analysis' (the live
    analysis, as the demo runs it) is started only when asked for by name."""
    return {
        'tunnel': ('flap_motor', 'tunnel_node', {'sim.tau_s': 0.2}, r'tunnel_node ready'),
        'motor': ('flap_motor', 'motor_node', {'acceleration_hzps': 10.0, 'pitch_rate_degps': 30.0,
                                               'pitch_settle_s': 0.1, 'watchdog_timeout_s': WATCHDOG_S},
                  r'motor_node ready'),
        'daq': ('flap_daq', 'daq_node', {'sample_rate_hz': sample_rate_hz, 'block_rate_hz': 20.0,
                                         'tare_samples': 200}, r'backend streaming'),
        'recorder': ('flap_sweep', 'recorder_node', {'bag_path': str(out / 'bag'), 'roll_delay_s': 0.3,
                                                     'flush_period_s': 0.5}, r'recording \d+ topics'),
        'sweep': ('flap_sweep', 'sweep_node', {'journal_dir': str(out), 'startup_timeout_s': 60.0,
                                               'recorder_confirm': 'required', 'recorder_timeout_s': 10.0,
                                               'make_safe_timeout_s': 90.0},
                  r'sweep_node ready'),
        'analysis': ('flap_analysis', 'analysis_node', {'input': 'block'}, r'analysis_node: input'),
    }


DEFAULT_NODES = ('tunnel', 'motor', 'daq', 'recorder', 'sweep')


class FaultRig:
    def __init__(self, out: Path, sample_rate_hz: float = SAMPLE_RATE_HZ,
                 nodes: tuple[str, ...] = DEFAULT_NODES) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.sample_rate_hz = sample_rate_hz
        self.nodes = nodes
        self.specs = node_specs(self.out, sample_rate_hz)
        self.procs: dict[str, NodeProcess] = {}
        self.old: list[NodeProcess] = []
        self.probe: Optional[Probe] = None

    # -- processes ------------------------------------------------------------------------
    def start(self, *names: str) -> None:
        names = names or self.nodes
        for name in names:
            package, exe, params, _ = self.specs[name]
            self.procs[name] = NodeProcess(package, exe, params, log_dir=self.out / 'logs').start()
        for name in names:
            pattern = self.specs[name][3]
            proc = self.procs[name]
            wait_for(lambda: re.search(pattern, proc.log()) or not proc.alive(), 120,
                     f'{name} to start')
            assert proc.alive(), f'{name} exited at start:\n{proc.log()[-3000:]}'

    def kill9(self, name: str) -> None:
        proc = self.procs.pop(name)
        os.killpg(proc.proc.pid, signal.SIGKILL)
        proc.proc.wait(timeout=20)
        self.old.append(proc)

    def logs(self) -> str:
        return '\n'.join(f'===== {n}\n{p.log()[-4000:]}' for n, p in
                         list(self.procs.items()) + [(f'(killed) {p.cmd[0]}', p) for p in self.old])

    def __enter__(self) -> 'FaultRig':
        try:
            self.start()
            from flap_msgs.msg import SweepStatus, TunnelState, WingState
            from flap_common.ros import qos
            self.probe = Probe('fault_probe', events_executor=False)
            self.status = self.probe.collect(SweepStatus, '/sweep/status', qos.LATCHED)
            self.tunnel = self.probe.collect(TunnelState, '/tunnel/state', qos.STATE)
            self.motor = self.probe.collect(WingState, '/motor/state', qos.STATE)
            wait_for(lambda: self.motor and self.tunnel, 60, '/motor/state and /tunnel/state')
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self.probe is not None:
            self.probe.close()
            self.probe = None
        errors = []
        for name in ('sweep', 'analysis', 'motor', 'tunnel', 'daq', 'recorder'):
            proc = self.procs.pop(name, None)
            if proc is not None:
                try:
                    proc.stop(timeout=30)
                except AssertionError as err:
                    errors.append(str(err)[:500])
        for proc in self.old:
            if proc._log and not proc._log.closed:
                proc._log.close()
        assert not errors, errors

    # -- the sweep ------------------------------------------------------------------------
    def plan_file(self, name: str) -> Path:
        path = self.out / f'{name}.yaml'
        path.write_text(PLAN.format(name=name))
        return path

    def flap_sweep(self, plan: Path, resume: bool = False) -> subprocess.Popen:
        """`flap-sweep PLAN [--resume]` in the background; its output goes to a log file."""
        log = open(self.out / f'flap-sweep-{time.monotonic_ns()}.log', 'w')
        cmd = [sys.executable, '-u', '-m', 'flap_sweep.ros.sweep_client', str(plan)]
        if resume:
            cmd.append('--resume')
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        proc.log_path = log.name
        log.close()
        return proc

    @staticmethod
    def output(proc: subprocess.Popen) -> str:
        return Path(proc.log_path).read_text(errors='replace')

    def finish(self, proc: subprocess.Popen, timeout: float = 400.0) -> int:
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
            raise AssertionError(f'flap-sweep did not finish within {timeout} s:\n{self.output(proc)}\n'
                                 + self.logs())

    def wait_state(self, trial_index: int, state: str, timeout: float = 180.0) -> None:
        def there() -> bool:
            s = self.status[-1] if self.status else None
            return s is not None and s.trial_index == trial_index and s.state == state
        wait_for(there, timeout, f'/sweep/status {state} in trial {trial_index + 1}')

    # -- afterwards -----------------------------------------------------------------------
    def at_rest(self, timeout: float = 60.0) -> None:
        """The fan and the wings stand still (fresh states)."""
        def still() -> bool:
            if not (self.tunnel and self.motor):
                return False
            t, m = self.tunnel[-1], self.motor[-1]
            return (t.wind_speed_setpoint_mps == 0.0 and abs(t.wind_speed_mps) < 0.05
                    and m.frequency_hz == 0.0 and m.mode == 0)
        n_t, n_m = len(self.tunnel), len(self.motor)
        wait_for(lambda: len(self.tunnel) > n_t and len(self.motor) > n_m, 30, 'fresh rig states')
        wait_for(still, timeout, 'the fan and the wings to stand still')

    def stop_recorder(self) -> None:
        self.procs.pop('recorder').stop(timeout=30)

    def analyze(self) -> list[dict]:
        res = self.out / 'res'
        proc = subprocess.run([sys.executable, '-m', 'flap_analysis.cli.analyze', str(self.out / 'bag'),
                               '--out', str(res), '--no-figures'], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout
        with open(res / 'trials.csv', newline='') as fh:
            return list(csv.DictReader(fh))

    def journal(self, sweep_id: str) -> list[dict]:
        from flap_sweep.journal import read_journal
        records, warnings = read_journal(self.out / f'{sweep_id}.journal.jsonl')
        assert not warnings, warnings
        return records

    def sample_stamps(self) -> list[int]:
        """Header stamps of every /ft/wrench sample in the bag, sorted."""
        from rosbags.rosbag2 import Reader
        from flap_bag.segments import header_stamp_ns
        stamps = []
        with Reader(self.out / 'bag') as reader:
            conns = [c for c in reader.connections if c.topic == '/ft/wrench']
            for _, _, raw in reader.messages(connections=conns):
                stamps.append(header_stamp_ns(raw))
        return sorted(stamps)


def window_samples_ok(stamps: list[int], start_ns: int, end_ns: int, max_gap_periods: float = 5.0,
                      sample_rate_hz: float = SAMPLE_RATE_HZ) -> str:
    """'' if the bag's samples cover [start, end] without a gap over the tolerance, else why."""
    import bisect
    period = 1e9 / sample_rate_hz
    i, j = bisect.bisect_left(stamps, start_ns), bisect.bisect_right(stamps, end_ns)
    inside = stamps[max(i - 1, 0):j + 1]
    if len(inside) < 2:
        return 'no samples'
    if inside[0] > start_ns + max_gap_periods * period or inside[-1] < end_ns - max_gap_periods * period:
        return f'samples span only {inside[0]}..{inside[-1]}'
    worst = max(b - a for a, b in zip(inside, inside[1:]))
    return f'gap of {worst / 1e9:.4f} s' if worst > max_gap_periods * period else ''


def window_count_problem(stamps: list[int], start_ns: int, end_ns: int, sample_rate_hz: float) -> str:
    """'' if the bag holds exactly the samples acquired over [start, end]: each stamp once, one
    sample period apart (no gap, no repeat), from within a period of START to within a period
    of END; else what is wrong."""
    import bisect
    period = 1e9 / sample_rate_hz
    i, j = bisect.bisect_left(stamps, start_ns), bisect.bisect_right(stamps, end_ns)
    inside = stamps[i:j]
    if len(inside) < 2:
        return f'{len(inside)} samples in the window'
    if inside[0] - start_ns > period or end_ns - inside[-1] > period:
        return f'samples span only {inside[0] - start_ns} ns .. {end_ns - inside[-1]} ns short of the window'
    steps = [b - a for a, b in zip(inside, inside[1:])]
    if min(steps) < 0.5 * period:
        return f'a sample is recorded twice (step {min(steps)} ns)'
    acquired = round((inside[-1] - inside[0]) / period) + 1
    if len(inside) != acquired:
        return f'{acquired - len(inside)} of the {acquired} samples acquired over the window are missing'
    return ''
