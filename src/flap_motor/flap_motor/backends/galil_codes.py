"""What the Galil's numbers mean to a rig operator: TC1 error codes, SC stop codes, TS bits.

From the DMC-40x0 command reference (TC, SC and TS). Each text says what happened and what to
do, so a FAULT in WingState.fault can be acted on without the manual.
"""
from __future__ import annotations

# TC: why the controller answered '?' to a command.
TC_MEANING: dict[int, str] = {
    1: 'the controller does not know this command (firmware or model mismatch: check the '
       'controller model and the axis letter)',
    4: 'operand error (a malformed argument)',
    6: 'a number is out of range (e.g. AC/DC below 1024 counts/s^2 or a speed above the '
       'stepper maximum): check the rates and speeds in the parameters',
    7: 'the command is not valid while the axis moves (e.g. SH, MO, PR or DC during a '
       'position move): the node must stop the axis first; report this as a bug',
    8: 'the command is only valid while the axis moves',
    13: 'JG is only valid while the axis jogs (it is running a position move): the node must '
        'stop the axis first; report this as a bug',
    20: 'cannot begin motion with the motor off (amplifier disabled): /motor/reset, then '
        'command again; if it persists check the amplifier power',
    21: 'cannot begin motion while the axis is still moving: wait for the wings to stop',
    22: 'cannot begin motion: a limit switch is active. Check the wing linkage and the '
        'limit switches before resetting',
    119: 'the command is not valid for an axis configured as a stepper',
    123: 'TCP lost sync with the controller: check the network',
}

# SC: why the axis stopped. The codes in SC_FAULT mean the stop was not the node's own.
SC_MEANING: dict[int, str] = {
    0: 'running (independent move)',
    1: 'decelerating or stopped at the commanded position',
    2: 'stopped by the FORWARD LIMIT SWITCH: check the linkage and the switch',
    3: 'stopped by the REVERSE LIMIT SWITCH: check the linkage and the switch',
    4: 'decelerating or stopped by a stop command (ST)',
    6: 'stopped by the ABORT INPUT (hardware abort/e-stop line)',
    7: 'stopped by an abort command (AB)',
    8: 'stopped by off-on-error (OE): the position error exceeded the limit',
    11: 'stopped by the selective abort input',
    12: 'stopped by an encoder failure',
    15: 'AMPLIFIER FAULT: check the stepper amplifier (power, wiring, over-current, '
        'over-temperature)',
    16: 'stepper position maintenance error (steps lost)',
    99: 'MC timeout',
}
SC_FAULT = frozenset({2, 3, 6, 7, 8, 11, 12, 15, 16})

# TS bits
TS_MOVING = 1 << 7
TS_ERROR_LIMIT = 1 << 6
TS_MOTOR_OFF = 1 << 5
TS_FORWARD_INACTIVE = 1 << 3
TS_REVERSE_INACTIVE = 1 << 2


def tc_text(code: int, controller_text: str = '') -> str:
    """'<code> <controller text>: <what it means>' for a TC1 reply."""
    meaning = TC_MEANING.get(code, 'see TC in the Galil command reference')
    head = controller_text.strip() or str(code)
    return f'{head} ({meaning})'


def sc_text(code: int) -> str:
    return f'stop code SC={code}: {SC_MEANING.get(code, "see SC in the Galil command reference")}'


def limit_text(ts: int) -> str:
    """Which limit switch TS reports active ('' if none)."""
    active = [name for bit, name in ((TS_FORWARD_INACTIVE, 'forward'),
                                     (TS_REVERSE_INACTIVE, 'reverse')) if not ts & bit]
    if not active:
        return ''
    return (f'{" and ".join(active)} limit switch active (TS={ts}): check the wing linkage '
            'and the switch before resetting')
