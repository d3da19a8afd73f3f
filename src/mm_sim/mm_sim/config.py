"""Configuration of the simulated hardware: frozen, self-validating dataclasses and the YAML presets.

A *preset* (``mm_sim/presets/<name>.yaml``) chooses how the actuators, sensors and radio behave:

- :class:`ActuatorConfig`: which physical effects of the motors are on (reflected rotor inertia,
  viscous and Coulomb friction, torque and speed saturation). The *values* (armature, friction
  coefficients, limits) live once, in :class:`mm_description.params.RobotParams`; a preset's
  ``robot`` mapping changes them for the simulated robot only (the controllers' model is set apart,
  by ``mm run --model``).
- :class:`SensorConfig`: encoder and servo resolution, velocity estimation, odometry source.
- :class:`LinkConfig`: the Zigbee radio, both directions, in seconds (:class:`LinkTicks` at a control rate).
- :class:`ContactConfig`: ground contact of the PyBullet plant.

Every field is validated on construction; an invalid value raises
:class:`mm_description.errors.ConfigError` naming the field, the value and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import Any

from mm_description.errors import ConfigError
from mm_description.files import load_yaml
from mm_description.params import PAPER, RobotParams, apply_overrides

PRESET_NAMES: tuple[str, ...] = ("paper", "paper_no_coulomb", "paper_fitted", "ideal")


class VelocityEstimate(Enum):
    """How joint and wheel velocities are reported.

    EXACT: the plant's true rates. DIFFERENCING: count difference over one control tick divided by
    the tick period, then a first-order low-pass filter (time constant ``velocity_filter_tau_s``).
    """

    EXACT = "exact"
    DIFFERENCING = "differencing"


class OdometrySource(Enum):
    """Where ``/odom`` comes from. TRUTH: the plant's exact pose and twist. ENCODERS: the
    microcontroller's dead reckoning from the (quantized) wheel encoder counts."""

    TRUTH = "truth"
    ENCODERS = "encoders"


def _check_number(name: str, value: object, *, lower: float, upper: float = math.inf,
                  lower_open: bool = False, integer: bool = False) -> None:
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type:
        raise ConfigError(name, value, "an integer" if integer else "a finite number")
    v = float(value)  # type: ignore[arg-type]
    if not math.isfinite(v) or (v <= lower if lower_open else v < lower) or v > upper:
        lo = "(" if lower_open else "["
        raise ConfigError(name, value, f"{lo}{lower:g}, {upper:g}]")


def _check_bool(name: str, value: object) -> None:
    if not isinstance(value, bool):
        raise ConfigError(name, value, "true or false")


#: The largest command scale a hardware file may set (ActuatorConfig.*_command_scale).
MAX_COMMAND_SCALE = 1000.0
#: The largest current-loop bandwidth a hardware file may set [Hz] (ActuatorConfig.*_current_bandwidth_hz).
MAX_CURRENT_BANDWIDTH_HZ = 1.0e5


class Drive(Enum):
    """What the motor drivers turn a torque command into.

    TORQUE: an ideal current drive, the commanded torque (within the saturation envelope). VOLTAGE: PWM
    on the supply, as the ATmega32 of Section 5 does: duty u = tau_cmd / T_s clipped to [-1, 1], and the
    DC motor delivers tau = T_s (u - omega / omega_0), so the back-EMF adds a damping T_s / omega_0
    (6 / 6.6 = 0.9 N m s/rad at an MX-64T output, 0.5 / 20.9 = 0.024 N m s/rad at a wheel). CURRENT: a
    current loop of finite bandwidth f_c (the MX-64's current-based torque mode): the torque drive's torque
    through a first-order lag of time constant 1 / (2 pi f_c), discretized exactly at the physics step.
    """

    TORQUE = "torque"
    VOLTAGE = "voltage"
    CURRENT = "current"


@dataclass(frozen=True, kw_only=True)
class ActuatorConfig:
    """Which motor effects the plant applies (values from :class:`RobotParams`).

    `armature`: reflected rotor inertia of the servos (``servo_armature``) and wheel motors
    (``wheel_armature``). `viscous`: viscous joint friction tau = -b omega. `coulomb`: Coulomb
    friction, smooth: tau = -tau_c tanh(omega / `coulomb_velocity_scale`) [rad/s].
    `torque_saturation`: |tau| <= stall torque. `speed_saturation`: the DC-motor torque-speed
    envelope, tau in [-T_s (1 + omega/omega_0), T_s (1 - omega/omega_0)] (clipped to +-T_s), which
    makes omega_0 (the no-load speed limit) the top speed. `drive`: see :class:`Drive` (the saturation
    switches apply to the torque drive; a voltage drive saturates at full duty by construction), for both
    groups unless `wheel_drive` (the two wheel motors) or `servo_drive` (the three MX-64T) names another.
    `wheel_command_scale`, `servo_command_scale`: the factor between the controller's torque command and
    the torque the group's driver is asked for (Section 5 turns torques into PWM through a map it does not
    give; 1: the command is the torque). `rolling_resistance`: the tyres' rolling-resistance coefficient c_rr
    (dimensionless): the floor resists the platform with c_rr m g (m the whole robot's mass), applied as a
    Coulomb-like torque c_rr m g r / 2 at each driven wheel, on both plants, whatever `coulomb` says.
    `wheel_current_bandwidth_hz`, `servo_current_bandwidth_hz`: each group's current-loop bandwidth f_c [Hz]
    when its drive is ``current``.
    """

    armature: bool = True
    viscous: bool = True
    coulomb: bool = True
    coulomb_velocity_scale: float = 0.05
    torque_saturation: bool = True
    speed_saturation: bool = True
    drive: Drive = Drive.TORQUE
    wheel_drive: Drive | None = None
    servo_drive: Drive | None = None
    wheel_command_scale: float = 1.0
    servo_command_scale: float = 1.0
    rolling_resistance: float = 0.0
    wheel_current_bandwidth_hz: float = 1000.0
    servo_current_bandwidth_hz: float = 1000.0

    def __post_init__(self) -> None:
        for name in ("armature", "viscous", "coulomb", "torque_saturation", "speed_saturation"):
            _check_bool(name, getattr(self, name))
        if not isinstance(self.drive, Drive):
            raise ConfigError("drive", self.drive, str([d.value for d in Drive]))
        for name in ("wheel_drive", "servo_drive"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), Drive):
                raise ConfigError(name, getattr(self, name), str([d.value for d in Drive]) + " or null (the drive)")
        _check_number("coulomb_velocity_scale", self.coulomb_velocity_scale, lower=0.0, upper=10.0, lower_open=True)
        for name in ("wheel_command_scale", "servo_command_scale"):
            _check_number(name, getattr(self, name), lower=0.0, upper=MAX_COMMAND_SCALE, lower_open=True)
        _check_number("rolling_resistance", self.rolling_resistance, lower=0.0, upper=0.1)
        for name in ("wheel_current_bandwidth_hz", "servo_current_bandwidth_hz"):
            _check_number(name, getattr(self, name), lower=0.0, upper=MAX_CURRENT_BANDWIDTH_HZ, lower_open=True)

    @property
    def wheel(self) -> Drive:
        """The wheel motors' drive."""
        return self.drive if self.wheel_drive is None else self.wheel_drive

    @property
    def servo(self) -> Drive:
        """The servos' drive."""
        return self.drive if self.servo_drive is None else self.servo_drive


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """What the microcontrollers measure.

    `wheel_counts_per_rev`: encoder counts per wheel revolution (E4P-100: 100 CPR x 4 quadrature x
    30:1 gear = 12000); 0 = exact angle. `servo_counts_per_rev`: MX-64T position resolution (4096);
    0 = exact. `velocity`: see :class:`VelocityEstimate`. `velocity_filter_tau_s`: time constant of
    the first-order low-pass on the difference quotient [s]; 0 = no filter. `odometry`: see
    :class:`OdometrySource`.
    """

    wheel_counts_per_rev: int = 12000
    servo_counts_per_rev: int = 4096
    velocity: VelocityEstimate = VelocityEstimate.DIFFERENCING
    velocity_filter_tau_s: float = 0.01
    odometry: OdometrySource = OdometrySource.ENCODERS

    def __post_init__(self) -> None:
        _check_number("wheel_counts_per_rev", self.wheel_counts_per_rev, lower=0, upper=1e9, integer=True)
        _check_number("servo_counts_per_rev", self.servo_counts_per_rev, lower=0, upper=1e9, integer=True)
        if not isinstance(self.velocity, VelocityEstimate):
            raise ConfigError("velocity", self.velocity, str([v.value for v in VelocityEstimate]))
        if not isinstance(self.odometry, OdometrySource):
            raise ConfigError("odometry", self.odometry, str([v.value for v in OdometrySource]))
        _check_number("velocity_filter_tau_s", self.velocity_filter_tau_s, lower=0.0, upper=10.0)


@dataclass(frozen=True, kw_only=True)
class LinkTicks:
    """A :class:`LinkConfig` at one control rate, in whole control ticks: what the radio channels of
    :mod:`mm_sim.link` and :mod:`mm_sim.batched_link` run on (:meth:`LinkConfig.in_ticks` makes it)."""

    command_latency_ticks: int = 1
    command_jitter_ticks: int = 0
    command_loss: float = 0.0
    command_period_ticks: int = 1
    sensor_latency_ticks: int = 0
    sensor_jitter_ticks: int = 0
    sensor_loss: float = 0.0
    sensor_period_ticks: int = 1


def ticks_at_least(seconds: float, control_dt: float) -> int:
    """The whole control ticks that cover `seconds` [s] at the period `control_dt` [s]: rounded up, since a
    board acts on a tick boundary (a time within 1e-9 of a whole tick counts as that tick)."""
    return max(0, math.ceil(float(seconds) / float(control_dt) - 1e-9))


@dataclass(frozen=True, kw_only=True)
class LinkConfig:
    """The Zigbee radio between the controller PC and the microcontrollers, in seconds.

    Per direction (``command``: PC -> robot, ``sensor``: robot -> PC): `*_latency_s` fixed delay;
    `*_jitter_s` the most extra delay, drawn uniformly from the whole ticks up to it; `*_loss` probability
    that a packet is lost [0, 1); `*_period_s` the shortest interval between two packets (0: one every
    control tick). A receiver holds the newest packet it has received (by send time). At a control rate
    each time is rounded up to whole ticks (:meth:`in_ticks`).
    """

    command_latency_s: float = 0.002
    command_jitter_s: float = 0.0
    command_loss: float = 0.0
    command_period_s: float = 0.0
    sensor_latency_s: float = 0.0
    sensor_jitter_s: float = 0.0
    sensor_loss: float = 0.0
    sensor_period_s: float = 0.0

    def __post_init__(self) -> None:
        for side in ("command", "sensor"):
            for what in ("latency_s", "jitter_s", "period_s"):
                _check_number(f"{side}_{what}", getattr(self, f"{side}_{what}"), lower=0.0, upper=10.0)
            loss = getattr(self, f"{side}_loss")
            _check_number(f"{side}_loss", loss, lower=0.0, upper=1.0)
            if float(loss) >= 1.0:
                raise ConfigError(f"{side}_loss", loss, "[0, 1)")

    def in_ticks(self, control_dt: float) -> LinkTicks:
        """This radio at the control period `control_dt` [s]: latency, jitter and period rounded up to whole
        ticks (:func:`ticks_at_least`), a period of at least one tick."""
        def side(name: str) -> dict[str, Any]:
            return {f"{name}_latency_ticks": ticks_at_least(getattr(self, f"{name}_latency_s"), control_dt),
                    f"{name}_jitter_ticks": ticks_at_least(getattr(self, f"{name}_jitter_s"), control_dt),
                    f"{name}_loss": float(getattr(self, f"{name}_loss")),
                    f"{name}_period_ticks": max(1, ticks_at_least(getattr(self, f"{name}_period_s"), control_dt))}
        return LinkTicks(**side("command"), **side("sensor"))


@dataclass(frozen=True, kw_only=True)
class ContactConfig:
    """Ground contact of the PyBullet plant. `wheel_friction`: Coulomb coefficient of the rubber
    wheels on the floor (the casters are frictionless). `solver_iterations`: PyBullet's constraint
    solver iterations per step."""

    wheel_friction: float = 1.0
    solver_iterations: int = 50

    def __post_init__(self) -> None:
        _check_number("wheel_friction", self.wheel_friction, lower=0.0, upper=10.0, lower_open=True)
        _check_number("solver_iterations", self.solver_iterations, lower=1, upper=10000, integer=True)


@dataclass(frozen=True)
class Range:
    """The plausible values of one uncertain quantity, with where they come from.

    `key`: ``robot.<RobotParams field>`` or ``hardware.<section>.<field>`` (the keys of a study's
    ``vary``). `low`, `high`: a closed interval (numbers), or `choices` (for a switch or a mode).
    `source`: the data sheet, identification or measurement the bounds come from.
    """

    key: str
    source: str
    low: float | None = None
    high: float | None = None
    choices: tuple[Any, ...] = ()


@dataclass(frozen=True, kw_only=True)
class HardwareConfig:
    """One complete preset: the simulated robot (Table I with the preset's `robot` overrides) and the four sections."""

    name: str
    robot: RobotParams = PAPER
    actuators: ActuatorConfig = field(default_factory=ActuatorConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    ranges: tuple[Range, ...] = ()

    def value_of(self, key: str) -> Any:
        """Today's value of a ``robot.*`` or ``hardware.<section>.<field>`` key (an enum as its name)."""
        head, _, rest = key.partition(".")
        if head == "robot":
            return getattr(self.robot, rest)
        section, _, name = rest.partition(".")
        value = getattr(getattr(self, section), name)
        return value.value if isinstance(value, Enum) else value


#: The sections of a hardware file and the dataclass of each.
SECTIONS: dict[str, type] = {"actuators": ActuatorConfig, "sensors": SensorConfig, "link": LinkConfig,
                              "contact": ContactConfig}
_ENUMS: dict[str, type[Enum]] = {"velocity": VelocityEstimate, "odometry": OdometrySource, "drive": Drive,
                                  "wheel_drive": Drive, "servo_drive": Drive}
#: Enum fields that may be null (a group's drive: null is the shared `drive`).
_NULLABLE = frozenset({"wheel_drive", "servo_drive"})


def _section(cls: type, data: object, source: str, section: str) -> Any:
    if data is None:
        return cls()
    if not isinstance(data, dict):
        raise ConfigError(section, data, "a mapping", source=source)
    names = {f.name for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in names:
            raise ConfigError(f"{section}.{key}", value, f"one of {sorted(names)}", source=source)
        if key in _ENUMS and not (value is None and key in _NULLABLE):
            try:
                value = _ENUMS[key](value)
            except ValueError:
                allowed = str([v.value for v in _ENUMS[key]]) + (" or null" if key in _NULLABLE else "")
                raise ConfigError(f"{section}.{key}", value, allowed, source=source) from None
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except ConfigError as err:
        raise ConfigError(f"{section}.{err.field}", err.value, err.allowed, source=source) from None


def preset_path(name: str) -> Path:
    """Path of a packaged preset YAML file."""
    if name not in PRESET_NAMES:
        raise ConfigError("hardware", name, f"one of {list(PRESET_NAMES)}")
    return Path(str(resources.files("mm_sim") / "presets" / f"{name}.yaml"))


def _extend(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Resolve ``extends: <preset>``: the named packaged preset, section by section updated with `data`."""
    base_name = data.get("extends")
    if base_name is None:
        return data
    if base_name not in PRESET_NAMES:
        raise ConfigError("extends", base_name, f"one of {list(PRESET_NAMES)}", source=source)
    base_path = preset_path(base_name)
    base = _extend(load_yaml(base_path, what="hardware preset"), str(base_path))
    merged: dict[str, Any] = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for key, value in data.items():
        if key == "extends":
            continue
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key].update(value)
        else:
            merged[key] = value
    return merged


def parse_hardware(data: object, *, name: str, source: str = "<mapping>") -> HardwareConfig:
    """Build a :class:`HardwareConfig` from a mapping (the parsed YAML).

    ``extends: <preset>`` starts from a packaged preset and updates it section by section.
    """
    if not isinstance(data, dict):
        raise ConfigError("preset", data, "a mapping with sections " + str(sorted(SECTIONS)), source=source)
    data = _extend(data, source)
    unknown = set(data) - set(SECTIONS) - {"robot", "ranges"}
    if unknown:
        key = sorted(unknown)[0]
        raise ConfigError(key, data[key], f"one of {sorted(set(SECTIONS) | {'robot', 'ranges'})}", source=source)
    overrides = data.get("robot") or {}
    if not isinstance(overrides, dict):
        raise ConfigError("robot", overrides, "a mapping of RobotParams fields (the simulated robot only)",
                          source=source)
    try:
        robot = apply_overrides(PAPER, overrides, option="robot")
    except ConfigError as err:
        raise ConfigError(err.field, err.value, err.allowed, source=source) from None
    sections = {key: _section(cls, data.get(key), source, key) for key, cls in SECTIONS.items()}
    hw = HardwareConfig(name=name, robot=robot, **sections)
    return replace(hw, ranges=_ranges(data.get("ranges"), hw, source))


def _ranges(data: object, hw: HardwareConfig, source: str) -> tuple[Range, ...]:
    """The `ranges:` section: {key: {range: [low, high] | choice: [...], source: text}}.

    A range need not hold the file's own value: a file that extends a preset may set a value outside the
    preset's plausible range on purpose (the shipped presets' values lie inside theirs, a test checks it)."""
    if data is None:
        return ()
    if not isinstance(data, dict):
        raise ConfigError("ranges", data, "a mapping {key: {range: [low, high], source: ...}}", source=source)
    out = []
    for key, entry in data.items():
        where = f"ranges.{key}"
        head, _, rest = str(key).partition(".")
        section, _, name = rest.partition(".")
        known = (head == "robot" and rest in {f.name for f in fields(RobotParams)}) or (
            head == "hardware" and section in SECTIONS and name in {f.name for f in fields(SECTIONS[section])})
        if not known:
            raise ConfigError(where, key, "robot.<RobotParams field> or hardware.<section>.<field>", source=source)
        if not isinstance(entry, dict) or not isinstance(entry.get("source"), str) or not entry["source"].strip() \
                or len(set(entry) & {"range", "choice"}) != 1 or set(entry) - {"range", "choice", "source"}:
            raise ConfigError(where, entry, "{range: [low, high] or choice: [...], source: <where the bounds come "
                              "from>}", source=source)
        if "range" in entry:
            r = entry["range"]
            ok = isinstance(r, list) and len(r) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in r)
            if not ok or not r[0] < r[1]:
                raise ConfigError(f"{where}.range", r, "[low, high] with low < high", source=source)
            out.append(Range(key=str(key), source=entry["source"], low=float(r[0]), high=float(r[1])))
        else:
            c = entry["choice"]
            if not isinstance(c, list) or len(c) < 2 or len(set(map(str, c))) != len(c):
                raise ConfigError(f"{where}.choice", c, "two or more distinct values", source=source)
            out.append(Range(key=str(key), source=entry["source"], choices=tuple(c)))
    return tuple(out)


def load_preset(name: str) -> HardwareConfig:
    """Load the packaged preset `name` (one of :data:`PRESET_NAMES`)."""
    path = preset_path(name)
    return parse_hardware(load_yaml(path, what="hardware preset"), name=name, source=str(path))


def load_hardware_file(path: str | Path) -> HardwareConfig:
    """Load a preset from any YAML file (same schema as the packaged ones)."""
    p = Path(path)
    return parse_hardware(load_yaml(p, what="hardware file"), name=p.stem, source=str(p))
