"""Configuration of the bridge node: its parameter schema and one frozen, validated dataclass (no ROS).

:data:`PARAMETERS` says what each parameter is, once (type, default, unit, range or choices, meaning).
The node declares them from it (:func:`mm_description.runtime.parameters.declare_schema`) and builds a
:class:`BridgeConfig`; an invalid value fails at start with a
:class:`~mm_description.errors.ConfigError` that names the parameter, the value and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

from mm_description import topics
from mm_description.errors import ConfigError
from mm_description.schema import TOPIC_NAME_TEXT, ParamSpec, ParamType, Schema, topic_names_check, topic_spec
from mm_sim.config import PRESET_NAMES
from mm_sim.plant import PlantKind
from mm_sim.plant import physics_rate_hz as plant_physics_rate_hz
from mm_sim.rate import K_DR_PAPER


class Mode(Enum):
    """LOCKSTEP: publish t_k, wait for both commands stamped t_k, then step (reproducible).
    REALTIME: the plant follows the wall clock (mm_sim.realtime): each period with the newest command;
    a late tick steps every period that elapsed; the motor drivers' watchdog zeroes stale commands."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


D, I, S, B = ParamType.DOUBLE, ParamType.INTEGER, ParamType.STRING, ParamType.BOOL  # noqa: E741 - the tables' type letters


#: What physics_rate_hz may be, in words.
_PHYSICS_ALLOWED = "0, or a whole multiple of control_rate_hz in [1, 100000] Hz"


def _physics_rate(value: float) -> float:
    """physics_rate_hz alone: 0 (the plant's own) or at least 1 Hz (a whole multiple of the control rate:
    BridgeConfig)."""
    if 0.0 < value < 1.0:
        raise ConfigError("physics_rate_hz", value, _PHYSICS_ALLOWED)
    return value


def _topic(name: str, topic: topics.Topic, description: str) -> ParamSpec:
    return topic_spec(name, topic.name, topic.type, f"{topic.type} {description}")


#: Every bridge parameter, once (all read-only).
PARAMETERS = Schema("bridge", (
    ParamSpec("plant", S, PlantKind.PYBULLET.value,
              "physics: pybullet (contacts) or model (mm_description's exact constrained model, RK4)",
              choices=tuple(k.value for k in PlantKind)),
    ParamSpec("hardware", S, "paper",
              "hardware preset: paper (Section 5 sensors, motors, radio) or ideal (exact, instantaneous)",
              choices=PRESET_NAMES),
    ParamSpec("hardware_file", S, "", "optional preset YAML file replacing `hardware` ('' = use `hardware`)"),
    ParamSpec("control_rate_hz", D, 125.0, "control (sensor and command) rate: 125 Hz is one the paper's "
              "250 kbit/s radio carries", "Hz", (1.0, 10000.0)),
    ParamSpec("physics_rate_hz", D, 0.0, "physics step rate; 0: the plant's own (PyBullet 2000 Hz, the exact "
              "model 500 Hz), raised to a whole multiple of control_rate_hz", "Hz", (0.0, 100000.0),
              allowed_text=_PHYSICS_ALLOWED, check=_physics_rate),
    ParamSpec("mode", S, Mode.LOCKSTEP.value, "lockstep or realtime", choices=tuple(m.value for m in Mode)),
    ParamSpec("lockstep_timeout_s", D, 1.0, "lockstep: wall-clock wait for the commands of a tick before the "
              "watchdog policy", "s", (1e-3, 600.0)),
    ParamSpec("first_tick_timeout_s", D, 10.0, "lockstep with wait_for_graph: wall-clock wait for the commands of "
              "the first tick. DDS discovery may still be matching the controllers' writers with this node's "
              "readers when every endpoint is already visible in the graph", "s", (1e-3, 600.0)),
    ParamSpec("watchdog_timeout_s", D, 0.1, "motor-driver watchdog: a held command older than this is replaced "
              "by zero torque (sim time, which follows the wall clock in realtime)", "s", (1e-3, 60.0)),
    ParamSpec("seed", I, 0, "seed of the radio's random generator", "-", (0, 2**31 - 1)),
    ParamSpec("duration_s", D, 0.0, "stop and exit 0 when sim time reaches this; 0 = run forever", "s",
              (0.0, 1e7)),
    ParamSpec("q0", ParamType.DOUBLE_ARRAY, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
              "initial state [x m, y m, phi rad, q1 rad, q2 rad, q3 rad] of C in odom and the arm", length=6,
              allowed_text="six finite numbers [x, y, phi, q1, q2, q3]"),
    ParamSpec("K_dr", ParamType.DOUBLE_ARRAY, K_DR_PAPER,
              "diagonal of the arm law's K_dr, for the control-rate check only", "N m s/rad",
              (0.0, math.inf), low_open=True, length=3, allowed_text="three finite numbers > 0"),
    ParamSpec("wait_for_graph", B, True, "before the first tick, wait until both effort topics have a publisher "
              "and joint_states and odom have a subscriber"),
    ParamSpec("wait_for_recorder", B, False, "with wait_for_graph: also wait until both ground-truth topics "
              "(whose only subscriber is the recorder) have a subscriber and the recorder's /diagnostics report "
              "its subscriptions matched with every publisher in the graph, so a recorded run starts with its "
              "first tick"),
    ParamSpec("wait_for_nodes", ParamType.STRING_ARRAY, (), "with wait_for_graph: nodes whose /diagnostics must "
              "report each of their subscriptions matched with every publisher of its topic in the graph before "
              "the first tick (the contract's topics are volatile: a reader that matches a writer late misses its "
              "first messages); any other node that reports them (matched_publishers:<topic>) before the first "
              "tick is waited for too"),
    ParamSpec("wait_for_topics", ParamType.STRING_ARRAY, (), "with wait_for_graph: topics that must each have a "
              "publisher in the graph before the first tick, so that the nodes' matched-writer reports "
              "(wait_for_nodes) count every writer the run has; `mm run` and the launch name the per-tick topics",
              allowed_text=f"topic names: {TOPIC_NAME_TEXT}", check=topic_names_check("wait_for_topics")),
    ParamSpec("diagnostics_period_ticks", I, 125, "publish /diagnostics every this many ticks (1 s at 125 Hz)", "ticks",
              (1, 10**9)),
    ParamSpec("publish_robot_description", B, True, "publish the URDF on robot_description_topic "
              "(transient local)"),
    _topic("joint_states_topic", topics.JOINT_STATES, "out: wheels (encoders) and arm (servos)"),
    _topic("odom_topic", topics.ODOM, "out: microcontroller dead reckoning"),
    _topic("ground_truth_topic", topics.GROUND_TRUTH_ODOM, "out: physics truth"),
    _topic("ground_truth_joint_states_topic", topics.GROUND_TRUTH_JOINT_STATES,
           "out: exact joint angles and rates, applied torques (analysis only)"),
    _topic("wheel_effort_topic", topics.WHEEL_EFFORT, "in: right, left wheel torque [N m]"),
    _topic("arm_effort_topic", topics.ARM_EFFORT, "in: q1..q3 torque [N m]"),
    _topic("diagnostics_topic", topics.DIAGNOSTICS, "out: counters"),
    _topic("robot_description_topic", topics.ROBOT_DESCRIPTION, "out (transient local): the URDF"),
))


#: The fields of BridgeConfig that hold an enum (the parameter is its value).
_ENUMS: dict[str, type[Enum]] = {"plant": PlantKind, "mode": Mode}


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    """The bridge's parameters (:data:`PARAMETERS` gives each one's meaning, unit, range and default)."""

    plant: PlantKind = PlantKind(PARAMETERS.default("plant"))
    hardware: str = PARAMETERS.default("hardware")
    hardware_file: str = PARAMETERS.default("hardware_file")
    control_rate_hz: float = PARAMETERS.default("control_rate_hz")
    physics_rate_hz: float = PARAMETERS.default("physics_rate_hz")
    mode: Mode = Mode(PARAMETERS.default("mode"))
    lockstep_timeout_s: float = PARAMETERS.default("lockstep_timeout_s")
    first_tick_timeout_s: float = PARAMETERS.default("first_tick_timeout_s")
    watchdog_timeout_s: float = PARAMETERS.default("watchdog_timeout_s")
    seed: int = PARAMETERS.default("seed")
    duration_s: float = PARAMETERS.default("duration_s")
    q0: tuple[float, ...] = PARAMETERS.default("q0")
    K_dr: tuple[float, ...] = PARAMETERS.default("K_dr")
    wait_for_graph: bool = PARAMETERS.default("wait_for_graph")
    wait_for_recorder: bool = PARAMETERS.default("wait_for_recorder")
    wait_for_nodes: tuple[str, ...] = PARAMETERS.default("wait_for_nodes")
    wait_for_topics: tuple[str, ...] = PARAMETERS.default("wait_for_topics")
    diagnostics_period_ticks: int = PARAMETERS.default("diagnostics_period_ticks")
    publish_robot_description: bool = PARAMETERS.default("publish_robot_description")
    joint_states_topic: str = PARAMETERS.default("joint_states_topic")
    odom_topic: str = PARAMETERS.default("odom_topic")
    ground_truth_topic: str = PARAMETERS.default("ground_truth_topic")
    ground_truth_joint_states_topic: str = PARAMETERS.default("ground_truth_joint_states_topic")
    wheel_effort_topic: str = PARAMETERS.default("wheel_effort_topic")
    arm_effort_topic: str = PARAMETERS.default("arm_effort_topic")
    diagnostics_topic: str = PARAMETERS.default("diagnostics_topic")
    robot_description_topic: str = PARAMETERS.default("robot_description_topic")

    def __post_init__(self) -> None:
        PARAMETERS.check_fields(self)
        ratio = self.physics_hz / self.control_rate_hz
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError("physics_rate_hz", self.physics_rate_hz,
                              f"a whole multiple of control_rate_hz = {self.control_rate_hz:g}")

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def physics_hz(self) -> float:
        """The physics rate the plant runs at [Hz] (`physics_rate_hz`, or for 0 the plant's own)."""
        return plant_physics_rate_hz(self.plant, self.control_rate_hz, self.physics_rate_hz)

    @property
    def physics_dt(self) -> float:
        """Physics step [s]."""
        return 1.0 / self.physics_hz

    @property
    def duration_ticks(self) -> int:
        """Number of control ticks to run (0 = forever)."""
        return round(self.duration_s * self.control_rate_hz)

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> BridgeConfig:
        """Build from parameter values (strings for the enums, lists for the arrays); ConfigError naming a bad one."""
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise ConfigError(unknown[0], values[unknown[0]], "a bridge parameter")
        kwargs = {name: PARAMETERS[name].validate(value) for name, value in values.items()}
        for name, enum in _ENUMS.items():
            if name in kwargs:
                kwargs[name] = enum(kwargs[name])
        return cls(**kwargs)
