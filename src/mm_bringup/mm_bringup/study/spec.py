"""The study file: a YAML document validated field by field (docs/studies.md).

Every error is a :class:`~mm_description.errors.ConfigError` naming the file, the field, the value and
what is allowed; `mm study` exits 2 on it before any sample runs.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any


from mm_control.registry import DEFAULT, names
from mm_description.errors import ConfigError
from mm_description.files import load_yaml
from mm_description.params import apply_overrides, override_keys, PAPER
from mm_sim.bridge_config import BridgeConfig

SAMPLERS = ("random", "lhs", "grid")
#: Distribution name -> the parameters it takes (docs/studies.md gives their meaning).
DISTRIBUTIONS: dict[str, str] = {
    "uniform": "[low, high]",
    "loguniform": "[low, high] with 0 < low (uniform in the logarithm)",
    "normal": "[mean, std]",
    "lognormal": "[median, sigma of the log]",
    "truncnormal": "[mean, std, low, high]",
    "choice": "[value, ...] (each equally likely)",
    "values": "[value, ...] (sample i takes the i-th; as many as samples)",
}
#: Keys of `base` and what each is (the `mm run` options a study may set).
BASE_KEYS = {"trajectory": "name or file", "hardware": "preset or file", "plant": "pybullet or model",
             "duration": "run length [s]", "control_rate": "control rate [Hz]", "gains": "gains file",
             "seed": "radio seed", "robot": "mapping of robot overrides", "model": "mapping of model overrides"}
TOP_KEYS = ("name", "seed", "samples", "sampler", "base", "controllers", "ranges", "vary", "grid_points")
HARDWARE_SECTIONS = ("actuators", "sensors", "link", "contact")
#: The `gains.<node>` of a gain every node of a controller that declares it takes (the file's /** section).
ALL_NODES = "all"
#: `controllers: all`: every registered controller.
ALL_CONTROLLERS = "all"
#: A `gains.<node>.<name>` or `gains.<node>.<name>[i]` key of `vary`.
GAIN_KEY = re.compile(r"^gains\.(?P<node>[a-z_]+)\.(?P<name>[A-Za-z_0-9]+)(\[(?P<index>\d+)\])?$")


@dataclass(frozen=True)
class Distribution:
    """One varied key: `kind` (a key of DISTRIBUTIONS), its `args`, and `points` on a grid axis."""

    key: str
    kind: str
    args: tuple[Any, ...]
    points: int | None = None


@dataclass(frozen=True)
class Base:
    """The `mm run` options every sample starts from."""

    trajectory: str = "paper"
    hardware: str = "paper"
    plant: str = "pybullet"
    duration: float | None = None
    control_rate: float = BridgeConfig.control_rate_hz
    gains: str | None = None
    seed: int = 0
    robot: Mapping[str, float] = field(default_factory=dict)
    model: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class StudySpec:
    """A validated study file."""

    name: str
    seed: int
    samples: int
    sampler: str
    base: Base
    controllers: tuple[str, ...]
    vary: tuple[Distribution, ...]
    grid_points: int
    source: str

    def as_document(self) -> dict[str, Any]:
        """The file as a plain mapping (what study.yaml repeats before the sampled values)."""
        base = {f.name: getattr(self.base, f.name) for f in fields(Base) if getattr(self.base, f.name) is not None}
        base["robot"], base["model"] = dict(self.base.robot), dict(self.base.model)
        vary: dict[str, Any] = {}
        for d in self.vary:
            vary[d.key] = {d.kind: list(d.args), **({"points": d.points} if d.points else {})}
        return {"name": self.name, "seed": self.seed, "samples": self.samples, "sampler": self.sampler,
                "base": base, "controllers": list(self.controllers), "vary": vary, "grid_points": self.grid_points}


def _number(value: object, where: str, source: str, *, integer: bool = False, low: float = -math.inf,
            high: float = math.inf) -> float:
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not math.isfinite(float(value)) or not low <= float(value) <= high:  # type: ignore[arg-type]
        what = "an integer" if integer else "a finite number"
        raise ConfigError(where, value, f"{what} in [{low:g}, {high:g}]", source=source)
    return float(value)  # type: ignore[arg-type]


def _unknown(key: str, allowed: tuple[str, ...] | list[str], where: str, value: object, source: str) -> ConfigError:
    near = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.5)
    hint = f"did you mean {near[0]!r}? " if near else ""
    return ConfigError(where, value, f"{hint}one of {sorted(allowed)}", source=source)


def check_key(key: str, source: str, controllers: tuple[str, ...] = ()) -> None:
    """ConfigError unless `key` names something a sample can vary (the namespaces of docs/studies.md); a gain
    must be one of a node of `controllers` (registered names)."""
    from mm_sim.config import SECTIONS  # noqa: PLC0415 - the hardware file's own sections

    head, _, rest = key.partition(".")
    if key in ("seed", "control_rate"):
        return
    if head in ("robot", "model"):
        if rest not in override_keys():
            raise _unknown(rest, override_keys(), f"vary.{key}", rest, source)
        return
    if head == "hardware":
        section, _, name = rest.partition(".")
        if section not in HARDWARE_SECTIONS:
            raise _unknown(section, HARDWARE_SECTIONS, f"vary.{key}", section, source)
        names = [f.name for f in fields(SECTIONS[section])]
        if name not in names:
            raise _unknown(name, names, f"vary.{key}", name, source)
        return
    if head == "gains":
        _check_gain_key(key, source, controllers)
        return
    if head == "trajectory":
        from mm_control.trajectory import initial_error_key  # noqa: PLC0415

        section, _, name = rest.partition(".")
        if section != "initial_state" or initial_error_key(name) is None:
            raise ConfigError(f"vary.{key}", key, "trajectory.initial_state.platform_error[i] or "
                              "trajectory.initial_state.arm_error[i], i in 0..2 ([m, m, rad]; [rad])", source=source)
        return
    raise ConfigError(f"vary.{key}", key, "a key under robot., model., hardware.<section>., gains.<node>., "
                      "trajectory.initial_state., or seed or control_rate",
                      source=source)


def _check_gain_key(key: str, source: str, controllers: tuple[str, ...]) -> None:
    """A ``gains.<node>.<name>[i]`` key: `node` one of the study's controllers' nodes or ``all``; a gain that
    two nodes of one controller declare is varied as ``gains.all.<name>``, so both take the same value."""
    from mm_control.registry import get  # noqa: PLC0415

    specs = [get(c, option="controllers") for c in controllers]
    nodes = {n.name: n for spec in specs for n in spec.nodes}
    m = GAIN_KEY.match(key)
    if not m or (m["node"] not in nodes and m["node"] != ALL_NODES):
        raise ConfigError(f"vary.{key}", key, f"gains.<node>.<name> or gains.<node>.<name>[i], node one of "
                          f"{[*nodes, ALL_NODES]} ('all': the file's /** section)", source=source)
    if m["node"] == ALL_NODES:
        names = sorted({g for n in nodes.values() for g in n.gains})
    else:
        names = list(nodes[m["node"]].gains)
    if m["name"] not in names:
        raise _unknown(m["name"], names, f"vary.{key}", m["name"], source)
    if m["node"] == ALL_NODES:
        return
    for spec in specs:
        sharing = [n.name for n in spec.nodes if m["name"] in n.gains]
        if m["node"] in sharing and len(sharing) > 1:
            raise ConfigError(f"vary.{key}", key, f"gains.all.{m['name']}{'' if m['index'] is None else '[i]'}: "
                              f"{m['name']} is shared by {' and '.join(sharing)} of {spec.name} "
                              "(the /** section of the gains file)", source=source)


def _distribution(key: str, entry: object, source: str) -> Distribution:
    where = f"vary.{key}"
    if not isinstance(entry, Mapping) or not entry:
        raise ConfigError(where, entry, "a mapping {<distribution>: [...]} with one of " + str(list(DISTRIBUTIONS)),
                          source=source)
    extra = set(entry) - set(DISTRIBUTIONS) - {"points"}
    if extra:
        k = sorted(extra)[0]
        raise _unknown(str(k), [*DISTRIBUTIONS, "points"], f"{where}.{k}", entry[k], source)
    kinds = [k for k in entry if k in DISTRIBUTIONS]
    if len(kinds) != 1:
        raise ConfigError(where, dict(entry), f"exactly one distribution among {list(DISTRIBUTIONS)}", source=source)
    kind = kinds[0]
    args = entry[kind]
    if not isinstance(args, list) or not args:
        raise ConfigError(f"{where}.{kind}", args, DISTRIBUTIONS[kind], source=source)
    points = entry.get("points")
    if points is not None:
        points = int(_number(points, f"{where}.points", source, integer=True, low=1, high=10_000))
    w = f"{where}.{kind}"
    if kind in ("uniform", "loguniform", "normal", "lognormal", "truncnormal"):
        n = {"uniform": 2, "loguniform": 2, "normal": 2, "lognormal": 2, "truncnormal": 4}[kind]
        if len(args) != n:
            raise ConfigError(w, args, DISTRIBUTIONS[kind], source=source)
        a = [_number(v, w, source) for v in args]
        if kind == "uniform" and not a[0] < a[1]:
            raise ConfigError(w, args, "[low, high] with low < high", source=source)
        if kind == "loguniform" and not 0.0 < a[0] < a[1]:
            raise ConfigError(w, args, "[low, high] with 0 < low < high", source=source)
        if kind in ("normal", "truncnormal") and a[1] <= 0.0:
            raise ConfigError(w, args, f"{DISTRIBUTIONS[kind]} with std > 0", source=source)
        if kind == "lognormal" and (a[0] <= 0.0 or a[1] <= 0.0):
            raise ConfigError(w, args, "[median, sigma] with median > 0 and sigma > 0", source=source)
        if kind == "truncnormal" and not a[2] < a[3]:
            raise ConfigError(w, args, "[mean, std, low, high] with low < high", source=source)
        args = a
    return Distribution(key=key, kind=kind, args=tuple(args), points=points)


def _base(data: object, source: str) -> Base:
    if data is None:
        return Base()
    if not isinstance(data, Mapping):
        raise ConfigError("base", data, "a mapping of mm run options " + str(sorted(BASE_KEYS)), source=source)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in BASE_KEYS:
            raise _unknown(str(key), list(BASE_KEYS), f"base.{key}", value, source)
        if value is None:  # YAML null: the option's default
            continue
        where = f"base.{key}"
        if key in ("trajectory", "hardware", "gains"):
            if not isinstance(value, str) or not value:
                raise ConfigError(where, value, BASE_KEYS[key], source=source)
            kwargs[key] = value
        elif key == "plant":
            if value not in ("pybullet", "model"):
                raise ConfigError(where, value, "pybullet or model", source=source)
            kwargs[key] = value
        elif key == "duration":
            kwargs[key] = _number(value, where, source, low=1e-3, high=1e6)
        elif key == "control_rate":
            kwargs[key] = _number(value, where, source, low=1.0, high=10_000.0)
        elif key == "seed":
            kwargs[key] = int(_number(value, where, source, integer=True, low=0, high=2**31 - 1))
        else:  # robot, model
            if not isinstance(value, Mapping):
                raise ConfigError(where, value, "a mapping of RobotParams overrides", source=source)
            try:
                apply_overrides(PAPER, value, option=where)
            except ConfigError as err:
                raise ConfigError(err.field, err.value, err.allowed, source=source) from None
            kwargs[key] = dict(value)
    return Base(**kwargs)


def parse_study(data: object, *, source: str = "<mapping>") -> StudySpec:
    """A :class:`StudySpec` from the parsed YAML; ConfigError naming `source`, field, value and what is allowed."""
    if not isinstance(data, Mapping):
        raise ConfigError("study", data, "a mapping with keys " + str(list(TOP_KEYS)), source=source)
    for key in data:
        if key not in TOP_KEYS:
            raise _unknown(str(key), TOP_KEYS, str(key), data[key], source)
    name = data.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ConfigError("name", name, "a name of letters, digits, '_', '-', '.'", source=source)
    seed = int(_number(data.get("seed", 0), "seed", source, integer=True, low=0, high=2**32 - 1))
    sampler = data.get("sampler", "random")
    if sampler not in SAMPLERS:
        raise ConfigError("sampler", sampler, str(list(SAMPLERS)), source=source)
    grid_points = int(_number(data.get("grid_points", 3), "grid_points", source, integer=True, low=1, high=10_000))
    controllers = _controllers(data.get("controllers", [DEFAULT]), source)
    vary_data = data.get("vary") or {}
    if not isinstance(vary_data, Mapping):
        raise ConfigError("vary", vary_data, "a mapping of keys to distributions", source=source)
    vary = list(_from_ranges(data.get("ranges"), source))
    for key, entry in vary_data.items():
        check_key(str(key), source, tuple(controllers))
        d = _distribution(str(key), entry, source)
        at = [i for i, v in enumerate(vary) if v.key == d.key]
        if at:  # an explicit entry replaces the range of the same key, in its place
            vary[at[0]] = d
        else:
            vary.append(d)
    base = _base(data.get("base"), source)
    if sampler == "grid":
        size = 1
        for d in vary:
            size *= grid_axis_length(d, grid_points)
        samples = data.get("samples", size)
        if samples != size:
            raise ConfigError("samples", samples, f"{size}, the size of the grid (or leave it out)", source=source)
    else:
        samples = int(_number(data.get("samples"), "samples", source, integer=True, low=1, high=1_000_000))
    for d in vary:
        if d.kind == "values" and sampler != "grid" and len(d.args) != samples:
            raise ConfigError(f"vary.{d.key}.values", list(d.args), f"{samples} values, one per sample",
                              source=source)
    return StudySpec(name=name, seed=seed, samples=int(samples), sampler=str(sampler), base=base,
                     controllers=tuple(controllers), vary=tuple(vary), grid_points=grid_points, source=source)


def _controllers(value: object, source: str) -> list[str]:
    """The study's `controllers`: registered names, distinct (one name alone may be given as a string), or
    ``all``: every registered controller, the registry's default first (the one the others are paired with)."""
    known = names()
    if value == ALL_CONTROLLERS:
        return sorted(known, key=lambda name: name != DEFAULT)
    controllers = [value] if isinstance(value, str) else value
    if not isinstance(controllers, list) or not controllers or any(c not in known for c in controllers) \
            or len(set(controllers)) != len(controllers):
        raise ConfigError("controllers", value, f"a list of distinct registered controllers among {list(known)} "
                          f"(`mm controllers` lists them), or {ALL_CONTROLLERS!r}", source=source)
    return controllers


def _from_ranges(name: object, source: str) -> list[Distribution]:
    """`ranges: <preset or hardware file>`: a uniform over each range of that file, a choice over each choice."""
    if name is None:
        return []
    from mm_sim.config import PRESET_NAMES, load_hardware_file, load_preset  # noqa: PLC0415

    if not isinstance(name, str) or not (name in PRESET_NAMES or Path(name).suffix in (".yaml", ".yml")):
        raise ConfigError("ranges", name, f"a preset among {list(PRESET_NAMES)} or a hardware YAML file",
                          source=source)
    try:
        hw = load_preset(name) if name in PRESET_NAMES else load_hardware_file(name)
    except OSError as exc:
        raise ConfigError("ranges", name, f"a readable hardware file ({exc.strerror})", source=source) from None
    if not hw.ranges:
        raise ConfigError("ranges", name, "a hardware file with a `ranges:` section", source=source)
    return [Distribution(key=r.key, kind="choice", args=r.choices) if r.choices else
            Distribution(key=r.key, kind="uniform", args=(r.low, r.high)) for r in hw.ranges]


def grid_axis_length(d: Distribution, grid_points: int) -> int:
    """Points of `d` on a grid: every value of a discrete one, `points` (or `grid_points`) of a continuous one."""
    if d.kind in ("choice", "values"):
        return len(d.args)
    return int(d.points or grid_points)


def load_study(path: str | Path) -> StudySpec:
    """Read and validate a study file."""
    p = Path(path)
    return parse_study(load_yaml(p, what="study file"), source=str(p))
