"""The launch files name only executables, packages and parameter files that exist; where
launch_ros is installed (a full ROS 2 install), they import and describe."""
import ast
import importlib.util
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'
LAUNCH = sorted((SRC / 'flap_sweep' / 'launch').glob('*.launch.py'))


def _console_scripts(package: str) -> set[str]:
    text = (SRC / package / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = [\w.]+:\w+'", text))


def _literal(tree: ast.AST, name: str):
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == name for t in node.targets):
            return node.value
    return None


def test_both_launch_files_exist():
    assert {p.name for p in LAUNCH} == {'sim_rig.launch.py', 'lab_rig.launch.py'}


def test_sim_rig_launches_the_demo_graph_and_every_executable_exists(tmp_path):
    from flap_sweep.sim_graph import sim_rig
    nodes = sim_rig(tmp_path)
    assert {n.executable for n in nodes} >= {'daq_node', 'motor_node', 'tunnel_node', 'recorder_node',
                                             'analysis_node', 'sweep_node'}
    for n in nodes:
        assert n.executable in _console_scripts(n.package), f'{n.package} has no executable {n.executable}'
    assert 'sim_rig(' in (SRC / 'flap_sweep' / 'launch' / 'sim_rig.launch.py').read_text()


def test_lab_rig_names_existing_executables_and_its_parameter_file():
    path = SRC / 'flap_sweep' / 'launch' / 'lab_rig.launch.py'
    tree = ast.parse(path.read_text())
    table = ast.literal_eval(_literal(tree, 'LAB_NODES'))
    for package, executable, _extra in table:
        assert executable in _console_scripts(package), f'{package} has no executable {executable}'
    params = SRC / 'flap_sweep' / 'config' / 'lab_rig.yaml'
    assert params.is_file(), 'lab_rig.launch.py names config/lab_rig.yaml, which flap_sweep must ship'
    assert "glob.glob('config/*.yaml')" in (SRC / 'flap_sweep' / 'setup.py').read_text()
    assert "glob.glob('launch/*.launch.py')" in (SRC / 'flap_sweep' / 'setup.py').read_text()


def _flatten(params: dict, prefix: str = '') -> dict:
    """ROS 2 parameter files may nest: {'abb': {'host': x}} is the parameter 'abb.host'."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def test_lab_parameter_file_sets_only_parameters_the_nodes_declare():
    """A typo in the parameter file would be silently ignored by the node: catch it here."""
    data = yaml.safe_load((SRC / 'flap_sweep' / 'config' / 'lab_rig.yaml').read_text())
    sources = {'daq_node': 'flap_daq', 'motor_node': 'flap_motor', 'tunnel_node': 'flap_motor',
               'recorder_node': 'flap_sweep', 'analysis_node': 'flap_analysis', 'sweep_node': 'flap_sweep',
               # '/**': the rig's own configuration (the mounting), declared by flap_common.ros.rig_model
               '**': 'flap_common'}
    for key, section in data.items():
        node = key.rpartition('/')[2]       # '/**/daq_node': any namespace
        assert node in sources, f'lab_rig.yaml: unknown node {node!r}'
        params = _flatten(section['ros__parameters'])
        text = ''.join(p.read_text() for p in (SRC / sources[node] / sources[node]).rglob('*.py'))
        for key in params:
            prefix, _, leaf = key.rpartition('.')
            # declared by its full name, or in a table under f'{prefix}.{{k}}' with the leaf as key
            declared = f"'{key}'" in text or (prefix and f"f'{prefix}.{{" in text and f"'{leaf}'" in text)
            assert declared, f'lab_rig.yaml: {node} declares no parameter {key!r}'


@pytest.mark.skipif(importlib.util.find_spec('launch_ros') is None,
                    reason='launch_ros is not on PyPI: runs on a full ROS 2 install')
@pytest.mark.parametrize('path', LAUNCH, ids=lambda p: p.name)
def test_launch_file_imports_and_describes(path):
    from launch import LaunchIntrospector
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = LaunchIntrospector().format_launch_description(module.generate_launch_description())
    assert 'out' in text
