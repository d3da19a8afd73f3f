"""The node graph of one run: which processes, which topics each publishes and subscribes.

Pure data (no ROS), read from the controller registry (mm_control.registry) for the controller's nodes and
topics: `mm run` starts these processes and waits until every endpoint below is
visible in the ROS graph before the bridge starts stepping; the launch file mirrors it.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any

from mm_description import topics as T
from mm_description.errors import ConfigError
from mm_description.params import field_names
from mm_description.schema import Schema


@dataclass(frozen=True)
class Endpoint:
    """`node` publishes (`publisher` True) or subscribes to `topic`."""

    topic: str
    node: str
    publisher: bool


#: Executable (console script) of each node outside the controllers; the node name is the same. A controller's
#: nodes run in mm_control's generic host (:func:`node_command`).
EXECUTABLES = {
    "bridge": "bridge",
    "trajectory_generator": "trajectory_generator",
    "recorder": "recorder",
}
#: The host of every node of every registered controller (``controller_node --controller C --node N``).
CONTROLLER_HOST = "controller_node"
#: Endpoint.node of a left-out node's publications: any node (the left-out node was their only publisher).
ANY_NODE = "*"


def controller_spec(controller: str) -> Any:
    """The registered controller `controller` (mm_control.registry.get: ConfigError listing the registered)."""
    from mm_control.registry import get  # noqa: PLC0415 - the registry loads the laws only when asked

    return get(controller)


def node_command(node: str, controller: str) -> tuple[str, tuple[str, ...]]:
    """(executable, arguments) of `node` in a run of `controller`."""
    if node in EXECUTABLES:
        return EXECUTABLES[node], ()
    return CONTROLLER_HOST, ("--controller", controller, "--node", node)


def replaceable(controller: str) -> tuple[str, ...]:
    """The nodes `mm run --without` may leave out, for a node of the user's serving the same topics
    (docs/extending.md): the controller's nodes and the trajectory generator."""
    return (*controller_spec(controller).node_names, "trajectory_generator")


def seen(endpoint: Endpoint, nodes: set[str]) -> bool:
    """Whether `endpoint` is among the endpoints of `nodes` (names of the nodes seen on its topic and side)."""
    return bool(nodes) if endpoint.node == ANY_NODE else endpoint.node in nodes


def check_without(controller: str, without: str | None) -> None:
    """ConfigError unless `without` is None or a node of `controller`'s graph that may be left out."""
    if without is None:
        return
    allowed = replaceable(controller)
    if without not in allowed:
        raise ConfigError("--without", without, f"one of {', '.join(allowed)} with --controller {controller} "
                          "(the bridge and the recorder always run)")


def node_names(controller: str, without: str | None = None) -> tuple[str, ...]:
    """The graph's nodes in start order, the bridge last, since it starts the clock; `without` left out."""
    control = controller_spec(controller).node_names
    return tuple(n for n in ("recorder", "trajectory_generator", *control, "bridge") if n != without)


def _channel_topics() -> dict[str, str]:
    from mm_control.controller import CHANNELS  # noqa: PLC0415

    return {channel: topic.name for channel, topic in CHANNELS.items()}


def endpoints(controller: str, without: str | None = None) -> tuple[Endpoint, ...]:
    """Every publisher/subscriber pair of the contract (docs/design.md §3) for this controller: the bridge's,
    the trajectory generator's, the recorder's, and each controller node's from the channels it declares.

    With `without` (a node left out, :func:`check_without`): each topic it publishes needs a publisher that
    may be any node (:data:`ANY_NODE`); what it subscribes is that node's own business."""
    from mm_control.controller import STATE  # noqa: PLC0415

    spec = controller_spec(controller)
    channel = _channel_topics()
    pubs: dict[str, list[str]] = {
        T.CLOCK.name: ["bridge"],
        T.JOINT_STATES.name: ["bridge"],
        T.ODOM.name: ["bridge"],
        T.GROUND_TRUTH_ODOM.name: ["bridge"],
        T.GROUND_TRUTH_JOINT_STATES.name: ["bridge"],
        T.ROBOT_DESCRIPTION.name: ["bridge"],
        T.REFERENCE_END_EFFECTOR.name: ["trajectory_generator"],
        T.REFERENCE_PLATFORM.name: ["trajectory_generator"],
        T.REFERENCE_ARM.name: ["trajectory_generator"],
    }
    subs: dict[str, list[str]] = {
        T.CLOCK.name: ["trajectory_generator", *spec.node_names, "recorder"],
        T.GROUND_TRUTH_ODOM.name: ["recorder"],
        T.GROUND_TRUTH_JOINT_STATES.name: ["recorder"],
        T.ROBOT_DESCRIPTION.name: ["recorder"],
        T.REFERENCE_END_EFFECTOR.name: ["recorder"],
        T.WHEEL_EFFORT.name: ["bridge"],
        T.ARM_EFFORT.name: ["bridge"],
        T.DIAGNOSTICS.name: ["recorder"],
    }
    for node in spec.nodes:
        for c in (*STATE, *node.reads):
            subs.setdefault(channel[c], []).append(node.name)
        for c in node.writes:
            pubs.setdefault(channel[c], []).append(node.name)
    for topic in pubs:  # the recorder takes every topic any node publishes
        if "recorder" not in subs.setdefault(topic, []) and topic != T.ROBOT_DESCRIPTION.name:
            subs[topic].append("recorder")
    out = [Endpoint(topic, ANY_NODE if node == without else node, True) for topic, nodes in pubs.items()
           for node in dict.fromkeys(nodes)]
    out += [Endpoint(topic, node, False) for topic, nodes in subs.items() for node in dict.fromkeys(nodes)
            if node != without]
    return tuple(out)


#: Topics published once per control tick, whose bag counts must equal the number of ticks.
PER_TICK_TOPICS = (
    T.CLOCK.name, T.JOINT_STATES.name, T.ODOM.name, T.GROUND_TRUTH_ODOM.name, T.GROUND_TRUTH_JOINT_STATES.name,
    T.REFERENCE_PLATFORM.name, T.REFERENCE_ARM.name, T.REFERENCE_END_EFFECTOR.name,
    T.WHEEL_EFFORT.name, T.ARM_EFFORT.name,
)


def per_tick_topics(controller: str, *, realtime: bool = False) -> tuple[str, ...]:
    """PER_TICK_TOPICS plus the desired velocity for a controller that publishes it.

    In real-time mode the bridge does not wait for the commands, so only the topics it publishes
    itself are guaranteed one message per published tick (a late tick publishes the newest state only:
    ``published.<topic>`` of its final /diagnostics, :func:`mm_bringup.orchestration.run_checks.check_counts`).
    """
    if realtime:
        return tuple(t for t in PER_TICK_TOPICS if t in _BRIDGE_TOPICS)
    extra = (T.PLATFORM_DESIRED_VELOCITY.name,) if controller_spec(controller).writes_desired_velocity else ()
    return PER_TICK_TOPICS + extra


_BRIDGE_TOPICS = frozenset({T.CLOCK.name, T.JOINT_STATES.name, T.ODOM.name, T.GROUND_TRUTH_ODOM.name,
                            T.GROUND_TRUTH_JOINT_STATES.name})


#: Parameters every node has (rclpy's own).
_RCLPY = ("use_sim_time", "start_type_description_service")


def _model(prefix: str) -> tuple[str, ...]:
    return tuple(f"{prefix}.{name}" for name in field_names())


def schemas() -> dict[str, Schema]:
    """The parameter schema of each node of the graph (without its ``model.*`` / ``robot.*``)."""
    from mm_bringup.orchestration.recorder_config import PARAMETERS as RECORDER  # noqa: PLC0415 - numpy and YAML only
    from mm_control.parameters import schemas as control_schemas  # noqa: PLC0415
    from mm_sim.bridge_config import PARAMETERS as BRIDGE  # noqa: PLC0415

    return {**control_schemas(), "bridge": BRIDGE, "recorder": RECORDER}


def declared_parameters(node: str) -> frozenset[str]:
    """Every parameter `node` declares: its schema's, its robot description's (``model.*``, the bridge's
    ``robot.*``) and rclpy's own (tests/test_robot_and_model.py checks the list against the live nodes)."""
    own = schemas()
    if node not in own:
        raise ConfigError("node", node, f"one of {sorted(own)}")
    robot = () if node == "recorder" else _model("robot" if node == "bridge" else "model")
    return frozenset((*_RCLPY, *own[node], *robot))


def check_parameter(node: str, name: str, *, option: str = "--param") -> None:
    """ConfigError unless `node` declares `name`; the message names the nearest declared parameter."""
    known = declared_parameters(node)
    if name in known:
        return
    leaf = name.rsplit(".", 1)[-1]  # `d` for `model.d`, `robot.d` for `model.d` on the bridge
    near = sorted(k for k in known if k.rsplit(".", 1)[-1] == leaf) or difflib.get_close_matches(
        name, sorted(known), n=1, cutoff=0.5)
    hint = f"did you mean {near[0]!r}? " if near else ""
    raise ConfigError(option, f"{node}.{name}", f"{hint}a parameter that node {node} declares "
                      f"({len(known)} of them: `ros2 param list /{node}` on a running graph)")
