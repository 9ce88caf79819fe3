"""Run-time limit changes may narrow the safety limits, never widen them (issue 24).

Anyone on the network can call a node's set_parameters service. A limit may therefore only
move to the safe side of the value the node started with: a lower top speed, a narrower pitch
range, a faster e-stop. Anything past the start-up value is refused with a reason; widening
needs a restart with a new parameter file, on the rig's own machine.
"""
from __future__ import annotations

from typing import Mapping, Optional

UPPER = 'upper'     # a smaller value is safer (a top speed, the pitch maximum)
LOWER = 'lower'     # a larger value is safer (the pitch minimum, the e-stop deceleration)

MOTOR_LIMITS = {
    'max_frequency_hz': UPPER,
    'acceleration_hzps': UPPER,
    'estop_deceleration_hzps': LOWER,
    'pitch_min_deg': LOWER,
    'pitch_max_deg': UPPER,
    'pitch_margin_deg': UPPER,
}
TUNNEL_LIMITS = {'max_wind_speed_mps': UPPER}


def widening(startup: Mapping[str, float], changes: Mapping[str, object],
             sides: Mapping[str, str]) -> Optional[str]:
    """The reason to refuse ``changes`` if one of them widens a limit past its start-up value;
    None when every change stays on the safe side."""
    for name, value in changes.items():
        side = sides.get(name)
        if side is None or name not in startup:
            continue
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f'{name}: {value!r} is not a number'
        start = float(startup[name])
        if (side == UPPER and v > start) or (side == LOWER and v < start) or v != v:
            direction = 'above' if side == UPPER else 'below'
            return (f'{name} {v:g} is {direction} its start-up value {start:g}: at run time a limit '
                    'may only be narrowed; to widen it, restart the node with a new parameter file')
    return None
