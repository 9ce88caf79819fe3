"""On shutdown the launch files deactivate the actuators first (motor, then tunnel; the DAQ stays
active to measure their ramp-down), and give the recorder a SIGTERM delay beyond its drain.

launch and launch_ros are not on PyPI: without them, flap_sweep.ros.lifecycle_launch is built
against recording stand-ins of the launch API it calls (the calls and their arguments are what
is checked; test_launch_files describes the real thing on a full ROS 2 install)."""
import ast
import importlib
import importlib.util
import sys
import types
from pathlib import Path

import pytest
from lifecycle_msgs.msg import Transition

SRC = Path(__file__).resolve().parents[2] / 'src'
LAUNCH = SRC / 'flap_sweep' / 'launch'


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub_modules() -> dict:
    names = {'launch.actions': ('EmitEvent', 'LogInfo', 'RegisterEventHandler'),
             'launch.event_handlers': ('OnShutdown',), 'launch.events': (),
             'launch_ros.actions': ('LifecycleNode',), 'launch_ros.event_handlers': ('OnStateTransition',),
             'launch_ros.events.lifecycle': ('ChangeState',)}
    mods = {'launch': types.ModuleType('launch'), 'launch_ros': types.ModuleType('launch_ros'),
            'launch_ros.events': types.ModuleType('launch_ros.events')}
    for name, classes in names.items():
        mod = types.ModuleType(name)
        for cls in classes:
            setattr(mod, cls, type(cls, (_Recorded,), {}))
        mods[name] = mod
    mods['launch.events'].matches_action = lambda target: ('matches', target)
    return mods


@pytest.fixture
def lifecycle_launch(monkeypatch):
    if importlib.util.find_spec('launch_ros') is not None:
        pytest.skip('a full ROS 2 install: test_launch_files describes the real launch files')
    for name, mod in _stub_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    monkeypatch.delitem(sys.modules, 'flap_sweep.ros.lifecycle_launch', raising=False)
    module = importlib.import_module('flap_sweep.ros.lifecycle_launch')
    yield module
    sys.modules.pop('flap_sweep.ros.lifecycle_launch', None)


def test_on_shutdown_the_motor_then_the_tunnel_are_deactivated_and_not_the_daq(lifecycle_launch):
    nodes = {name: object() for name in ('daq_node', 'motor_node', 'tunnel_node')}
    actions = lifecycle_launch.shutdown_order(nodes, condition='COND')
    assert len(actions) == 1
    register = actions[0]
    assert type(register).__name__ == 'RegisterEventHandler' and register.kwargs['condition'] == 'COND'
    handler = register.args[0]
    assert type(handler).__name__ == 'OnShutdown'
    emitted = [a for a in handler.kwargs['on_shutdown'] if type(a).__name__ == 'EmitEvent']
    changes = [e.kwargs['event'] for e in emitted]
    assert [c.kwargs['lifecycle_node_matcher'] for c in changes] == [
        ('matches', nodes['motor_node']), ('matches', nodes['tunnel_node'])]
    assert {c.kwargs['transition_id'] for c in changes} == {Transition.TRANSITION_DEACTIVATE}
    assert lifecycle_launch.shutdown_order({'daq_node': object()}) == []


def _declared_default(path: Path, name: str) -> float:
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'declare'
                and len(node.args) >= 3 and getattr(node.args[1], 'value', None) == name):
            return node.args[2].value
    raise AssertionError(f'{path.name} declares no {name}')


def test_launch_gives_the_recorder_longer_than_its_drain_before_sigterm(lifecycle_launch):
    drain_s = _declared_default(SRC / 'flap_sweep' / 'flap_sweep' / 'ros' / 'recorder_node.py',
                                'shutdown_drain_s')
    assert float(lifecycle_launch.sigterm_timeout('recorder_node', 15.0)) > drain_s
    assert lifecycle_launch.sigterm_timeout('motor_node', 25.0) == '25.0'


@pytest.mark.parametrize('name', ['lab_rig.launch.py', 'sim_rig.launch.py'])
def test_both_launch_files_register_the_shutdown_order(name):
    tree = ast.parse((LAUNCH / name).read_text())
    called = {getattr(n.func, 'id', None) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    assert {'shutdown_order', 'sigterm_timeout'} <= called, f'{name} must deactivate the actuators first'
