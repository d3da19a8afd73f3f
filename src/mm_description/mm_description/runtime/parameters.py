"""A node's ROS parameters declared from its :class:`mm_description.schema.Schema` and read back validated.

Each parameter gets a ParameterDescriptor with its type, its description (meaning, unit, what is allowed,
live or read-only), its range, ``additional_constraints`` (what the schema's check enforces, in words: the
text of its refusals) and ``read_only`` unless the spec is live. The range is what the check enforces:
rclpy enforces a FloatingPointRange or IntegerRange on a number (an array's is the schema's to check); an
open bound, which a range cannot say, is given as the nearest allowed value (``(0, 10]`` as
``[5e-324, 10]``, the smallest positive double); an array whose check bounds something else than its
elements (a matrix gain's eigenvalues) gets no range. Every value, a default or an override, is then
validated by its spec: ConfigError naming the parameter and its range.

Numbers as ROS users type them: an integer (``ros2 param set /node kx 2``, ``-p kx:=2``, ``kx: 2`` in a
params file) or a list of integers, given to a double or double-array parameter, is taken as that double
(array). On a running node a pre-set callback converts it (one per node: rclpy concatenates what several
return); an override is converted before the declaration.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from mm_description.schema import ParamSpec, ParamType

#: rcl_interfaces ParameterType of each schema type, and rclpy's for a parameter declared without a value.
_ROS_TYPE = {
    ParamType.BOOL: (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL),
    ParamType.INTEGER: (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    ParamType.DOUBLE: (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    ParamType.STRING: (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    ParamType.DOUBLE_ARRAY: (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY),
    ParamType.STRING_ARRAY: (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of `spec`: name, type, full description, range and additional constraints as the
    schema's check enforces them, read_only unless live."""
    d = ParameterDescriptor(name=spec.name, type=_ROS_TYPE[spec.type][0], description=spec.full_description,
                            read_only=not spec.live,
                            additional_constraints="one of: " + ", ".join(spec.choices) if spec.choices
                            else spec.allowed)
    if spec.range is not None and (spec.type is not ParamType.DOUBLE_ARRAY or spec.range_per_element):
        low, high = spec.range
        if spec.type in (ParamType.DOUBLE, ParamType.DOUBLE_ARRAY):
            start = math.nextafter(float(low), math.inf) if spec.low_open else float(low)
            d.floating_point_range = [FloatingPointRange(from_value=start, to_value=float(high), step=0.0)]
        elif spec.type is ParamType.INTEGER:
            d.integer_range = [IntegerRange(from_value=int(low) + 1 if spec.low_open else int(low),
                                            to_value=int(high), step=0)]
    return d


#: rclpy's type of an integer given to a double (array) parameter, and the type it is taken as.
_AS_DOUBLE = {Parameter.Type.INTEGER: Parameter.Type.DOUBLE, Parameter.Type.INTEGER_ARRAY: Parameter.Type.DOUBLE_ARRAY}
#: rclpy's type of each schema type that takes integers.
_DOUBLE_TYPES = {ParamType.DOUBLE: Parameter.Type.DOUBLE, ParamType.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY}
#: The double and double-array parameters of each node declared by :func:`declare_schema`, by name: type.
_DOUBLES: weakref.WeakKeyDictionary[Node, dict[str, ParamType]] = weakref.WeakKeyDictionary()


def as_double(parameter: Parameter, param_type: ParamType | None) -> Parameter:
    """`parameter` as a double (array) when it is an integer (array) given to a parameter of `param_type`
    DOUBLE (DOUBLE_ARRAY), else `parameter` itself."""
    target = _AS_DOUBLE.get(parameter.type_)
    if target is None or _DOUBLE_TYPES.get(param_type) is not target:
        return parameter
    value = float(parameter.value) if target is Parameter.Type.DOUBLE else [float(v) for v in parameter.value]
    return Parameter(parameter.name, target, value)


def _take_integers_as_doubles(node: Node, specs: list[ParamSpec]) -> dict[str, Any]:
    """Convert `node`'s integer overrides of `specs`' doubles and register the pre-set callback that converts later
    sets (once per node); the overrides of `specs`, by name (rclpy Parameters)."""
    overrides = getattr(node, "_parameter_overrides", None)
    overrides = overrides if isinstance(overrides, dict) else {}
    for spec in specs:
        if spec.name in overrides:
            overrides[spec.name] = as_double(overrides[spec.name], spec.type)
    doubles = {s.name: s.type for s in specs if s.type in _DOUBLE_TYPES}
    ours = {s.name: overrides[s.name] for s in specs if s.name in overrides}
    if node in _DOUBLES:
        _DOUBLES[node].update(doubles)
        return ours
    _DOUBLES[node] = doubles
    registered = weakref.ref(node)

    def convert(parameters: list[Parameter]) -> list[Parameter]:
        owner = registered()
        types = _DOUBLES.get(owner, {}) if owner is not None else {}
        return [as_double(p, types.get(p.name)) for p in parameters]

    node.add_pre_set_parameters_callback(convert)
    return ours


def _ros_default(spec: ParamSpec, default: Any) -> Any:
    """`default` as rclpy declares it: floats for doubles, lists for arrays; an empty array by its type alone."""
    if spec.type.is_array:
        values = list(default)
        if not values:  # an empty list has no ROS type of its own
            return _ROS_TYPE[spec.type][1]
        return [float(v) for v in values] if spec.type is ParamType.DOUBLE_ARRAY else [str(v) for v in values]
    if spec.type is ParamType.DOUBLE:
        return float(default)
    return default


def _value(spec: ParamSpec, value: Any) -> Any:
    """A declared parameter's value as the schema checks it (rclpy gives arrays as array('d'), unset as None)."""
    if spec.type.is_array:
        return [] if value is None else list(value)
    return value


def declare_schema(node: Node, specs: Iterable[ParamSpec], *, defaults: Mapping[str, Any] | None = None,
                   source: str | None = None) -> dict[str, Any]:
    """Declare every parameter of `specs` on `node` in one call (one /parameter_events message), and return
    their values validated by the schema (by name, in order).

    `defaults` replace the specs' defaults (those a file gives: the gains file, a hardware preset's robot). An
    integer (array) for a double (array) is taken as that double (array), in the declaration and on every later set.
    Raises ConfigError naming the parameter and what is allowed, before the declaration (a value rclpy's range
    or type check would refuse too).
    """
    specs = list(specs)
    given = dict(defaults or {})
    overrides = _take_integers_as_doubles(node, specs)
    for spec in specs:  # refused in the schema's words before rclpy's own type or range check
        value = overrides[spec.name].value if spec.name in overrides else given.get(spec.name, spec.default)
        spec.validate(_value(spec, value), source=source)
    declared = node.declare_parameters("", [
        (spec.name, _ros_default(spec, given.get(spec.name, spec.default)), descriptor(spec)) for spec in specs])
    return {spec.name: spec.validate(_value(spec, p.value), source=source) for spec, p in zip(specs, declared)}
