"""What `ros2 lifecycle get/set` does, through the lifecycle services of a managed node
(lifecycle_msgs/srv/GetState and ChangeState), for the hardware nodes' tests."""
from __future__ import annotations

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

TRANSITIONS = {'configure': Transition.TRANSITION_CONFIGURE,
               'activate': Transition.TRANSITION_ACTIVATE,
               'deactivate': Transition.TRANSITION_DEACTIVATE,
               'cleanup': Transition.TRANSITION_CLEANUP}
SHUTDOWN = {'unconfigured': Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
            'inactive': Transition.TRANSITION_INACTIVE_SHUTDOWN,
            'active': Transition.TRANSITION_ACTIVE_SHUTDOWN}


def get_state(probe, node: str, timeout: float = 30.0) -> str:
    """`ros2 lifecycle get <node>`: the state's label."""
    return probe.call(GetState, f'{node}/get_state', GetState.Request(), timeout=timeout).current_state.label


GOALS = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
         'cleanup': 'unconfigured'}


def change_state(probe, node: str, transition: str, timeout: float = 60.0) -> bool:
    """`ros2 lifecycle set <node> <transition>` ('shutdown' from the current state).

    A service response can be lost while DDS is still matching the client's reply reader (the
    request arrived, the answer went nowhere): if none comes, the node's state says whether the
    transition happened, and one that did not is asked for once more."""
    if transition == 'shutdown':
        req = ChangeState.Request(transition=Transition(id=SHUTDOWN[get_state(probe, node)]))
        return probe.call(ChangeState, f'{node}/change_state', req, timeout=timeout).success
    req = ChangeState.Request(transition=Transition(id=TRANSITIONS[transition]))
    try:
        return probe.call(ChangeState, f'{node}/change_state', req, timeout=timeout / 3).success
    except AssertionError as lost:
        if 'response from' not in str(lost):
            raise
    if get_state(probe, node) == GOALS[transition]:
        return True
    return probe.call(ChangeState, f'{node}/change_state', req, timeout=timeout).success


def latest_status(diags: list, name: str):
    """The newest DiagnosticStatus called ``name`` (e.g. 'motor_node: wingbeat motor')."""
    for arr in reversed(diags):
        for st in arr.status:
            if st.name == name:
                return st
    return None


def configure_fails(probe, node, name: str, diags: list, diag_name: str):
    """A configure that must fail: refused, the process alive and unconfigured, the reason on
    /diagnostics at ERROR. Returns that DiagnosticStatus for the caller's own checks."""
    from rosproc import wait_for
    assert not change_state(probe, name, 'configure')
    assert node.alive(), 'a failed configure is not a crash: the node waits in unconfigured'
    assert get_state(probe, name) == 'unconfigured'
    wait_for(lambda: latest_status(diags, diag_name) is not None
             and 'configure failed' in latest_status(diags, diag_name).message, 30,
             'the configure error on /diagnostics')
    st = latest_status(diags, diag_name)
    assert st.level == b'\x02', st
    return st
