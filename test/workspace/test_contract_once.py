"""The rig's physical contract is defined once, in flap_common, and everyone imports it.

An AST scan of src/ refuses a second definition of: a rig limit (6 m/s, 5 Hz, 16 deg:
flap_common.limits), a message code (TrialEvent, WingState, DiagnosticStatus levels:
flap_common.codes), the nanoseconds per second (flap_common.timeutil.NS), the RPY rotation
(flap_common.frames), the coefficient reduction (flap_common.coefficients) and the window
rule's n + 1 (flap_common.window). An alias of the one
definition (``IDLE = WingMode.IDLE``) is fine; a literal is not.
"""
from __future__ import annotations

import ast
import math
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'
COMMON = SRC / 'flap_common' / 'flap_common'

LIMITS = {6.0, 5.0, 16.0}
LIMIT_NAMES = {'max_wind_speed_mps', 'max_frequency_hz', 'max_abs_pitch_deg', 'pitch_min_deg',
               'pitch_max_deg', 'pitch_min_rad', 'pitch_max_rad'}
CODE_NAMES = {'START', 'END', 'ABORT', 'IDLE', 'RAMPING', 'RUNNING', 'FAULT', 'ESTOP', 'OK', 'WARN',
              'ERROR', 'STALE'}
NS_VALUE = 1_000_000_000
ROTATION_NAMES = {'rotation_rpy', 'rpy_matrix', 'rpy_to_matrix'}
CODE_PREFIXES = {'', 'MODE', 'TRIAL', 'EVENT', 'LEVEL', 'DIAG'}


def _sources() -> list[Path]:
    return sorted(p for p in SRC.glob('*/*/**/*.py') if 'build' not in p.parts)


def _literal(node: ast.AST):
    """The number a node spells out (``-16.0``, ``math.radians(16.0)`` in degrees), else None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _literal(node.operand)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.Call) and len(node.args) == 1 and getattr(node.func, 'attr',
                                                                      getattr(node.func, 'id', '')) == 'radians':
        return _literal(node.args[0])
    return None


def _names(target: ast.AST) -> list[str]:
    if isinstance(target, ast.Name):
        return [target.id]
    if isinstance(target, ast.Attribute):
        return [target.attr]
    if isinstance(target, (ast.Tuple, ast.List)):
        return [n for t in target.elts for n in _names(t)]
    return []


def _pairs(target: ast.AST, value: ast.AST):
    """(name, value node) of an assignment, tuples unpacked pairwise."""
    if isinstance(target, (ast.Tuple, ast.List)) and isinstance(value, (ast.Tuple, ast.List)) \
            and len(target.elts) == len(value.elts):
        for t, v in zip(target.elts, value.elts):
            yield from _pairs(t, v)
    else:
        for name in _names(target):
            yield name, value


def _assignments(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                for name, value in _pairs(target, node.value):
                    yield node, name, value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            for name, value in _pairs(node.target, node.value):
                yield node, name, value


def _is_matrix3(node: ast.AST) -> bool:
    return isinstance(node, ast.List) and len(node.elts) == 3 and all(
        isinstance(r, ast.List) and len(r.elts) == 3 for r in node.elts)


def _is_rotation(fn: ast.FunctionDef) -> bool:
    """A function that takes cos and sin of three different angles into 3x3 matrices."""
    args = {'cos': set(), 'sin': set()}
    matrix = False
    for node in ast.walk(fn):
        if isinstance(node, ast.Call) and node.args:
            name = getattr(node.func, 'attr', getattr(node.func, 'id', ''))
            if name in args:
                args[name].add(ast.dump(node.args[0]))
        matrix = matrix or _is_matrix3(node)
    return matrix and len(args['cos']) >= 3 and len(args['sin']) >= 3


def _is_code_name(name: str) -> bool:
    head, _, last = name.rpartition('_')
    return name.isupper() and last in CODE_NAMES and head.split('_')[-1] in CODE_PREFIXES


def violations(files: list[Path]) -> list[str]:
    """Every second definition of a contract item in ``files``, as 'path:line: what'."""
    out = []
    for path in files:
        rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
        home = path.parent == COMMON
        for node, name, value in _assignments(tree):
            v = _literal(value)
            if v is None:
                continue
            if name.lower() in LIMIT_NAMES and abs(v) in LIMITS \
                    and not (home and path.name == 'limits.py'):
                out.append(f'{rel}:{node.lineno}: limit {name} = {v:g}: import it from flap_common.limits')
            if _is_code_name(name) and float(v).is_integer() \
                    and not (home and path.name == 'codes.py'):
                out.append(f'{rel}:{node.lineno}: code {name} = {v:g}: use flap_common.codes')
            if v == NS_VALUE and name.isupper() and not (home and path.name == 'timeutil.py'):
                out.append(f'{rel}:{node.lineno}: {name} = 1_000_000_000: import NS from flap_common.timeutil')
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):      # a parameter declared with a literal limit
                for k, arg in enumerate(node.args[:-1]):
                    if isinstance(arg, ast.Constant) and arg.value in LIMIT_NAMES:
                        later = list(node.args[k + 1:]) + [kw.value for kw in node.keywords]
                        consts = [x for a in later
                                  for x in (a.elts if isinstance(a, ast.Tuple) else [a])]
                        if any(_literal(c) is not None and abs(_literal(c)) in LIMITS for c in consts):
                            out.append(f'{rel}:{node.lineno}: parameter {arg.value!r} spells a limit '
                                       'out: use flap_common.limits')
            elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.FloorDiv, ast.Mod)):
                if isinstance(node.op, ast.Mult) and any(getattr(x, 'attr', '') == 'le_offset_m'
                                                         for x in (node.left, node.right)) \
                        and not (home and path.name == 'coefficients.py'):
                    out.append(f'{rel}:{node.lineno}: the moment about the leading edge computed here: '
                               'use flap_common.coefficients')
                if any(isinstance(x, ast.Constant) and x.value == NS_VALUE and isinstance(x.value, int)
                       for x in (node.left, node.right)) and not (home and path.name == 'timeutil.py'):
                    out.append(f'{rel}:{node.lineno}: 1_000_000_000 spelled out: use flap_common.timeutil.NS')
            elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
                if isinstance(node.right, ast.Constant) and node.right.value == 1 \
                        and getattr(node.left, 'attr', getattr(node.left, 'id', '')) == 'n_wingbeats' \
                        and not (home and path.name == 'window.py'):
                    out.append(f'{rel}:{node.lineno}: n_wingbeats + 1: use flap_common.window.wingbeats_needed')
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                    and not (home and path.name == 'frames.py'):
                if node.name in ROTATION_NAMES or _is_rotation(node):
                    out.append(f'{rel}:{node.lineno}: {node.name}() is an RPY rotation: use '
                               'flap_common.frames')
    return out


def test_the_contract_is_defined_once():
    found = violations(_sources())
    assert not found, 'a second definition of the rig contract:\n' + '\n'.join(found)


def test_the_scan_sees_each_kind_of_copy(tmp_path):
    """Each kind of copy the old tree held is caught (so the scan above can fail)."""
    bad = tmp_path / 'copies.py'
    bad.write_text('\n'.join([
        'import math',
        'MAX_WIND_SPEED_MPS = 6.0',
        'class L:',
        '    pitch_max_rad: float = math.radians(16.0)',
        "p = declare(node, 'max_frequency_hz', 5.0, 'x', range=(0.1, 5.0))",
        'MODE_IDLE, MODE_RUNNING = 0, 2',
        'NS = 1_000_000_000',
        't = sec * 1_000_000_000',
        'need = spec.n_wingbeats + 1',
        'm_le = -ty - rig.le_offset_m * fz',
        'def to_b(r, p, y):',
        '    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)',
        '    return [[cy * cp, 0, sp], [sy * cp, cr, 0], [-sp, cp * sr, cp * cr]]',
    ]) + '\n', encoding='utf-8')
    found = violations([bad])
    for what in ('limit MAX_WIND_SPEED_MPS', 'limit pitch_max_rad', "parameter 'max_frequency_hz'",
                 'code MODE_IDLE', 'code MODE_RUNNING', 'NS = 1_000_000_000', 'spelled out',
                 'n_wingbeats + 1', 'to_b() is an RPY rotation', 'leading edge'):
        assert any(what in f for f in found), (what, found)


def test_aliases_of_the_one_definition_pass(tmp_path):
    ok = tmp_path / 'aliases.py'
    ok.write_text('from flap_common.codes import WingMode\nfrom flap_common.timeutil import NS\n'
                  'IDLE = WingMode.IDLE\nT = 3 * NS\nrate_hz = 5.0\nangle = math.radians(16.0)\n'
                  'OP_DATA_END = 15\nCOMM_FAULT_FUNC_FAULT = 1\n'
                  'def wave(a, b, c):\n    return math.cos(a) * math.sin(a) + math.cos(b) * math.sin(b) + math.cos(c) * math.sin(c)\n',
                  encoding='utf-8')
    assert violations([ok]) == []
    assert math.isclose(float(NS_VALUE), 1e9)
