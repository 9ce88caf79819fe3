"""Typestore: bag definitions first, package .msg files second, no rclpy and no workspace needed."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from flap_analysis.bagwriter import ContractBagWriter
from flap_analysis.msgdefs import build_typestore, find_msg_dir, package_types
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
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT / 'src' / 'flap_analysis'), str(ROOT / 'src' / 'flap_common')])
    out = subprocess.run([sys.executable, '-c', code], env=env, cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'ok' in out.stdout
