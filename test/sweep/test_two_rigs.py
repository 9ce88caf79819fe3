"""Two rigs on one ROS domain (issue 13 §6): two sim graphs, /rig1 and /rig2, run side by side
as real processes (flap-demo --namespace, one supervisor each) on this session's isolated
domain, each a tiny plan of its own, without crosstalk: each sweep completes its own plan,
each bag holds only its own rig's trials and samples under the contract names (so the
offline reader takes it unchanged) and names its namespace, the topics are /rig1/... and
/rig2/..., and the shared /diagnostics tells the rigs apart.

The root namespace (today's names) is what every other node test runs."""
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import yaml

from rosproc import Probe, wait_for

PLAN = """
name: {name}
body_configs: [half]
wings: [true]
wind_speeds_mps: [{wind}]
frequencies_hz: [0]
angles_deg: {angles}
n_wingbeats: 4
gliding_window_s: 0.5
order: [body_config, wings, angle, wind_speed, frequency]
spin_down_between_trials: false
settle: {{wind_s: 0.3, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.1, resume_s: 0.5, rig_change_s: 0.2}}
tare: {{when: new_angle, post_trial: false}}
suspenders: {{sensor_stale_s: 10.0, max_trips_per_trial: 5}}   # tolerate a loaded test machine
"""
RIGS = {'rig1': {'wind': 4.0, 'angles': [-6, 6]}, 'rig2': {'wind': 5.0, 'angles': [3]}}
SAMPLE_RATE_HZ = 2000.0      # the 9 kHz default times two graphs is too much for a shared CI box


def _pids(text: str) -> list[int]:
    return [int(p) for p in re.findall(r'^\s+\w+\s+up \(.*pid (\d+)\)', text, re.M)]


def _running(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().split(')')[-1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


def _bag(bag: Path):
    """(topic names, TrialEvents as (event, trial_id), number of /ft/wrench samples, custom_data)."""
    from rosbags.highlevel import AnyReader
    from flap_bag.msgdefs import build_typestore
    store, _ = build_typestore()
    events, n_wrench = [], 0
    with AnyReader([bag], default_typestore=store) as reader:
        topics = {c.topic for c in reader.connections}
        for conn, _t, raw in reader.messages():
            if conn.topic == '/sweep/events':
                msg = reader.deserialize(raw, conn.msgtype)
                events.append((msg.event, msg.spec.trial_id))
            elif conn.topic == '/ft/wrench':
                n_wrench += 1
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return topics, events, n_wrench, info.get('custom_data') or {}


def _plan_trial_ids(plan_path: Path) -> set[str]:
    from flap_sweep.plan import load_plan
    from flap_sweep.trials import expand
    return {t.trial_id for t in expand(load_plan(str(plan_path)))}


def test_two_namespaced_rigs_share_a_domain_without_crosstalk(tmp_path):
    procs, logs = {}, {}
    try:
        for ns, rig in RIGS.items():
            plan = tmp_path / f'{ns}.yaml'
            plan.write_text(PLAN.format(name=f'plan_{ns}', wind=rig['wind'], angles=rig['angles']))
            logs[ns] = tmp_path / f'{ns}.out'
            procs[ns] = subprocess.Popen(
                [sys.executable, '-u', '-m', 'flap_sweep.cli.demo', '--namespace', f'/{ns}',
                 '--plan', str(plan), '--out', str(tmp_path / ns), '--no-analysis',
                 '--param', f'daq.sample_rate_hz={SAMPLE_RATE_HZ}', '--param', 'foxglove.port=0',
                 '--param', 'tunnel.sim.tau_s=0.1', '--param', 'motor.pitch_rate_degps=30.0',
                 # two whole graphs on two shared cores starve a recorder by tens of seconds
                 # (seen in CI: both confirmed 20-44 s after END, and the sweeps redid every
                 # trial); the redo is right, but this test is about names, not load
                 '--param', 'sweep.recorder_timeout_s=90.0'],
                cwd=tmp_path, stdout=open(logs[ns], 'w'), stderr=subprocess.STDOUT,
                env={**os.environ}, start_new_session=True)
        text = lambda ns: logs[ns].read_text()   # noqa: E731

        # while both run: each rig's names are under its namespace, nothing at the root
        with Probe('two_rigs_probe') as probe:
            from diagnostic_msgs.msg import DiagnosticArray
            diags = probe.collect(DiagnosticArray, '/diagnostics')

            def names():
                return {n for n, _ in probe.node.get_topic_names_and_types()}

            def services():
                return {n for n, _ in probe.node.get_service_names_and_types()}
            wanted = {'/rig1/ft/wrench', '/rig2/ft/wrench', '/rig1/sweep/events', '/rig2/sweep/events',
                      '/rig1/rig/description', '/rig2/rig/description'}
            wanted_srv = {f'/{ns}/{name}' for ns in RIGS for name in (
                'motor/set_pitch', 'tunnel/set_wind_speed', 'daq_node/tare', 'daq_node/set_parameters',
                'sweep_node/get_parameters', 'sweep/run/_action/send_goal')}
            wait_for(lambda: (wanted <= names() and wanted_srv <= services())
                     or any(p.poll() is not None for p in procs.values()),
                     240, 'the topics and services of both rigs')
            assert wanted <= names(), (sorted(names()), text('rig1'), text('rig2'))
            assert wanted_srv <= services(), (sorted(services()), text('rig1'), text('rig2'))
            assert not {'/ft/wrench', '/sweep/events', '/motor/state'} & names(), 'a rig at the root'
            assert not {'/daq_node/tare', '/motor/set_pitch'} & services(), 'a rig at the root'

            def statuses():
                return [s for a in list(diags) for s in a.status]
            wait_for(lambda: {s.name.split('/')[0] for s in statuses()} >= {'rig1', 'rig2'}, 60,
                     'diagnostics of both rigs on the shared /diagnostics')
            for s in statuses():
                ns = s.name.split('/')[0]
                assert ns in RIGS and s.hardware_id.startswith(f'{ns}/'), (s.name, s.hardware_id)

        for ns, proc in procs.items():
            assert proc.wait(timeout=420) == 0, text(ns)
    finally:
        for proc in procs.values():          # a failed assertion must not leave a graph running
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=120)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(timeout=10)
        for ns in logs:
            for pid in _pids(logs[ns].read_text()):
                if _running(pid):
                    os.kill(pid, signal.SIGKILL)

    for ns, rig in RIGS.items():
        out = text(ns)
        own = _plan_trial_ids(tmp_path / f'{ns}.yaml')
        n = len(own)
        assert 'sweep complete' in out and f'{n}/{n} trials' in out, out
        topics, events, n_wrench, custom = _bag(tmp_path / ns / 'bag')
        assert not [t for t in topics if t.startswith(('/rig1/', '/rig2/'))], \
            f'{ns}: namespaced names in the bag: {topics}'
        assert {'/ft/wrench', '/sweep/events', '/rig/description', '/tunnel/state'} <= topics, topics
        assert custom.get('flap.namespace') == f'/{ns}', custom
        assert {tid for _e, tid in events} == own, f'{ns}: events of another rig in its bag: {events}'
        assert n_wrench > 0
        from flap_analysis.bagreader import ContractReader
        windows = [w for _src, w in ContractReader([tmp_path / ns / 'bag']).windows()]
        assert {w.spec.trial_id for w in windows} == own
        assert all(abs(w.spec.wind_speed_mps - rig['wind']) < 1e-9 for w in windows)
