"""ROS parameters of the gear_twin nodes: declaration with descriptors (ranges, read-only,
description) and the one-line checks a parameter callback returns.

A node whose parameters feed the core declares each ONCE as a :class:`Param` row (name,
type, default, range, unit, help, and which request of the core it belongs to); the
declarations (:func:`declare`), the accepted-name sets (:func:`names_of`), the requests
handed to the core (:func:`request`) and the names its errors are reported under
(:func:`parameter_error`) are all derived from that table.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node

from gear_twin.errors import GearTwinError


# --------------------------------------------------------------------------- the table
@dataclass(frozen=True)
class Param:
    """One node parameter. ``kind``: ``double``, ``integer``, ``bool``, ``string`` or an
    array (``double[]``, ``string[]``); ``default`` a value or a function of the node's
    config; ``lo`` / ``hi`` the descriptor's range (arrays: the range every value must be
    in, in the description); ``unit`` the unit of the value (as in the name); ``group``
    the request of the core it is part of ('' : read where it is used), ``field`` its
    name there (default: ``name``), ``to_core`` its conversion to that field's value;
    ``quantity`` the core's key for it in errors (the field, a config key), when it is
    not ``name``."""

    name: str
    kind: str
    default: Any
    help: str
    lo: float | None = None
    hi: float | None = None
    unit: str = ''
    choices: tuple[str, ...] = ()
    read_only: bool = False
    group: str = ''
    field: str = ''
    to_core: Callable[[Any], Any] | None = None
    quantity: str = ''


_CONVERT: dict[str, Callable[[Any], Any]] = {
    'double': float, 'integer': int, 'bool': bool, 'string': str,
    'double[]': lambda v: [float(x) for x in v], 'string[]': lambda v: [str(x) for x in v]}


def declare(node: Node, params: Iterable[Param], cfg: Any = None) -> None:
    """Declare every parameter of ``params`` on ``node`` (defaults: from ``cfg``)."""
    for p in params:
        default = p.default(cfg) if callable(p.default) else p.default
        ro = {'read_only': p.read_only}
        if p.kind == 'double':
            float_param(node, p.name, default, p.lo, p.hi, p.help, **ro)
        elif p.kind == 'integer':
            int_param(node, p.name, default, p.lo, p.hi, p.help, **ro)
        elif p.kind == 'bool':
            bool_param(node, p.name, default, p.help, **ro)
        elif p.kind == 'string':
            str_param(node, p.name, default, p.help, choices=p.choices or None, **ro)
        else:
            bounds = f'each in [{p.lo:g}, {p.hi:g}]' if p.lo is not None else ''
            array_param(node, p.name, list(default), p.kind[:-2], p.help,
                        constraints=bounds, **ro)


def names_of(params: Iterable[Param], group: str) -> frozenset[str]:
    """The names of the parameters of request ``group``."""
    return frozenset(p.name for p in params if p.group == group)


def request(params: Iterable[Param], group: str, value: Callable[[str], Any]
            ) -> dict[str, Any]:
    """Request ``group`` as {field: value}: each parameter's ``value(name)`` converted."""
    return {p.field or p.name: (p.to_core or _CONVERT[p.kind])(value(p.name))
            for p in params if p.group == group}


def quantity_names(params: Iterable[Param], group: str | None = None) -> dict[str, str]:
    """{the core's key of a parameter: its name} (of request ``group`` only: its fields)."""
    if group is not None:
        return {p.field or p.name: p.name for p in params if p.group == group}
    return {p.quantity or p.name: p.name for p in params}


def check_choices(params: Iterable[Param], values: Mapping[str, Any]) -> str | None:
    """The rejection reason of the first of ``values`` (name -> value) that is not one of
    its parameter's ``choices`` (:func:`check_choice`), else None."""
    for p in params:
        if p.choices and p.name in values:
            reason = check_choice(p.name, values[p.name], p.choices)
            if reason:
                return reason
    return None


def parameter_error(exc: GearTwinError, names: Mapping[str, str],
                    kind: str = 'parameter') -> GearTwinError:
    """``exc`` naming the parameter of its key (``names``: :func:`quantity_names`) as
    ``parameter <name> = <value>: <reason>``; unchanged if its key is not one of them."""
    name = names.get(exc.key) if exc.key is not None else None
    return exc if name is None else exc.renamed(name, kind=kind)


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
