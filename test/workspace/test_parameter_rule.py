"""Parameters mean what they say (issue 25): every node parameter is read-only, or its node
applies a change at once in a set-parameters handler. Checked on the source (AST) of every node
file, so a writable parameter without a handler cannot slip in: rclpy would answer success to
`ros2 param set` and nothing would change."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NODE_FILES = sorted(p for p in ROOT.glob('src/*/*/ros/*.py') if p.name != 'params.py')


def _callee(node: ast.Call) -> str:
    f = node.func
    return f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ''


def _writable_declarations(tree: ast.AST) -> list[int]:
    """Lines of declare(...) calls that may make a parameter writable: read_only given as
    anything but the literal True (the default of flap_common.ros.params.declare is True)."""
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and _callee(node) == 'declare':
            for kw in node.keywords:
                if kw.arg == 'read_only' and not (isinstance(kw.value, ast.Constant)
                                                  and kw.value.value is True):
                    lines.append(node.lineno)
    return lines


@pytest.mark.parametrize('path', NODE_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_parameters_go_through_declare(path):
    """declare_parameter(s) is called only by flap_common.ros.params.declare, which sets the
    descriptor, the range and read-only by default."""
    tree = ast.parse(path.read_text(), str(path))
    direct = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Call)
              and _callee(n) in ('declare_parameter', 'declare_parameters')]
    assert not direct, (f'{path.name}:{direct}: declare parameters with '
                        'flap_common.ros.params.declare (descriptor, range, read-only default)')


@pytest.mark.parametrize('path', NODE_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_writable_parameter_has_a_set_handler(path):
    tree = ast.parse(path.read_text(), str(path))
    writable = _writable_declarations(tree)
    handlers = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and _callee(n) == 'add_on_set_parameters_callback']
    assert not writable or handlers, (
        f'{path.name}: lines {writable} declare writable parameters but the node registers no '
        'add_on_set_parameters_callback: apply the change there, or declare them read-only')


@pytest.mark.parametrize('path', NODE_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_set_handler_names_each_writable_parameter(path):
    """A writable parameter declared by its literal name is handled by name: the name appears
    in the file again besides its declaration (in the handler's dispatch)."""
    tree = ast.parse(path.read_text(), str(path))
    names = [n.args[1].value for n in ast.walk(tree) if isinstance(n, ast.Call)
             and _callee(n) == 'declare' and n.lineno in _writable_declarations(tree)
             and len(n.args) > 1 and isinstance(n.args[1], ast.Constant)]
    strings = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)]
    unhandled = [name for name in names if strings.count(name) < 2]
    assert not unhandled, (f'{path.name}: writable parameters {unhandled} are never named in '
                           'a set handler: apply them there, or declare them read-only')


def test_the_rule_sees_a_writable_parameter_without_handler():
    """The check itself can fail."""
    src = "class N:\n    def __init__(self):\n        declare(self, 'x', 1.0, 'x', read_only=False)\n"
    assert _writable_declarations(ast.parse(src)) == [3]
    src_ok = "declare(self, 'x', 1.0, 'x')\ndeclare(self, 'y', 1, 'y', read_only=True)\n"
    assert _writable_declarations(ast.parse(src_ok)) == []
