"""Typed parameters: one definition -> checked values, ROS descriptors, run-time changes, and
params files whose ``/**:`` entries reach every node."""

from dataclasses import dataclass

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from visarm_bringup.params import node_params, parse_params
from visarm_core.contact import ContactParams
from visarm_core.params import ParamError, build, check, defaults, param, specs
from visarm_core.pipeline import PipelineParams
from visarm_ros.node_main import ConfigError
from visarm_ros.params import declare_params


@dataclass(frozen=True)
class Demo:
    gain: float = param(2.0, "a gain", "1/s", low=0.0, high=10.0)
    count: int = param(3, "a count", low=1)
    mode: str = param("a", "a mode", choices=("a", "b"))
    flag: bool = param(True, "a flag")
    names: list = param([], "some names")
    live: float = param(1.0, "settable while running", "s", low=0.0, dynamic=True)


def test_build_checks_types_ranges_and_choices_in_one_line():
    d = build(Demo, {"gain": 3, "count": 4.0, "names": ("x",)})
    assert d.gain == 3.0 and isinstance(d.gain, float) and d.count == 4 and d.names == ["x"]
    for values, msg in [
        ({"gain": 11.0}, r"parameter 'gain': expected a value in \[0, 10\], got 11.0"),
        ({"gain": "fast"}, "parameter 'gain': expected a number, got 'fast'"),
        ({"gain": True}, "parameter 'gain': expected a number"),
        ({"count": 2.5}, "parameter 'count': expected an integer"),
        ({"mode": "c"}, "parameter 'mode': expected one of a, b, got 'c'"),
        ({"flag": "yes"}, "parameter 'flag': expected true or false"),
        ({"gainn": 1.0}, r"unknown parameter\(s\) \['gainn'\]; known: gain, count"),
    ]:
        with pytest.raises(ParamError, match=msg):
            build(Demo, values)
    assert build(Demo, {"other": 1}, strict=False) == Demo()


def test_every_shipped_definition_is_complete():
    for cls in (PipelineParams, ContactParams):
        for s in specs(cls):
            assert s.description and check(s, s.default) == s.default, s.name
    assert defaults(ContactParams)["combine"] == "same_joint"


@pytest.fixture
def ros():
    rclpy.init(args=[])
    yield
    rclpy.shutdown()


def _node(**overrides):
    return Node(
        "params_test", parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()]
    )


def test_declared_parameters_carry_their_definition(ros):
    node = _node(gain=4, names=["p", "q"])
    try:
        p = declare_params(node, Demo)
        assert p.gain == 4.0 and p.names == ["p", "q"] and p.mode == "a"
        d = node.describe_parameter("gain")
        assert d.description == "a gain [1/s]; range [0, 10]" and d.read_only
        assert d.floating_point_range[0].to_value == 10.0
        assert node.describe_parameter("mode").additional_constraints == "one of: a, b"
        assert not node.describe_parameter("live").read_only
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    "overrides, msg",
    [
        ({"gain": 12.0}, r"parameter 'gain': expected a value in \[0, 10\], got 12.0"),
        ({"gain": "x"}, "parameter 'gain': expected a number, got 'x'"),
        ({"mode": "z"}, "parameter 'mode': expected one of a, b, got 'z'"),
    ],
)
def test_a_bad_value_is_one_config_error_line(ros, overrides, msg):
    node = _node(**overrides)
    try:
        with pytest.raises(ConfigError, match=msg):
            declare_params(node, Demo)
    finally:
        node.destroy_node()


def test_dynamic_parameters_take_effect_and_read_only_ones_refuse(ros):
    node = _node()
    seen = []
    try:
        declare_params(node, Demo, lambda p, names: seen.append((p.live, names)))
        assert node.set_parameters([Parameter("live", value=2.5)])[0].successful
        assert seen == [(2.5, ["live"])]
        bad = node.set_parameters([Parameter("live", value=-1.0)])[0]
        assert not bad.successful and "expected a value in [0, inf]" in bad.reason
        assert not node.set_parameters([Parameter("gain", value=1.0)])[0].successful
        assert len(seen) == 1
    finally:
        node.destroy_node()


def test_params_file_wildcard_entries_reach_every_node():
    text = """
/**:
  ros__parameters: {lockstep: false, K: 5.0}
/contact_detector:
  ros__parameters: {K: 8.0}
"""
    p = parse_params(text, "test")
    assert node_params(p, "contact_detector") == {"lockstep": False, "K": 8.0}
    assert node_params(p, "controller") == {"lockstep": False, "K": 5.0}


def test_the_shipped_params_file_states_each_nodes_typed_defaults():
    """``config/params/default.yaml`` lists a node's parameters for the user to see and edit; a
    value there that differs from the node's typed definition would silently override a
    changed default in every launched run (the estimator's ``pixel_std`` did, while the
    benches, built from the definition, measured the new one)."""
    import dataclasses
    import importlib
    import inspect

    from visarm_bringup.params import load_params
    from visarm_core.paths import config_dir
    from visarm_ros.node_base import NodeParams

    shipped = load_params(config_dir() / "params" / "default.yaml")
    assert shipped
    for node, values in shipped.items():
        found = []
        for mod in ("params", "node"):
            try:
                m = importlib.import_module(f"visarm_{node}.{mod}")
            except ModuleNotFoundError:
                continue
            found += [
                c
                for _, c in inspect.getmembers(m, inspect.isclass)
                if dataclasses.is_dataclass(c) and issubclass(c, NodeParams)
            ]
        leaves = {c for c in found if not any(o is not c and issubclass(o, c) for o in found)}
        assert len(leaves) == 1, (node, leaves)
        typed = defaults(leaves.pop())
        for k, v in values.items():
            assert k in typed, f"{node}: {k} is not a parameter"
            assert v == typed[k], f"{node}.{k}: the file says {v!r}, the definition {typed[k]!r}"
