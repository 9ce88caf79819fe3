"""The sensor mounting belongs to the rig's configuration (issue 25): sweep_node puts
rig.sensor_rpy_rad into /rig/description; a plan's rig: sensor_rpy_rad overrides it, with a
warning. Against the real sim rig nodes, as test_sweep_node."""
import time

import pytest

from rosproc import NodeProcess, wait_for
from test_sweep_node import plan_yaml, rig  # noqa: F401  (the module's sim rig fixture)

from flap_msgs.msg import RigDescription  # noqa: E402
from flap_common.ros import qos  # noqa: E402
from flap_sweep.ros.sweep_client import run_sweep  # noqa: E402

CONFIGURED = [0.0, 0.0, 3.5]


def run_plan(probe, tmp_path, name, extra=''):
    plan_file = tmp_path / f'{name}.yaml'
    plan_file.write_text(plan_yaml(name, wings='[false]', freqs='[0]') + extra)
    with NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path), 'startup_timeout_s': 30.0,
                                                  'rig.sensor_rpy_rad': CONFIGURED}) as sweep:
        wait_for(lambda: probe.node.count_publishers('/sweep/events') >= 1, 30, 'the /sweep/events publisher')
        time.sleep(0.5)
        result = run_sweep(plan_path=str(plan_file), timeout_s=150)
        assert result.success, result.message + '\n' + sweep.log()[-3000:]
        rigdesc = probe.collect(RigDescription, '/rig/description', qos.LATCHED)
        wait_for(lambda: rigdesc, 10, 'latched /rig/description')
    return list(rigdesc[-1].sensor_rpy_rad), sweep.log()


def test_mounting_from_the_rig_configuration_and_a_plan_override_warns(rig, tmp_path):  # noqa: F811
    probe, _, _ = rig
    rpy, log = run_plan(probe, tmp_path, 'configured')
    assert rpy == pytest.approx(CONFIGURED) and 'overrides' not in log
    rpy, log = run_plan(probe, tmp_path, 'override', 'rig: {sensor_rpy_rad: [0.0, 0.0, 1.0]}\n')
    assert rpy == pytest.approx([0.0, 0.0, 1.0])
    assert "the plan's rig.sensor_rpy_rad [0.0, 0.0, 1.0] overrides the rig configuration's" in log, log
