"""ROS parameters of the gear_twin nodes: declaration with descriptors (ranges, read-only,
description) and the one-line checks a parameter callback returns.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Iterable, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node

from gear_twin.errors import GearTwinError


# --------------------------------------------------------------------------- parameters
def float_param(node: Node, name: str, default: float, lo: float, hi: float,
                description: str, *, read_only: bool = False) -> float:
    """Declare a double parameter with a FloatingPointRange [lo, hi]; returns its value."""
    d = ParameterDescriptor(
        name=name, type=ParameterType.PARAMETER_DOUBLE, description=description,
        read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                 step=0.0)])
    return float(node.declare_parameter(name, float(default), d).value)


def int_param(node: Node, name: str, default: int, lo: int, hi: int, description: str,
              *, read_only: bool = False) -> int:
    """Declare an integer parameter with an IntegerRange [lo, hi]; returns its value."""
    d = ParameterDescriptor(
        name=name, type=ParameterType.PARAMETER_INTEGER, description=description,
        read_only=read_only,
        integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)])
    return int(node.declare_parameter(name, int(default), d).value)


def bool_param(node: Node, name: str, default: bool, description: str,
               *, read_only: bool = False) -> bool:
    d = ParameterDescriptor(name=name, type=ParameterType.PARAMETER_BOOL,
                            description=description, read_only=read_only)
    return bool(node.declare_parameter(name, bool(default), d).value)


def str_param(node: Node, name: str, default: str, description: str, *,
              choices: Sequence[str] | None = None, read_only: bool = False) -> str:
    """Declare a string parameter; ``choices`` are listed in the description and checked
    by :func:`check_choice` in the node's validation callback."""
    d = ParameterDescriptor(name=name, type=ParameterType.PARAMETER_STRING,
                            description=description, read_only=read_only,
                            additional_constraints=(f"one of: {', '.join(choices)}"
                                                    if choices else ''))
    return str(node.declare_parameter(name, str(default), d).value)


def array_param(node: Node, name: str, default: Sequence[Any], kind: str,
                description: str, *, constraints: str = '',
                read_only: bool = False) -> list[Any]:
    """Declare a ``double`` / ``string`` / ``integer`` array parameter.

    rclpy types an empty list as a byte array and then refuses any other value, so the
    arrays are declared with dynamic typing and their element types are checked by a
    validation callback (an empty list of any array type is accepted as empty; integer
    lists are accepted for double arrays, as YAML writes ``[100, 150]``).
    """
    if kind not in _ARRAY_CHECK:
        raise ValueError(f'array kind {kind!r}')
    kinds = node.__dict__.setdefault('_gear_twin_array_kinds', {})
    if not kinds:
        node.add_on_set_parameters_callback(lambda params: _check_arrays(kinds, params))
    kinds[name] = kind
    d = ParameterDescriptor(name=name, description=f'{description} ({kind} array)',
                            additional_constraints=constraints, read_only=read_only,
                            dynamic_typing=True)
    conv = {'double': float, 'string': str, 'integer': int}[kind]
    value = node.declare_parameter(name, [conv(v) for v in default], d).value
    return [conv(v) for v in (value or [])]


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


_ARRAY_CHECK = {
    'double': _is_number,
    'integer': lambda v: isinstance(v, int) and not isinstance(v, bool),
    'string': lambda v: isinstance(v, str),
}


def _check_arrays(kinds: dict[str, str], params) -> SetParametersResult:
    for p in params:
        kind = kinds.get(p.name)
        if kind is None:
            continue
        v = p.value
        if v is None or (hasattr(v, '__len__') and len(v) == 0):
            continue
        if isinstance(v, (str, bytes)) or not hasattr(v, '__iter__') or \
                not all(_ARRAY_CHECK[kind](x) for x in v):
            return result(f'parameter {p.name} = {v!r}: must be a list of {kind} values')
    return result(None)




def check_choice(name: str, value: Any, choices: Sequence[str]) -> str | None:
    """A rejection reason if ``value`` is not one of ``choices`` (else None)."""
    if value not in choices:
        return f"parameter {name} = {value!r}: must be one of {', '.join(choices)}"
    return None


def check_array_range(name: str, values: Iterable[Any], lo: float, hi: float,
                      unit: str = '', nonempty: bool = False) -> str | None:
    """A rejection reason if any value of an array parameter is outside [lo, hi]."""
    values = list(values)
    if nonempty and not values:
        return f'parameter {name} = []: must not be empty'
    for v in values:
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            u = f' {unit}' if unit else ''
            return f'parameter {name} contains {v!r}: every value must be in [{lo:g}, {hi:g}]{u}'
    return None


def validate_startup(node: Node, validate: Callable[[list], SetParametersResult]) -> None:
    """Run a node's validation callback on every declared parameter (the start-up values
    of the params file / ``-p`` overrides), as it runs on later updates; a refusal raises
    :class:`~gear_twin.errors.GearTwinError` with the reason (one line at start-up)."""

    params = [node.get_parameter(name) for name in sorted(node._parameters)]
    res = validate(params)
    if not res.successful:
        raise GearTwinError(res.reason)


def result(reason: str | None) -> SetParametersResult:
    """SetParametersResult: successful when ``reason`` is None."""
    return SetParametersResult(successful=reason is None, reason=reason or '')
