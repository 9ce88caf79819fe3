"""The identity a lease heartbeat carries in ``header.frame_id`` (flap_motor.lease_holder)."""
from __future__ import annotations

import secrets


def holder_id(node) -> str:
    """``<node's full name>#<random token>``: unique per process, so a second client of the same
    name (another sweep_node, a stranger) is told apart."""
    return f'{node.get_fully_qualified_name()}#{secrets.token_hex(4)}'
