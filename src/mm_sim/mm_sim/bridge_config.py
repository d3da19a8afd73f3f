"""Configuration of the bridge node: one frozen, validated dataclass (no ROS).

The node declares one ROS parameter per field (same name, same default; the descriptors carry the
description, unit and range listed in :data:`PARAMETERS`) and builds a :class:`BridgeConfig` from
them; an invalid value fails at start with a :class:`~mm_description.errors.ConfigError` that names
the parameter, the value and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import Enum
from typing import Any

from mm_description import topics
from mm_description.errors import ConfigError
from mm_sim.config import PRESET_NAMES
from mm_sim.plant import PlantKind
from mm_sim.rate import K_DR_PAPER


class Mode(Enum):
    """LOCKSTEP: publish t_k, wait for both commands stamped t_k, then step (reproducible).
    REALTIME: the plant follows the wall clock (mm_sim.realtime): each period with the newest command;
    a late tick steps every period that elapsed; the motor drivers' watchdog zeroes stale commands."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


@dataclass(frozen=True)
class Spec:
    """One parameter: `description` (with unit), numeric range or choices."""

    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()


def _number(value: float) -> str:
    """`value` as written in a range: whole numbers in full (2147483647, not 2.14748e+09)."""
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


PARAMETERS: dict[str, Spec] = {
    "plant": Spec("physics: pybullet (contacts) or model (mm_description's exact constrained model, RK4)",
                  choices=tuple(k.value for k in PlantKind)),
    "hardware": Spec("hardware preset: paper (Section 5 sensors, motors, radio) or ideal (exact, instantaneous)",
                     choices=PRESET_NAMES),
    "hardware_file": Spec("optional preset YAML file replacing `hardware` ('' = use `hardware`)"),
    "control_rate_hz": Spec("control (sensor and command) rate [Hz]", 1.0, 10000.0),
    "physics_rate_hz": Spec("physics step rate [Hz]; a whole multiple of control_rate_hz", 1.0, 100000.0),
    "mode": Spec("lockstep or realtime", choices=tuple(m.value for m in Mode)),
    "lockstep_timeout_s": Spec("lockstep: wall-clock wait for the commands of a tick before the watchdog policy [s]",
                               1e-3, 600.0),
    "first_tick_timeout_s": Spec("lockstep with wait_for_graph: wall-clock wait for the commands of the first "
                                 "tick [s]. DDS discovery may still be matching the controllers' writers with this "
                                 "node's readers when every endpoint is already visible in the graph", 1e-3, 600.0),
    "watchdog_timeout_s": Spec("motor-driver watchdog: a held command older than this is replaced by zero torque "
                               "(sim time, which follows the wall clock in realtime) [s]", 1e-3, 60.0),
    "seed": Spec("seed of the radio's random generator [-]", 0, 2**31 - 1),
    "duration_s": Spec("stop and exit 0 when sim time reaches this [s]; 0 = run forever", 0.0, 1e7),
    "q0": Spec("initial state [x m, y m, phi rad, q1 rad, q2 rad, q3 rad] of C in odom and the arm"),
    "K_dr": Spec("diagonal of the arm law's K_dr, for the control-rate check only [N m s/rad]"),
    "wait_for_graph": Spec("before the first tick, wait until both effort topics have a publisher and "
                           "joint_states and odom have a subscriber"),
    "wait_for_recorder": Spec("with wait_for_graph: also wait until both ground-truth topics (whose only subscriber "
                              "is the recorder) have a subscriber and the recorder's /diagnostics report its "
                              "subscriptions matched with every publisher in the graph, so a recorded run starts "
                              "with its first tick"),
    "wait_for_nodes": Spec("with wait_for_graph: nodes whose /diagnostics must report each of their subscriptions "
                           "matched with every publisher of its topic in the graph before the first tick (the "
                           "contract's topics are volatile: a reader that matches a writer late misses its "
                           "first messages); any other node that reports them (matched_publishers:<topic>) "
                           "before the first tick is waited for too"),
    "wait_for_topics": Spec("with wait_for_graph: topics that must each have a publisher in the graph before the "
                            "first tick, so that the nodes' matched-writer reports (wait_for_nodes) count every "
                            "writer the run has; `mm run` and the launch name the per-tick topics"),
    "diagnostics_period_ticks": Spec("publish /diagnostics every this many ticks [-]", 1, 1e9),
    "publish_robot_description": Spec("publish the URDF on robot_description_topic (transient local)"),
    "joint_states_topic": Spec("sensor_msgs/JointState out: wheels (encoders) and arm (servos)"),
    "odom_topic": Spec("nav_msgs/Odometry out: microcontroller dead reckoning"),
    "ground_truth_topic": Spec("nav_msgs/Odometry out: physics truth"),
    "ground_truth_joint_states_topic": Spec("sensor_msgs/JointState out: exact joint angles and rates, applied "
                                            "torques (analysis only)"),
    "wheel_effort_topic": Spec("sensor_msgs/JointState in: right, left wheel torque [N m]"),
    "arm_effort_topic": Spec("sensor_msgs/JointState in: q1..q3 torque [N m]"),
    "diagnostics_topic": Spec("diagnostic_msgs/DiagnosticArray out: counters"),
    "robot_description_topic": Spec("std_msgs/String out (transient local): the URDF"),
}


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    """The bridge's parameters (see :data:`PARAMETERS` for meaning and units)."""

    plant: PlantKind = PlantKind.PYBULLET
    hardware: str = "paper"
    hardware_file: str = ""
    control_rate_hz: float = 500.0
    physics_rate_hz: float = 2000.0
    mode: Mode = Mode.LOCKSTEP
    lockstep_timeout_s: float = 1.0
    first_tick_timeout_s: float = 10.0
    watchdog_timeout_s: float = 0.1
    seed: int = 0
    duration_s: float = 0.0
    q0: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    K_dr: tuple[float, ...] = K_DR_PAPER
    wait_for_graph: bool = True
    wait_for_recorder: bool = False
    wait_for_nodes: tuple[str, ...] = ()
    wait_for_topics: tuple[str, ...] = ()
    diagnostics_period_ticks: int = 250
    publish_robot_description: bool = True
    joint_states_topic: str = topics.JOINT_STATES.name
    odom_topic: str = topics.ODOM.name
    ground_truth_topic: str = topics.GROUND_TRUTH_ODOM.name
    ground_truth_joint_states_topic: str = topics.GROUND_TRUTH_JOINT_STATES.name
    wheel_effort_topic: str = topics.WHEEL_EFFORT.name
    arm_effort_topic: str = topics.ARM_EFFORT.name
    diagnostics_topic: str = topics.DIAGNOSTICS.name
    robot_description_topic: str = topics.ROBOT_DESCRIPTION.name

    def __post_init__(self) -> None:
        for f in fields(self):
            spec, value = PARAMETERS[f.name], getattr(self, f.name)
            if spec.low is not None and spec.high is not None:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                        or not spec.low <= value <= spec.high:
                    raise ConfigError(f.name, value, f"[{_number(spec.low)}, {_number(spec.high)}]")
        if self.hardware not in PRESET_NAMES:
            raise ConfigError("hardware", self.hardware, str(list(PRESET_NAMES)))
        ratio = self.physics_rate_hz / self.control_rate_hz
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError("physics_rate_hz", self.physics_rate_hz,
                              f"a whole multiple of control_rate_hz = {self.control_rate_hz:g}")
        if len(self.q0) != 6 or not all(math.isfinite(v) for v in self.q0):
            raise ConfigError("q0", list(self.q0), "six finite numbers [x, y, phi, q1, q2, q3]")
        if len(self.K_dr) != 3 or not all(math.isfinite(v) and v > 0.0 for v in self.K_dr):
            raise ConfigError("K_dr", list(self.K_dr), "three finite numbers > 0")
        for f in fields(self):
            if f.name.endswith("_topic") and not getattr(self, f.name):
                raise ConfigError(f.name, getattr(self, f.name), "a non-empty topic name")

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def physics_dt(self) -> float:
        """Physics step [s]."""
        return 1.0 / self.physics_rate_hz

    @property
    def duration_ticks(self) -> int:
        """Number of control ticks to run (0 = forever)."""
        return round(self.duration_s * self.control_rate_hz)

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> BridgeConfig:
        """Build from parameter values (strings for the enums, lists for q0 and K_dr)."""
        kwargs = dict(values)
        for name, enum in (("plant", PlantKind), ("mode", Mode)):
            if name in kwargs:
                try:
                    kwargs[name] = enum(kwargs[name])
                except ValueError:
                    raise ConfigError(name, kwargs[name], str([e.value for e in enum])) from None
        for name in ("q0", "K_dr"):
            if name in kwargs:
                kwargs[name] = tuple(float(v) for v in kwargs[name])
        for name in ("wait_for_nodes", "wait_for_topics"):
            if name in kwargs:
                kwargs[name] = tuple(str(v) for v in kwargs[name] or ())
        unknown = set(kwargs) - set(PARAMETERS)
        if unknown:
            raise ConfigError(sorted(unknown)[0], kwargs[sorted(unknown)[0]], "a bridge parameter")
        return cls(**kwargs)
