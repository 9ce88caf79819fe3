"""Both launch files keep discovery on this host unless told otherwise (issue 24: the lab
launch used the Jazzy default, the whole subnet, so any host there could steer the rig)."""
import ast
import importlib.util
from pathlib import Path

import pytest

LAUNCH = Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'launch'


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', None) == name]


def test_the_lab_launch_defaults_to_localhost_discovery():
    tree = ast.parse((LAUNCH / 'lab_rig.launch.py').read_text())
    table = next(ast.literal_eval(n.value) for n in ast.walk(tree) if isinstance(n, ast.Assign)
                 and any(getattr(t, 'id', None) == 'DISCOVERY' for t in n.targets))
    assert table['discovery_range'] == ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    assert table['static_peers'] == ('ROS_STATIC_PEERS', '')
    assert _calls(tree, 'SetEnvironmentVariable'), 'the nodes must get the variables'


def test_the_sim_launch_defaults_to_localhost_discovery():
    tree = ast.parse((LAUNCH / 'sim_rig.launch.py').read_text())
    args = {c.args[0].value: next((k.value.value for k in c.keywords if k.arg == 'default_value'), None)
            for c in _calls(tree, 'DeclareLaunchArgument')}
    assert args['discovery_range'] == 'LOCALHOST'
    env = [c.args[0].value for c in _calls(tree, 'SetEnvironmentVariable')]
    assert env == ['ROS_AUTOMATIC_DISCOVERY_RANGE']


@pytest.mark.skipif(importlib.util.find_spec('launch_ros') is None, reason='needs a full ROS 2 install')
def test_the_lab_launch_sets_the_variables_for_its_nodes():
    from launch.actions import SetEnvironmentVariable
    spec = importlib.util.spec_from_file_location('lab_rig_launch', LAUNCH / 'lab_rig.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert sum(isinstance(a, SetEnvironmentVariable) for a in description.entities) == 2
