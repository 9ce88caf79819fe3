"""The one rule for a rig's ROS namespace (pure: the demo's launcher and the CLIs share it)."""
from __future__ import annotations

import re

_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def normalise_namespace(namespace: str) -> str:
    """'' or '/' -> '' (the root); 'rig1', '/rig1/' -> '/rig1'; ValueError if not a ROS namespace."""
    tokens = namespace.strip().strip('/').split('/')
    if tokens == ['']:
        return ''
    if not all(_TOKEN.fullmatch(t) for t in tokens):
        raise ValueError(f'namespace {namespace!r} is not a valid ROS namespace: use names of letters, '
                         'digits and _ (not starting with a digit) between slashes, e.g. /rig1')
    return '/' + '/'.join(tokens)
