"""The parameter schema: a bad value is refused naming the parameter and what is allowed; a node declares a
schema with descriptors (type, range, read-only unless live) and gets its values back validated."""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass
from enum import Enum

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from mm_description.errors import ConfigError
from mm_description.runtime.parameters import declare_schema
from mm_description.schema import TOPIC_NAME_MAX, ParamSpec, ParamType, Schema, topic_name_problem, topic_spec

RATE = ParamSpec("rate_hz", ParamType.DOUBLE, 500.0, "control rate", "Hz", (1.0, 10000.0))
SCHEMA = Schema("n", (
    RATE,
    ParamSpec("seed", ParamType.INTEGER, 0, "seed", "-", (0, 2**31 - 1)),
    ParamSpec("mode", ParamType.STRING, "lockstep", "mode", choices=("lockstep", "realtime")),
    ParamSpec("gain", ParamType.DOUBLE, 1.0, "a gain", "1/s", (0.0, 10.0), low_open=True, live=True),
    ParamSpec("q0", ParamType.DOUBLE_ARRAY, (0.0, 0.0), "start", length=2),
    ParamSpec("nodes", ParamType.STRING_ARRAY, (), "nodes"),
))


@pytest.mark.parametrize(("name", "value", "allowed"), [
    ("rate_hz", 0.0, "[1, 10000] Hz"),
    ("rate_hz", math.nan, "[1, 10000] Hz"),
    ("rate_hz", "fast", "[1, 10000] Hz"),
    ("seed", -1, "[0, 2147483647]"),
    ("seed", 1.5, "[0, 2147483647]"),
    ("mode", "sometimes", "lockstep | realtime"),
    ("gain", 0.0, "(0, 10] 1/s"),
    ("q0", [1.0], "2 finite numbers"),
    ("q0", [1.0, math.inf], "2 finite numbers"),
])
def test_a_bad_value_is_refused_naming_the_parameter_the_value_and_what_is_allowed(name: str, value: object,
                                                                                  allowed: str) -> None:
    with pytest.raises(ConfigError) as info:
        SCHEMA[name].validate(value)
    assert info.value.field == name and info.value.allowed == allowed
    assert f"{name} = " in str(info.value) and allowed in str(info.value)


def test_validate_fills_defaults_converts_and_refuses_an_unknown_name() -> None:
    values = SCHEMA.validate({"rate_hz": 1000, "q0": [1, 2]})
    assert values["rate_hz"] == 1000.0 and isinstance(values["rate_hz"], float)
    assert values["q0"] == (1.0, 2.0) and values["seed"] == 0 and values["nodes"] == ()
    with pytest.raises(ConfigError, match="rate = 1 is invalid; allowed: a parameter of n"):
        SCHEMA.validate({"rate": 1})


def test_the_description_says_unit_range_and_live_or_read_only() -> None:
    assert SCHEMA["rate_hz"].full_description == "control rate [Hz]; allowed: [1, 10000] Hz; read-only"
    assert SCHEMA["gain"].full_description.endswith("changes live (`ros2 param set`)")


def test_a_name_given_twice_is_refused() -> None:
    with pytest.raises(ValueError, match="'rate_hz' is given twice"):
        Schema("n", (RATE, RATE))


@pytest.fixture
def context() -> object:
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["x", "--ros-args", "-p", "seed:=7", "-p", "nodes:=[a, b]"])
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_a_node_declares_its_schema_with_descriptors_and_reads_it_back_validated(context: rclpy.Context) -> None:
    node = Node("schema_test", context=context)
    try:
        values = declare_schema(node, SCHEMA.values(), defaults={"rate_hz": 250.0})
        assert values == {"rate_hz": 250.0, "seed": 7, "mode": "lockstep", "gain": 1.0, "q0": (0.0, 0.0),
                          "nodes": ("a", "b")}
        rate, gain = node.describe_parameters(["rate_hz", "gain"])
        assert rate.type == ParameterType.PARAMETER_DOUBLE and rate.read_only and not gain.read_only
        assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (1.0, 10000.0)
        assert "[Hz]" in rate.description and "[1, 10000] Hz" in rate.description
        assert node.describe_parameters(["seed"])[0].integer_range[0].to_value == 2**31 - 1
        assert not node.set_parameters([Parameter("rate_hz", value=100.0)])[0].successful  # read-only
        assert node.set_parameters([Parameter("gain", value=2.0)])[0].successful  # live
    finally:
        node.destroy_node()


def test_a_bad_override_stops_the_declaration_naming_the_parameter(context: rclpy.Context) -> None:
    for override, text in [(Parameter("gain", value=0.0), r"gain = 0.0 is invalid; allowed: \(0, 10\] 1/s"),
                           (Parameter("rate_hz", value=0.5), r"rate_hz = 0.5 is invalid; allowed: \[1, 10000\] Hz"),
                           (Parameter("rate_hz", value="fast"), r"rate_hz = 'fast' is invalid"),
                           (Parameter("q0", value=[1.0]), r"q0 = \[1.0\] is invalid; allowed: 2 finite numbers")]:
        node = Node("schema_test_bad", context=context, parameter_overrides=[override])
        try:  # the schema's words, before rclpy's own range or type check
            with pytest.raises(ConfigError, match=text):
                declare_schema(node, SCHEMA.values())
        finally:
            node.destroy_node()


def test_the_descriptor_says_what_the_check_enforces(context: rclpy.Context) -> None:
    node = Node("schema_test_ranges", context=context)
    try:
        declare_schema(node, SCHEMA.values())
        gain, rate, mode, q0 = node.describe_parameters(["gain", "rate_hz", "mode", "q0"])
        assert (gain.floating_point_range[0].from_value, gain.floating_point_range[0].to_value) == (5e-324, 10.0)
        assert gain.additional_constraints == "(0, 10] 1/s" and rate.additional_constraints == "[1, 10000] Hz"
        assert mode.additional_constraints == "one of: lockstep, realtime"
        assert q0.additional_constraints == "2 finite numbers" and not q0.floating_point_range
        for value in (0.0, -1.0, 5e-324, 10.0, 11.0):  # rclpy's range check is the schema's (0, 10]
            result = node.set_parameters([Parameter("gain", value=value)])[0]
            assert result.successful == (0.0 < value <= 10.0), (value, result.reason)
            with pytest.raises(ConfigError) if not 0.0 < value <= 10.0 else nullcontext():
                SCHEMA["gain"].validate(value)
    finally:
        node.destroy_node()


def test_an_integer_for_a_double_is_taken_as_that_double() -> None:
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["x", "--ros-args", "-p", "rate_hz:=250", "-p", "q0:=[1, 2]"])
    node = Node("schema_test_integers", context=ctx)
    try:
        values = declare_schema(node, SCHEMA.values())
        assert (values["rate_hz"], values["q0"]) == (250.0, (1.0, 2.0))
        assert node.get_parameter("rate_hz").type_ is Parameter.Type.DOUBLE
        assert node.set_parameters([Parameter("gain", value=2)])[0].successful  # ros2 param set /n gain 2
        assert node.get_parameter("gain").type_ is Parameter.Type.DOUBLE and node.get_parameter("gain").value == 2.0
        assert not node.set_parameters([Parameter("gain", value=20)])[0].successful  # still its range
        refused = node.set_parameters([Parameter("gain", value="2")])[0]
        assert not refused.successful and "Wrong parameter type" in refused.reason
        declare_schema(node, [ParamSpec("late", ParamType.DOUBLE_ARRAY, (0.0,), "a second schema", live=True)])
        assert node.set_parameters([Parameter("late", value=[3])])[0].successful  # one callback, both schemas
        assert list(node.get_parameter("late").value) == [3.0]
        assert node.set_parameters([Parameter("gain", value=3)])[0].successful
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


class _Mode(Enum):
    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


@dataclass(frozen=True)
class _Config:
    rate_hz: float
    seed: int
    mode: _Mode
    not_a_parameter: str = "kept as given"

    def __post_init__(self) -> None:
        SCHEMA.check_fields(self)


def test_check_fields_converts_each_named_field_keeps_enums_and_refuses_a_bad_one_by_name() -> None:
    config = _Config(rate_hz=500, seed=3, mode=_Mode.REALTIME)
    assert isinstance(config.rate_hz, float) and config.rate_hz == 500.0
    assert config.mode is _Mode.REALTIME and config.not_a_parameter == "kept as given"
    with pytest.raises(ConfigError, match=r"rate_hz = 0\.5 .*\[1, 10000\] Hz"):
        _Config(rate_hz=0.5, seed=3, mode=_Mode.LOCKSTEP)
    with pytest.raises(ConfigError, match="seed"):
        _Config(rate_hz=500.0, seed=-1, mode=_Mode.LOCKSTEP)


#: Names rcl and rmw accept for a node named "n" in the root namespace.
VALID_TOPIC_NAMES = ["/odom", "odom", "a/b", "/a/b_c", "_a", "/_", "a_/b", "A/B9", "~", "~/x", "~/a/b",
                     "/" + "a" * (TOPIC_NAME_MAX - 1)]
#: Names they refuse, and what the check says of each.
INVALID_TOPIC_NAMES = {
    "": "empty", "bad topic": "' ' at index 3", "/a-b": "'-' at index 2", "/é": "'é' at index 1",
    "/a\n": "'\\n' at index 2", "/a//b": "'//'", "/a/": "ends with '/'", "/": "ends with '/'", "~/": "ends with '/'",
    "1a": "'1a' starts with a digit", "/1a": "'1a' starts with a digit", "a/1b": "'1b' starts with a digit",
    "~/1a": "'1a' starts with a digit", "/~x": "'~' at index 1", "~~": "'~' at index 1",
    "~1a": "'~' is not followed by '/'", "~//a": "'//'", "{node}": "substitutions", "/a}": "substitutions",
    "/" + "a" * TOPIC_NAME_MAX: f"{TOPIC_NAME_MAX + 1} characters",
}


@pytest.mark.parametrize("name", VALID_TOPIC_NAMES)
def test_a_valid_topic_name_passes_the_topic_check(name: str) -> None:
    assert topic_name_problem(name) == ""
    assert topic_spec("odom_topic", "/odom", "nav_msgs/msg/Odometry").validate(name) == name


@pytest.mark.parametrize("name", INVALID_TOPIC_NAMES)
def test_an_invalid_topic_name_is_refused_naming_the_parameter_what_is_allowed_and_why(name: str) -> None:
    assert INVALID_TOPIC_NAMES[name] in topic_name_problem(name)
    spec = topic_spec("odom_topic", "/odom", "nav_msgs/msg/Odometry")
    with pytest.raises(ConfigError) as refused:
        spec.validate(name)
    assert refused.value.field == "odom_topic" and refused.value.value == name
    assert str(refused.value).startswith(f"odom_topic = {name!r} is invalid; allowed: {spec.allowed} (")
    assert "tokens of A-Z, a-z, 0-9 and '_'" in spec.allowed


def test_an_absolute_topic_name_is_required_where_asked() -> None:
    assert topic_name_problem("odom", absolute=True) == "it does not start with '/'"
    assert topic_name_problem("~/odom", absolute=True) == "it does not start with '/'"
    assert topic_name_problem("/odom", absolute=True) == ""


def test_the_topic_check_agrees_with_rclpy_on_every_name(context: rclpy.Context) -> None:
    node = Node("n", context=context)
    try:
        # rcl expands {node}; the check accepts no substitution
        for name in [n for n in [*VALID_TOPIC_NAMES, *INVALID_TOPIC_NAMES] if "{" not in n and "}" not in n]:
            try:
                node.destroy_publisher(node.create_publisher(String, name, 1))
                accepted = True
            except NameValidationException:
                accepted = False
            assert accepted == (topic_name_problem(name) == ""), name
    finally:
        node.destroy_node()
