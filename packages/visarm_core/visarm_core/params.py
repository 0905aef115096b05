"""Typed parameters: one definition per component (as generate_parameter_library does it).

A component's parameters are a frozen dataclass whose fields are made with :func:`param`
(default, description, unit, range, choices, whether it may change at run time). The node
declares them from that definition (``visarm_ros.params``), ``visarm replay`` and the benchmarks
build the same object with :func:`build`, so a parameter is added in one place::

    @dataclass(frozen=True)
    class ContactParams:
        K: float = param(10.0, "residual observer gain", "1/s", low=0.0)

Values are checked here, ROS-free: a wrong type, a value out of range or not among the choices
is one :class:`ParamError` line naming the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, TypeVar

T = TypeVar("T")


class ParamError(ValueError):
    """An invalid parameter value; the message names the parameter and what it must be."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter's definition (see :func:`param`)."""

    name: str
    default: Any
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple | None = None
    dynamic: bool = False

    @property
    def kind(self) -> type:
        """The value type: bool, int, float, str, or list (of str / float)."""
        d = self.default
        return list if isinstance(d, (list, tuple)) else type(d)

    def describe(self) -> str:
        """The one-line description shown by ``ros2 param describe`` (unit, range, choices)."""
        return describe(self.description, self.unit, self.low, self.high, self.choices)


def describe(
    description: str,
    unit: str = "",
    low: float | None = None,
    high: float | None = None,
    choices=None,
    strict_low: bool = False,
) -> str:
    """One line of a setting's definition: description, ``[unit]``, choices and range
    (``(`` for an exclusive lower bound) — parameters and scenario keys alike."""
    text = description + (f" [{unit}]" if unit else "")
    if choices:
        text += f"; one of: {', '.join(map(str, choices))}"
    if low is not None or high is not None:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        text += f"; range {'(' if strict_low else '['}{lo}, {hi}]"
    return text


def param(
    default: Any,
    description: str,
    unit: str = "",
    *,
    low: float | None = None,
    high: float | None = None,
    choices: tuple | list | None = None,
    dynamic: bool = False,
):
    """A dataclass field holding a parameter: its ``default``, ``description`` and ``unit``
    (``"s"``, ``"rad/s"``, ...), inclusive bounds ``low``/``high``, the allowed ``choices``,
    and ``dynamic``: it takes effect when set at run time (else read-only once declared)."""
    meta = {"param": (description, unit, low, high, tuple(choices) if choices else None, dynamic)}
    if isinstance(default, list):
        frozen = tuple(default)
        return dataclasses.field(default_factory=lambda: list(frozen), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def specs(cls) -> list[ParamSpec]:
    """The :class:`ParamSpec` of every parameter field of ``cls`` (a dataclass), in order."""
    out = []
    for f in dataclasses.fields(cls):
        if "param" not in f.metadata:
            continue
        desc, unit, low, high, choices, dynamic = f.metadata["param"]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        out.append(ParamSpec(f.name, default, desc, unit, low, high, choices, dynamic))
    return out


def defaults(cls) -> dict:
    """``{name: default}`` of ``cls``'s parameters."""
    return {s.name: s.default for s in specs(cls)}


def check(spec: ParamSpec, value: Any) -> Any:
    """``value`` as ``spec``'s type (an int is a float too), checked against its range and
    choices; :class:`ParamError` naming the parameter otherwise."""
    kind, name = spec.kind, spec.name

    def fail(what: str):
        raise ParamError(f"parameter '{name}': expected {what}, got {value!r}")

    if kind is bool:
        if not isinstance(value, bool):
            fail("true or false")
    elif kind in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail("an integer" if kind is int else "a number")
        if kind is int:
            if isinstance(value, float) and not value.is_integer():
                fail("an integer")
            value = int(value)
        else:
            value = float(value)
            if math.isnan(value):
                fail("a number")
        if (spec.low is not None and value < spec.low) or (
            spec.high is not None and value > spec.high
        ):
            lo = "-inf" if spec.low is None else f"{spec.low:g}"
            hi = "inf" if spec.high is None else f"{spec.high:g}"
            fail(f"a value in [{lo}, {hi}]")
    elif kind is str:
        if not isinstance(value, str):
            fail("a string")
    elif kind is list:
        if not isinstance(value, (list, tuple)):
            fail("a list")
        value = list(value)
    if spec.choices and value not in spec.choices:
        fail(f"one of {', '.join(map(str, spec.choices))}")
    return value


def build(cls: type[T], values: Mapping[str, Any] | None = None, *, strict: bool = True) -> T:
    """A ``cls`` of ``values`` (missing ones: the defaults), each checked by :func:`check`;
    ``strict``: an unknown name is a :class:`ParamError` (listing the known ones)."""
    values = dict(values or {})
    known = {s.name: s for s in specs(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown and strict:
        raise ParamError(f"unknown parameter(s) {unknown}; known: {', '.join(known)}")
    kw = {k: check(known[k], v) for k, v in values.items() if k in known}
    return cls(**kw)


def as_dict(obj, cls: type | None = None) -> dict:
    """``{name: value}`` of a parameter object (only ``cls``'s parameters when given: a node's
    parameters include a component's)."""
    return {s.name: getattr(obj, s.name) for s in specs(cls or type(obj))}
