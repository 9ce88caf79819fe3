"""Declare parameters with descriptors and ranges, and refuse bad values at start.

Parameters are read-only unless declared ``read_only=False``, and a node that declares one so
must apply a change at once in its ``add_on_set_parameters_callback`` handler (or refuse it):
``ros2 param set`` never answers success to a change that does not take effect.
test/workspace/test_parameter_rule.py enforces it on every node's source."""
from __future__ import annotations

import math
from typing import Any, Optional, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


class ParameterError(ValueError):
    """A parameter value a node refuses; the message names the parameter and the fix."""


def declare(node, name: str, default: Any, description: str, *,
            range: Optional[tuple[float, float]] = None,
            choices: Optional[Sequence[str]] = None,
            read_only: bool = True) -> Any:
    """Declare ``name`` with a descriptor (and a range for numbers) and return its value.

    Values outside ``range`` or ``choices`` (and NaN) raise ParameterError with a message
    that says what is allowed; rclpy itself also enforces the range on later sets. The
    parameter is read-only unless ``read_only=False``, which promises a set handler.
    """
    kwargs: dict[str, Any] = dict(description=description, read_only=read_only)
    if range is not None:
        lo, hi = range
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f'range given for non-numeric parameter {name}')
        if isinstance(default, int):
            kwargs['integer_range'] = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            kwargs['floating_point_range'] = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        kwargs['additional_constraints'] = f'{lo} <= {name} <= {hi}'
    if choices is not None:
        kwargs['additional_constraints'] = 'one of: ' + ', '.join(choices)
    descriptor = ParameterDescriptor(**kwargs)
    try:
        if isinstance(default, (list, tuple)) and not default:
            # rclpy would take an empty list for a byte array: an empty default is a string list
            from rclpy.parameter import Parameter
            value = node.declare_parameter(name, Parameter.Type.STRING_ARRAY, descriptor).value
            value = list(value) if value is not None else []
        else:
            value = node.declare_parameter(name, default, descriptor).value
    except Exception as exc:  # rclpy raises InvalidParameterValueException on range violations
        raise ParameterError(f'{node.get_name()}: parameter {name!r}: {exc}') from exc
    if isinstance(value, float) and math.isnan(value):
        raise ParameterError(f'{node.get_name()}: parameter {name!r} is NaN; give a number')
    if range is not None and not (range[0] <= value <= range[1]):
        raise ParameterError(
            f'{node.get_name()}: parameter {name!r}={value} is outside [{range[0]}, {range[1]}]')
    if choices is not None and value not in choices:
        raise ParameterError(
            f'{node.get_name()}: parameter {name!r}={value!r} is not one of {list(choices)}')
    return value
