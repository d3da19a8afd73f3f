"""controller_node: the rclpy host of any node of any registered controller (mm_control.registry).

    controller_node --controller NAME --node NODE [--ros-args ...]

Per control tick t_k, when the state (/odom, /joint_states) and every channel the node reads (references,
V_des) stamped t_k are in (exact-stamp match), it calls the node's law (:class:`mm_control.controller.NodeLaw`)
and publishes every channel the node writes, stamped t_k; every `diagnostics_period` ticks /diagnostics carries
the counters and the law's monitors. The gains are the controller's gain schema as parameters, with the
defaults of its params file; they change live (``ros2 param set``) from the next tick, reported on /diagnostics
at that tick. The built-in nodes' executables (``platform_controller``, ...) are this host with both names fixed.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from mm_description import topics
from mm_description.dynamics import Model
from mm_description.errors import ConfigError
from mm_description.runtime.process import run_node
from mm_description.runtime.robot_parameters import MODEL, declare_robot
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from mm_control import conversions as conv
from mm_control import registry
from mm_control.controller import (ARM_REFERENCE, DESIRED_VELOCITY, JOINT_EFFORT, PLATFORM_REFERENCE, WHEEL_EFFORT,
                                   TickInputs, topic_parameter)
from mm_control.nodes.common import ARM_REF, JOINTS, ODOM, PLATFORM_REF, TICK_ERRORS, SyncedNode, robot_interface, \
    robot_state, subscribe_state
from mm_control.parameters import controller_schema


class ControllerHost(SyncedNode):
    """The rclpy shell around node `node` of registered controller `controller`."""

    def __init__(self, controller: str, node: str) -> None:
        spec = registry.get(controller)
        n = spec.node(node)
        self.spec, self.role = spec, n
        reads = [ODOM, JOINTS, *(c for c in (PLATFORM_REFERENCE, ARM_REFERENCE, DESIRED_VELOCITY) if c in n.reads)]
        super().__init__(n.name, controller_schema(controller, node), reads, gain_specs=spec.gain_schema,
                         gain_defaults=registry.node_gain_values(spec, node),
                         shared_gains=registry.shared_gain_notes(spec, node))
        odom_frame, base_frame, arm_joints, wheel_joints, armature = robot_interface(self)
        model = Model(declare_robot(self, MODEL), armature=armature)
        schema = spec.gain_schema

        def build(values: dict[str, Any]) -> Any:
            # the values in the form the in-process engine gives them (registry.load_controller_gains)
            return n.build(model, {k: schema[k].check(v, source=n.name) for k, v in values.items()})

        self.law = self.enable_live_gains(build)
        subscribe_state(self, odom_frame, base_frame, arm_joints, wheel_joints)
        self._reads_platform = PLATFORM_REFERENCE in n.reads
        self._reads_arm = ARM_REFERENCE in n.reads
        self._reads_velocity = DESIRED_VELOCITY in n.reads
        if self._reads_platform:
            self.subscribe_input(PLATFORM_REF, MultiDOFJointTrajectory, topic_parameter(PLATFORM_REFERENCE),
                                 topics.REFERENCE_PLATFORM,
                                 lambda m: conv.platform_reference_from_msg(m, frame_id=odom_frame))
        if self._reads_arm:
            self.subscribe_input(ARM_REF, JointTrajectory, topic_parameter(ARM_REFERENCE), topics.REFERENCE_ARM,
                                 lambda m: conv.arm_reference_from_msg(m, arm_joints=arm_joints))
        if self._reads_velocity:
            self.subscribe_input(DESIRED_VELOCITY, MultiDOFJointTrajectory, topic_parameter(DESIRED_VELOCITY),
                                 topics.PLATFORM_DESIRED_VELOCITY,
                                 lambda m: conv.desired_velocity_from_msg(m, frame_id=base_frame))
        self.velocity_pub = self.wheel_pub = self.arm_pub = None
        if DESIRED_VELOCITY in n.writes:
            self.velocity_pub = self.advertise(MultiDOFJointTrajectory, self.params[topic_parameter(DESIRED_VELOCITY)],
                                               topics.PLATFORM_DESIRED_VELOCITY)
            self.velocity_msg = conv.desired_velocity_msg(frame_id=base_frame)  # filled at every tick
        if WHEEL_EFFORT in n.writes:
            self.wheel_pub = self.advertise(JointState, self.params[topic_parameter(WHEEL_EFFORT)], topics.WHEEL_EFFORT)
            self.wheel_msg = conv.effort_msg(wheel_joints)
        if JOINT_EFFORT in n.writes:
            self.arm_pub = self.advertise(JointState, self.params[topic_parameter(JOINT_EFFORT)], topics.ARM_EFFORT)
            self.arm_msg = conv.effort_msg(arm_joints)
        self.get_logger().info(f"ready: {self.law.describe()}, armature={armature} (controller {spec.name})")

    def tick(self, stamp_ns: int, inputs: dict[str, object]) -> None:
        q, nu = robot_state(inputs)
        V_des, V_des_dot = inputs[DESIRED_VELOCITY] if self._reads_velocity else (None, None)  # type: ignore[misc]
        x = TickInputs(t=conv.ns_to_s(stamp_ns), q=q, nu=nu,
                       platform_ref=inputs[PLATFORM_REF] if self._reads_platform else None,  # type: ignore[arg-type]
                       arm_ref=inputs[ARM_REF] if self._reads_arm else None,  # type: ignore[arg-type]
                       V_des=V_des, V_des_dot=V_des_dot)
        law = self.law  # this tick's gains, whatever a parameter change does before its monitors are computed
        try:
            out = law.step(x)
            messages: list[tuple[Any, Any]] = []
            if self.velocity_pub is not None:
                conv.check_desired_velocity(out.V_des, out.V_des_dot)
                messages.append((self.velocity_pub, conv.fill_desired_velocity(self.velocity_msg, out.V_des,
                                                                               out.V_des_dot, stamp_ns)))
            if self.wheel_pub is not None:
                messages.append((self.wheel_pub, conv.fill_effort(self.wheel_msg, out.tau_v, stamp_ns)))
            if self.arm_pub is not None:
                messages.append((self.arm_pub, conv.fill_effort(self.arm_msg, out.tau_r, stamp_ns)))
        except TICK_ERRORS as exc:
            self.fail_tick(stamp_ns, exc)
            return
        for publisher, msg in messages:
            publisher.publish(msg)
        self.finish_tick(stamp_ns, lambda: {"t": conv.ns_to_s(stamp_ns), **out.monitors()}, law)


def parse_args(argv: Sequence[str]) -> tuple[str, str]:
    """(controller, node) from ``--controller NAME --node NODE`` (ROS arguments removed); exit 2 on a bad one."""
    names = registry.names()
    parser = argparse.ArgumentParser(prog="controller_node", description=__doc__.split("\n\n")[0])
    parser.add_argument("--controller", required=True, help=f"a registered controller: {', '.join(names)}")
    parser.add_argument("--node", required=True, help="one of its nodes (`mm controllers` lists them)")
    args = parser.parse_args(list(remove_ros_args(list(argv)))[1:])
    try:
        registry.get(args.controller).node(args.node)
    except ConfigError as exc:
        parser.error(str(exc))
    return args.controller, args.node


def main(args: list[str] | None = None, *, controller: str | None = None, node: str | None = None) -> int:
    """Console script ``controller_node`` (or a built-in node's executable, `controller` and `node` given)."""
    argv = list(sys.argv if args is None else args)
    if controller is None or node is None:
        controller, node = parse_args(argv)  # rclpy.init ignores these arguments
    name, role = controller, node
    return run_node(lambda: ControllerHost(name, role), argv)


if __name__ == "__main__":
    raise SystemExit(main())
