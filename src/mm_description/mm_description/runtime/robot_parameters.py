"""The robot description a node works with, as ROS parameters ``<prefix>.<field>`` (one per RobotParams field).

Two descriptions exist in a run (``docs/studies.md``): the *robot* the plant simulates (the bridge's
``robot.*``) and the *model* the controllers and the trajectory generator's IK believe (``model.*``).
`mm run` writes every field of both into params.yaml; a node started by hand gets Table I.
"""

from __future__ import annotations

from rclpy.node import Node

from mm_description.runtime.parameters import declare_schema
from mm_description.params import PAPER, RobotParams, apply_overrides, field_names
from mm_description.schema import ParamSpec, ParamType, Schema

#: Parameter prefix of the controllers' and the trajectory generator's model.
MODEL = "model"
#: Parameter prefix of the bridge's simulated robot.
ROBOT = "robot"


def robot_schema(prefix: str, base: RobotParams = PAPER) -> Schema:
    """``<prefix>.<field>``: read-only doubles, defaults from `base` (RobotParams validates them together)."""
    role = "simulated robot" if prefix == ROBOT else "model"
    return Schema(prefix, (
        ParamSpec(f"{prefix}.{name}", ParamType.DOUBLE, float(getattr(base, name)),
                  f"RobotParams.{name} of the {role} (SI; mm_description.params documents each field, "
                  "`mm model` prints Table I)", allowed_text="what RobotParams allows (mm_description.params)")
        for name in field_names()))


def declare_robot(node: Node, prefix: str, base: RobotParams = PAPER) -> RobotParams:
    """Declare ``<prefix>.<field>`` (read-only doubles, defaults from `base`) and return the validated description.

    Raises :class:`mm_description.errors.ConfigError` naming ``<prefix>.<field>`` for an invalid value.
    """
    values = declare_schema(node, robot_schema(prefix, base).values())
    return apply_overrides(base, {name.split(".", 1)[1]: v for name, v in values.items()}, option=prefix)
