"""Parameter schemas: what every node parameter is, once (pure: no rclpy).

A :class:`ParamSpec` gives one parameter's name, type, default, unit, allowed range or choices,
meaning, and whether it may change while the node runs. A :class:`Schema` is a node's ordered set of
them. The node shells declare their parameters from their schema
(:func:`mm_description.runtime.parameters.declare_schema`), `mm run` checks values against it before any
node starts, and the package READMEs' parameter tables are generated from it
(``python -m mm_bringup.schema_docs``). A bad value raises
:class:`~mm_description.errors.ConfigError` naming the parameter, the value and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, fields, replace
from enum import Enum
from typing import Any

from mm_description.errors import ConfigError


class ParamType(Enum):
    """The ROS parameter types the workspace uses (rcl_interfaces ParameterType, by name)."""

    BOOL = "bool"
    INTEGER = "integer"
    DOUBLE = "double"
    STRING = "string"
    DOUBLE_ARRAY = "double[]"
    STRING_ARRAY = "string[]"

    @property
    def is_array(self) -> bool:
        return self in (ParamType.DOUBLE_ARRAY, ParamType.STRING_ARRAY)


def number(value: float) -> str:
    """`value` as written in a range: whole numbers in full (2147483647, not 2.14748e+09), others with ``:g``."""
    return str(int(value)) if float(value).is_integer() and math.isfinite(value) else f"{value:g}"


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node.

    `default`: the value a node started without it gets (None: it comes from a file, `default_text` says
    which). `range`: closed [low, high] of a number, or of every element of a double array (`low_open`:
    (low, high]). `choices`: the allowed strings. `length`: an array's exact length. `live`: a running
    node accepts a new value (``ros2 param set``); otherwise it is read-only. `allowed_text` replaces the
    generated text of what is allowed, for a `check` that validates more than the range (it returns the
    value it accepts, or raises ConfigError). `finite`: a number must be finite (False: inf and -inf pass the
    type check, the range still applies). `range_per_element` False: an array's range is only what ROS is told
    (a matrix gain's eigenvalues, which its `check` bounds), not a bound of each element.
    """

    name: str
    type: ParamType
    default: Any
    description: str
    unit: str = ""
    range: tuple[float, float] | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()
    length: int | None = None
    live: bool = False
    allowed_text: str = ""
    check: Callable[[Any], Any] | None = None
    default_text: str = ""
    finite: bool = True
    range_per_element: bool = True

    @property
    def allowed(self) -> str:
        """What values are allowed, in words (the text of every refusal)."""
        if self.allowed_text:
            return self.allowed_text
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        if self.choices:
            return " | ".join(self.choices)
        if self.range is not None:
            low, high = self.range
            text = f"{'(' if self.low_open else '['}{number(low)}, {number(high)}]{unit}"
            if self.type is ParamType.DOUBLE_ARRAY:
                count = f"{self.length} numbers" if self.length else "numbers"
                return f"{count}, each in {text}"
            return text
        if self.type is ParamType.DOUBLE_ARRAY:
            return f"{self.length} finite numbers" if self.length else "finite numbers"
        if self.type is ParamType.DOUBLE:
            return "a finite number"
        if self.type is ParamType.BOOL:
            return "true | false"
        if self.type is ParamType.STRING_ARRAY:
            return f"{self.length} strings" if self.length else "a list of strings"
        return "a string"

    @property
    def full_description(self) -> str:
        """The ParameterDescriptor description: meaning, unit, what is allowed, live or read-only."""
        unit = f" [{self.unit}]" if self.unit else ""
        change = "changes live (`ros2 param set`)" if self.live else "read-only"
        return f"{self.description}{unit}; allowed: {self.allowed}; {change}"

    def with_default(self, default: Any) -> ParamSpec:
        """This parameter with another default (a node's base that differs, such as a preset's robot)."""
        return replace(self, default=default)

    def validate(self, value: Any, *, source: str | None = None) -> Any:
        """`value` checked and converted (bool, int, float, str, tuple of float or str); ConfigError naming it."""
        converted = self._convert(value, source)
        if self.check is None:
            return converted
        try:
            return self.check(converted)
        except ConfigError as exc:  # the check's refusal, said where the value came from
            if source is None or exc.source is not None:
                raise
            raise ConfigError(exc.field, exc.value, exc.allowed, source=source) from None

    def _refuse(self, value: Any, source: str | None) -> ConfigError:
        return ConfigError(self.name, value, self.allowed, source=source)

    def _convert(self, value: Any, source: str | None) -> Any:
        t = self.type
        if t is ParamType.BOOL:
            if not isinstance(value, bool):
                raise self._refuse(value, source)
            return value
        if t is ParamType.STRING:
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise self._refuse(value, source)
            return value
        if t in (ParamType.INTEGER, ParamType.DOUBLE):
            return self._scalar(value, value, source)
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
            raise self._refuse(value, source)
        items = list(value)
        if self.length is not None and len(items) != self.length:
            raise self._refuse(items, source)
        if t is ParamType.STRING_ARRAY:
            if not all(isinstance(v, str) for v in items):
                raise self._refuse(items, source)
            return tuple(items)
        return tuple(float(self._scalar(v, items, source, ranged=self.range_per_element)) for v in items)

    def _scalar(self, v: Any, whole: Any, source: str | None, *, ranged: bool = True) -> int | float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self._refuse(whole, source)
        if self.type is ParamType.INTEGER and not float(v).is_integer():
            raise self._refuse(whole, source)
        if math.isnan(v) or (self.finite and not math.isfinite(v)):
            raise self._refuse(whole, source)
        if self.range is not None and ranged:
            low, high = self.range
            if not ((low < v) if self.low_open else (low <= v)) or not v <= high:
                raise self._refuse(whole, source)
        return int(v) if self.type is ParamType.INTEGER else float(v)


class Schema(Mapping[str, ParamSpec]):
    """A node's parameters in declaration order, by name (each name once)."""

    def __init__(self, node: str, specs: Iterable[ParamSpec]) -> None:
        self.node = node
        self._specs: dict[str, ParamSpec] = {}
        for spec in specs:
            if spec.name in self._specs:
                raise ValueError(f"schema {node}: parameter {spec.name!r} is given twice")
            self._specs[spec.name] = spec

    def __getitem__(self, name: str) -> ParamSpec:
        return self._specs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    def default(self, name: str) -> Any:
        """The default of parameter `name`: what a config dataclass's field of that name defaults to."""
        return self._specs[name].default

    def check_fields(self, instance: Any) -> None:
        """Validate, in place, every field of the dataclass `instance` this schema names (frozen too): each takes
        its converted value; an Enum field is checked by its value and kept. ConfigError for the first bad one."""
        for f in fields(instance):
            spec = self._specs.get(f.name)
            if spec is None:
                continue
            value = getattr(instance, f.name)
            checked = spec.validate(value.value if isinstance(value, Enum) else value)
            if not isinstance(value, Enum):
                object.__setattr__(instance, f.name, checked)

    def validate(self, values: Mapping[str, Any], *, source: str | None = None) -> dict[str, Any]:
        """Every parameter validated, the default where `values` has none; ConfigError for an unknown name."""
        for name in values:
            if name not in self._specs:
                raise ConfigError(name, values[name], f"a parameter of {self.node}", source=source)
        return {name: spec.validate(values.get(name, spec.default), source=source)
                for name, spec in self._specs.items()}


#: The longest fully qualified topic name rmw accepts [characters] (RMW_TOPIC_MAX_NAME_LENGTH).
TOPIC_NAME_MAX = 247
#: What a topic-name parameter allows, in words: the ROS 2 name rules rcl and rmw enforce, without substitutions.
TOPIC_NAME_TEXT = ("a ROS 2 topic name: tokens of A-Z, a-z, 0-9 and '_', none starting with a digit, joined by single "
                   f"'/', no trailing '/'; absolute (/a/b, at most {TOPIC_NAME_MAX} characters), relative (a/b) "
                   "or private (~/a)")
_TOKEN_CHARACTERS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_")


def topic_name_problem(name: str, *, absolute: bool = False) -> str:
    """What makes `name` no valid ROS 2 topic name (without ``{}`` substitutions), '' when it is one. `absolute`:
    it must also start with '/'. An absolute name longer than :data:`TOPIC_NAME_MAX` is refused; a relative or
    private one's length depends on the node's namespace (rclpy checks it)."""
    if not name:
        return "it is empty"
    for i, c in enumerate(name):
        if c in "{}":
            return f"it holds {c!r} at index {i} (substitutions are not accepted)"
        if c == "~" and i > 0:
            return f"it holds '~' at index {i} ('~' only starts a private name)"
        if c not in _TOKEN_CHARACTERS and c not in "/~":
            return f"it holds {c!r} at index {i}"
    if absolute and not name.startswith("/"):
        return "it does not start with '/'"
    if name == "~":
        return ""
    if name.endswith("/"):
        return "it ends with '/'"
    if name.startswith("~") and not name.startswith("~/"):
        return "its '~' is not followed by '/'"
    body = name[2:] if name.startswith("~/") else name[1:] if name.startswith("/") else name
    for token in body.split("/"):
        if not token:
            return "it holds '//'"
        if token[0].isdigit():
            return f"its token {token!r} starts with a digit"
    if name.startswith("/") and len(name) > TOPIC_NAME_MAX:
        return f"it has {len(name)} characters"
    return ""


def check_topic_name(field: str, name: str, *, allowed: str = TOPIC_NAME_TEXT, absolute: bool = False,
                     source: str | None = None) -> str:
    """`name` if it is a valid topic name (:func:`topic_name_problem`), else ConfigError naming `field`, what
    `allowed` and what is wrong with it."""
    problem = topic_name_problem(name, absolute=absolute)
    if problem:
        raise ConfigError(field, name, f"{allowed} ({problem})", source=source)
    return name


def topic_spec(name: str, topic_name: str, type_name: str, description: str = "") -> ParamSpec:
    """A topic-name parameter whose default is the contract's name `topic_name` of message type `type_name`."""
    return ParamSpec(name, ParamType.STRING, topic_name,
                     description or f"name of the {type_name} topic (default {topic_name})",
                     allowed_text=TOPIC_NAME_TEXT, check=_topic_check(name))


def _topic_check(name: str) -> Callable[[str], str]:
    def check(value: str) -> str:
        return check_topic_name(name, value)  # the spec's allowed_text, and what is wrong

    return check


def topic_names_check(name: str) -> Callable[[tuple[str, ...]], tuple[str, ...]]:
    """The check of a string-array parameter `name` of topic names: each by :func:`check_topic_name`, named
    ``name[i]``."""
    def check(value: tuple[str, ...]) -> tuple[str, ...]:
        for i, item in enumerate(value):
            check_topic_name(f"{name}[{i}]", item)
        return value

    return check
