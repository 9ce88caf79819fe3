"""Every ROS name a node uses resolves in the node's namespace (issue 13 §6), except the global
/diagnostics, so two rigs share a domain under /rig1 and /rig2. Checked on the source (AST),
so a new absolute name cannot slip in."""
import ast
from pathlib import Path

import pytest

from flap_common import topics

ROOT = Path(__file__).resolve().parents[2]
NODE_FILES = sorted(ROOT.glob('src/*/*/ros/*.py'))

# call -> index of its name argument (positional) and the keyword it may be given as
NAME_ARG = {'create_publisher': (1, 'topic'), 'create_subscription': (1, 'topic'),
            'create_service': (1, 'srv_name'), 'create_client': (1, 'srv_name'),
            'subscribe': (1, 'topic'),   # flap_common.ros.inbox.Inbox.subscribe
            'ActionServer': (2, 'action_name'), 'ActionClient': (2, 'action_name'),
            'count_publishers': (0, 'topic_name'), 'count_subscribers': (0, 'topic_name'),
            'get_publishers_info_by_topic': (0, 'topic_name'),
            'get_subscriptions_info_by_topic': (0, 'topic_name')}
GLOBAL = {'DIAGNOSTICS'}          # topics.DIAGNOSTICS: the one absolute name (ROS convention)


def _callee(node: ast.Call) -> str:
    f = node.func
    return f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ''


def _name_ok(expr: ast.expr) -> bool:
    if isinstance(expr, ast.Call) and _callee(expr) == 'relative':
        return True                                       # topics.relative(topics.FT_WRENCH)
    if isinstance(expr, ast.Constant) and isinstance(expr.value, str):
        return not expr.value.startswith('/')             # 'sweep_node/get_parameters', '~/tare'
    if isinstance(expr, ast.JoinedStr):                   # f'{self.daq_node}/tare'
        first = expr.values[0] if expr.values else None
        return not (isinstance(first, ast.Constant) and str(first.value).startswith('/'))
    if isinstance(expr, ast.Attribute):
        return expr.attr in GLOBAL
    if isinstance(expr, ast.Name):
        return expr.id in GLOBAL
    return False


def absolute_names(source: str, filename: str = '<src>') -> list[str]:
    """Each ROS entity created (or looked up) with a name that is not namespace-relative."""
    bad = []
    for node in ast.walk(ast.parse(source, filename)):
        if not isinstance(node, ast.Call) or _callee(node) not in NAME_ARG:
            continue
        index, keyword = NAME_ARG[_callee(node)]
        arg = next((k.value for k in node.keywords if k.arg == keyword), None)
        if arg is None and len(node.args) > index:
            arg = node.args[index]
        if arg is not None and not _name_ok(arg):
            bad.append(f'{filename}:{node.lineno}: {_callee(node)}({ast.unparse(arg)})')
    return bad


def test_the_node_files_are_found():
    names = {p.name for p in NODE_FILES}
    assert {'daq_node.py', 'motor_node.py', 'sweep_node.py', 'recorder_node.py',
            'sweep_client.py', 'diagnostics.py'} <= names, names


def test_no_node_uses_an_absolute_name_but_diagnostics():
    bad = [b for p in NODE_FILES for b in absolute_names(p.read_text(), str(p.relative_to(ROOT)))]
    assert not bad, ('absolute ROS names defeat namespaces (two rigs on one domain); wrap them in '
                     'flap_common.topics.relative(...):\n' + '\n'.join(bad))


@pytest.mark.parametrize('code', [
    "node.create_publisher(M, topics.FT_WRENCH, 10)",
    "node.create_subscription(M, '/ft/wrench', cb, 10)",
    "node.create_client(S, f'/{name}/set_parameters')",
    "ActionClient(node, RunSweep, topics.SWEEP_RUN)",
    "node.create_service(S, srv_name=SWEEP_PAUSE, callback=cb)",
    "node.count_publishers(topic)",
])
def test_the_check_catches_absolute_names(code):
    assert absolute_names(code), code


@pytest.mark.parametrize('code', [
    "node.create_publisher(M, topics.relative(topics.FT_WRENCH), 10)",
    "node.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)",
    "node.create_service(S, '~/tare', cb)",
    "node.create_client(S, f'{name}/set_parameters')",
    "ActionServer(node, RunSweep, T.relative(T.SWEEP_RUN), execute)",
])
def test_the_check_accepts_relative_names(code):
    assert not absolute_names(code), code


def test_relative_and_contract_names():
    assert topics.relative(topics.FT_WRENCH) == 'ft/wrench'
    assert topics.relative(topics.DIAGNOSTICS) == '/diagnostics'
    assert topics.relative('ft/wrench') == 'ft/wrench'
    assert topics.contract_name('/rig1/ft/wrench', '/rig1') == '/ft/wrench'
    assert topics.contract_name('/ft/wrench', '/') == '/ft/wrench'
    assert topics.contract_name('/diagnostics', '/rig1') == '/diagnostics'
    assert topics.contract_name('/rig10/ft/wrench', '/rig1') == '/rig10/ft/wrench'


def test_relative_names_resolve_to_the_contract_at_the_root_and_under_a_namespace():
    from rclpy.expand_topic_name import expand_topic_name
    contract = [v for k, v in vars(topics).items() if k.isupper() and isinstance(v, str)
                and v.startswith('/')]
    assert len(contract) > 20
    for name in contract:
        assert expand_topic_name(topics.relative(name), 'n', '/') == name
        expected = name if name in topics.GLOBAL_NAMES else '/rig1' + name
        assert expand_topic_name(topics.relative(name), 'n', '/rig1') == expected
