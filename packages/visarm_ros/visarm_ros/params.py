"""Declare a component's typed parameters (``visarm_core.params``) on a node.

Each field becomes a ROS parameter with a ``ParameterDescriptor`` (description with unit,
range and choices, read-only unless the field is dynamic), so ``ros2 param describe`` shows
the definition; the values come back as the typed object. A wrong type or a value out of range
is one :class:`ConfigError` line naming the parameter (the node exits 2, see ``node_main``).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from visarm_core.params import ParamError, ParamSpec, check, specs

from .node_main import ConfigError

T = TypeVar("T")

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of one parameter definition."""
    d = ParameterDescriptor(
        name=spec.name,
        description=spec.describe(),
        read_only=not spec.dynamic,
        # typed by our check(): an integer where a number is expected is accepted, and a wrong
        # type is our one clear line rather than rclpy's exception
        dynamic_typing=True,
    )
    d.type = _TYPES.get(spec.kind, ParameterType.PARAMETER_NOT_SET)
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(map(str, spec.choices))
    if spec.low is not None and spec.high is not None:
        if spec.kind is int:
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high))]
        elif spec.kind is float:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high))
            ]
    return d


def _default(spec: ParamSpec):
    # an empty list has no ROS type: declare it as a list of one empty string (dropped again)
    if spec.kind is list and not spec.default:
        return [""]
    return spec.default


def _value(spec: ParamSpec, v):
    if spec.kind is list:
        return [x for x in v if x != ""]
    return v


def declare_params(
    node: Node, cls: type[T], on_change: Callable[[T, list[str]], None] | None = None
) -> T:
    """Declare every parameter of ``cls`` on ``node`` and return their values as a ``cls``.

    ``on_change(new, names)`` is called when dynamic parameters are set at run time (after they
    were checked; an invalid value is refused with the reason). Raises ConfigError.
    """
    values = {}
    for s in specs(cls):
        try:
            v = node.declare_parameter(s.name, _default(s), descriptor(s)).value
        except ParameterException as e:
            # rclpy refused the override (its range check): say it as check() does
            override = getattr(node, "_parameter_overrides", {}).get(s.name)
            try:
                if override is not None:
                    check(s, _value(s, override.value))
            except ParamError as pe:
                raise ConfigError(str(pe)) from None
            raise ConfigError(f"parameter '{s.name}': {e}") from None
        values[s.name] = _value(s, v)
    try:
        obj = cls(**{s.name: check(s, values[s.name]) for s in specs(cls)})
    except ParamError as e:
        raise ConfigError(str(e)) from None
    by_name = {s.name: s for s in specs(cls)}
    state = {"obj": obj}

    def on_set(params) -> SetParametersResult:
        changes = {}
        for p in params:
            s = by_name.get(p.name)
            if s is None:
                continue
            try:
                changes[p.name] = check(s, _value(s, p.value))
            except ParamError as e:
                return SetParametersResult(successful=False, reason=str(e))
        if changes:
            state["obj"] = dataclasses.replace(state["obj"], **changes)
            if on_change is not None:
                on_change(state["obj"], sorted(changes))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return obj
