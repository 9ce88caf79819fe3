"""Typestore: bag definitions first, package .msg files second, no rclpy and no workspace needed."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support.bagwriter import ContractBagWriter
from flap_bag.msgdefs import build_typestore, find_msg_dir, package_types
from rosbags.rosbag2 import Reader

ROOT = Path(__file__).resolve().parents[2]


def test_package_msg_files_are_found_and_parsed():
    d = find_msg_dir()
    assert d is not None and (d / 'TrialEvent.msg').exists()
    types = package_types(d)
    assert 'flap_msgs/msg/TrialEvent' in types and 'flap_msgs/msg/TrialSpec' in types


def test_bag_definitions_are_enough(tmp_path, monkeypatch):
    bag = tmp_path / 'b'
    with ContractBagWriter(bag) as w:
        w.wingbeat(10, 3, 0.25)
        w.wrench(np.array([11]), np.zeros((1, 6)))
    empty = tmp_path / 'no_msgs'
    empty.mkdir()
    monkeypatch.setenv('FLAP_MSGS_DIR', str(empty))       # no package definitions at all
    assert find_msg_dir() is None
    with Reader(bag) as r:
        store, origin = build_typestore(r.connections)
        assert origin['flap_msgs/msg/Wingbeat'] == 'bag'
        conn = next(c for c in r.connections if c.topic == '/motor/wingbeat')
        raw = next(r.messages(connections=[conn]))[2]
    msg = store.deserialize_cdr(raw, 'flap_msgs/msg/Wingbeat')
    assert msg.index == 3 and msg.period_s == 0.25


def test_core_runs_without_rclpy_or_workspace(tmp_path):
    """Import the offline analyzer with only src/ on the path (no install/, no ROS env)."""
    code = ('import sys; import flap_analysis.bagreader, flap_analysis.cli.analyze, flap_analysis.campaign;'
            'assert "rclpy" not in sys.modules, "rclpy imported"; print("ok")')
    env = {k: v for k, v in os.environ.items() if not k.startswith(('AMENT', 'COLCON', 'ROS'))}
    env['PYTHONPATH'] = os.pathsep.join(str(ROOT / 'src' / p) for p in ('flap_analysis', 'flap_bag', 'flap_common'))
    out = subprocess.run([sys.executable, '-c', code], env=env, cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'ok' in out.stdout


def test_a_bag_with_a_newer_trialspec_is_read_with_its_own_definition(tmp_path):
    """A field added to TrialSpec (allowed by the contract): the bag's definition wins."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from flap_analysis.bagreader import ContractReader
    from flap_analysis.reduction import reduce_trial
    from support.synthetic import SetTruth, campaign_trials, write_campaign

    msg_dir = find_msg_dir()
    newer = get_typestore(Stores.ROS2_JAZZY)
    types = package_types(msg_dir)
    spec_text = (msg_dir / 'TrialSpec.msg').read_text() + '\nstring operator_note\n'
    types.update(get_types_from_msg(spec_text, 'flap_msgs/msg/TrialSpec'))
    newer.register(types)
    trial = campaign_trials({('half', 4.0, 0.0): SetTruth(-0.5, 0.0)}, [0.0], SetTruth(0.0, 0.0),
                            glide_s=1.0, with_body=False)
    bag = tmp_path / 'newer'
    write_campaign(bag, trial, rate_hz=300, topics_=['/ft/wrench', '/tunnel/state'])
    # rewrite the events with the newer definition into a second bag
    from rosbags.rosbag2 import StoragePlugin, Writer
    ev = tmp_path / 'events'
    w = Writer(ev, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conn = w.add_connection('/sweep/events', 'flap_msgs/msg/TrialEvent', typestore=newer)
    T = newer.types
    s = trial[0].spec
    spec = T['flap_msgs/msg/TrialSpec'](s.trial_id, s.body_config, s.wings_attached, s.wind_speed_mps,
                                        s.frequency_hz, s.pitch_rad, s.n_wingbeats, s.duration_s, 0.0, 0.0, 0, 0,
                                        'hello')
    for k, t_ns in ((0, 100 * 10 ** 9 + 300_000_000), (1, 101 * 10 ** 9 + 300_000_000)):
        hdr = T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](t_ns // 10 ** 9, t_ns % 10 ** 9), '')
        msg = T['flap_msgs/msg/TrialEvent'](hdr, k, 'sw', spec, '', 0)
        w.write(conn, t_ns, bytes(newer.serialize_cdr(msg, 'flap_msgs/msg/TrialEvent')))
    w.close()
    reader = ContractReader([bag, ev])
    rows = [reduce_trial(win) for _, win in reader.windows()]
    assert reader.type_origin['flap_msgs/msg/TrialSpec'] == 'bag'
    assert len(rows) == 1 and rows[0].valid and rows[0].trial_id == s.trial_id
    assert rows[0].cm_le == pytest.approx(trial[0].cm_le, abs=0.01)
