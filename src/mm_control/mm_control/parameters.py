"""The parameters of the mm_control nodes, once: one :class:`mm_description.schema.Schema` per node (no ROS).

Each node declares its schema in one call (:class:`mm_control.nodes.common.MmNode`), plus the controllers'
model ``model.*`` (:func:`mm_description.runtime.robot_parameters.declare_robot`). A controller node's schema is
generated from its registry entry (:func:`controller_schema`): the gains' specs from the controller's gain schema
(their defaults from its params file); they change live.
"""

from __future__ import annotations

from mm_description import topics
from mm_description.schema import ParamSpec, ParamType, Schema, topic_spec


TRAJECTORY_GENERATOR_NODE = "trajectory_generator"


def _topic(name: str, topic: topics.Topic) -> ParamSpec:
    return topic_spec(name, topic.name, topic.type)


#: Every mm_control node: its /diagnostics.
COMMON = (
    ParamSpec("diagnostics_period", ParamType.INTEGER, 50, "ticks between two /diagnostics messages", "ticks",
              (1, 1_000_000)),
    _topic("diagnostics_topic", topics.DIAGNOSTICS),
)

#: Every controller node: its robot interface (frames, joints, the actuators in the model) and state inputs.
CONTROLLER = (
    *COMMON,
    ParamSpec("odom_frame", ParamType.STRING, topics.ODOM_FRAME, "frame_id expected on /odom and "
              "/mm/reference/platform (REP-105)"),
    ParamSpec("base_frame", ParamType.STRING, topics.BASE_FRAME, "child_frame_id expected on /odom; frame_id of "
              "/mm/platform/desired_velocity"),
    ParamSpec("arm_joints", ParamType.STRING_ARRAY, topics.ARM_JOINTS, "arm joint names q1, q2, q3, in this order",
              length=3),
    ParamSpec("wheel_joints", ParamType.STRING_ARRAY, topics.WHEEL_JOINTS, "wheel joint names right, left",
              length=2),
    ParamSpec("armature", ParamType.BOOL, True, "the controller's model includes the actuators' reflected inertia "
              "(servo 4e-3 kg m^2, wheel motor 4.75e-4 kg m^2)"),
    _topic("odom_topic", topics.ODOM),
    _topic("joint_states_topic", topics.JOINT_STATES),
)


def controller_schema(controller: str, node: str) -> Schema:
    """The parameters of node `node` of registered controller `controller`: the robot interface, its gains
    (:class:`mm_control.gains.GainSpec` of the controller's schema) and the topic of each channel it reads or
    writes beyond the state (``<channel>_topic``, :func:`mm_control.controller.topic_parameter`)."""
    from mm_control.controller import CHANNELS, topic_parameter  # noqa: PLC0415 - the registry imports this module
    from mm_control.registry import get  # noqa: PLC0415

    spec = get(controller)
    n = spec.node(node)
    channels = tuple(c for c in (*n.reads, *n.writes) if topic_parameter(c) not in {p.name for p in CONTROLLER})
    return Schema(node, (*CONTROLLER, *(spec.gain_schema[name].param() for name in n.gains),
                         *(_topic(topic_parameter(c), CHANNELS[c]) for c in dict.fromkeys(channels))))


TRAJECTORY_GENERATOR = Schema(TRAJECTORY_GENERATOR_NODE, (
    *COMMON,
    ParamSpec("trajectory", ParamType.STRING, "paper", "a shipped family (paper, line, circle, lemniscate) or the "
              "path of a YAML/CSV trajectory file"),
    ParamSpec("start_time", ParamType.DOUBLE, 0.0, "sim time at which the trajectory starts; before it, each "
              "/clock tick gets the reference of trajectory time 0", "s", (0.0, 1e9)),
    ParamSpec("odom_frame", ParamType.STRING, topics.ODOM_FRAME, "frame of the references (REP-105)"),
    ParamSpec("arm_joints", ParamType.STRING_ARRAY, topics.ARM_JOINTS, "arm joint names q1, q2, q3", length=3),
    _topic("clock_topic", topics.CLOCK),
    _topic("platform_reference_topic", topics.REFERENCE_PLATFORM),
    _topic("arm_reference_topic", topics.REFERENCE_ARM),
    _topic("end_effector_topic", topics.REFERENCE_END_EFFECTOR),
))



def schemas() -> dict[str, Schema]:
    """Each mm_control node's schema by node name: the trajectory generator and every registered controller's
    nodes (a node name two controllers share takes the first's, by name)."""
    from mm_control.registry import controllers  # noqa: PLC0415

    out = {TRAJECTORY_GENERATOR.node: TRAJECTORY_GENERATOR}
    for spec in controllers().values():
        for node in spec.node_names:
            out.setdefault(node, controller_schema(spec.name, node))
    return out
