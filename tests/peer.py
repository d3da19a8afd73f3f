"""The peer node of the topic-level tests: it plays every neighbour of the node processes under test.

On its own rclpy context and ROS domain, it publishes their inputs (with the contract's QoS), collects
every message of their outputs, and keeps the latest /diagnostics status of each node.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from mm_control import conversions as conv
from mm_description.topics import MATCHED_PUBLISHERS

# The contract's QoS (mm_description.topics): reliable and volatile.
QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
DIAG_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: Upper bound to wait for a message [s]: a failure, never a timing assertion.
TIMEOUT_S = 30.0

#: The arm controller's V_des input, remapped away from the platform controller's output.
DESIRED_VELOCITY = "/test/desired_velocity"
#: The four mm_control node processes (executable -> its own parameters), outputs remapped apart so that
#: they do not feed each other and the peer plays every neighbour (tests/node_processes.start).
CONTROL_NODES: dict[str, list[str]] = {
    "platform_controller": [],
    "arm_controller": [f"desired_velocity_topic:={DESIRED_VELOCITY}"],
    "computed_torque_controller": ["wheel_effort_topic:=/ct/wheel_effort", "joint_effort_topic:=/ct/joint_effort"],
    "trajectory_generator": ["platform_reference_topic:=/gen/platform", "arm_reference_topic:=/gen/arm",
                             "end_effector_topic:=/gen/end_effector"],
}
#: What the peer of CONTROL_NODES publishes (their inputs) ...
CONTROL_INPUTS: dict[str, type] = {
    "/odom": Odometry, "/joint_states": JointState, "/mm/reference/platform": MultiDOFJointTrajectory,
    "/mm/reference/arm": JointTrajectory, DESIRED_VELOCITY: MultiDOFJointTrajectory, "/clock": Clock}
#: ... and collects (their outputs, as remapped).
CONTROL_OUTPUTS: dict[str, type] = {
    "/mm/platform/wheel_effort": JointState, "/mm/platform/desired_velocity": MultiDOFJointTrajectory,
    "/mm/arm/joint_effort": JointState, "/ct/wheel_effort": JointState, "/ct/joint_effort": JointState,
    "/gen/platform": MultiDOFJointTrajectory, "/gen/arm": JointTrajectory}


class Peer:
    """A test node named `name` on `domain`: a publisher per topic of `publishers` (in ``pub``), every message
    of `subscriptions` in ``received[topic]`` (arrival order), each node's last /diagnostics status."""

    def __init__(self, name: str, domain: int, publishers: dict[str, type], subscriptions: dict[str, type]) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[Any]] = defaultdict(list)
        self.diagnostics: dict[str, dict[str, str]] = {}  # node -> key -> value, of its last status
        self.diagnostic_messages: dict[str, str] = {}  # node -> message of its last status
        self.diagnostic_values_seen: list[str] = []  # every value of every status
        for topic, kind in subscriptions.items():
            self.node.create_subscription(kind, topic, self.received[topic].append, QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DIAG_QOS)
        self.pub = {t: self.node.create_publisher(k, t, QOS) for t, k in publishers.items()}

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            self.diagnostic_messages[status.name] = status.message
            self.diagnostic_values_seen += [kv.value for kv in status.values]

    def by_stamp(self, topic: str) -> dict[int, Any]:
        """The messages of `topic` by header stamp [ns] (the last one of a stamp)."""
        return {conv.stamp_to_ns(m.header.stamp): m for m in self.received[topic]}

    def spin_until(self, predicate: Callable[[], bool], what: str) -> None:
        """Spin until `predicate()`; an AssertionError naming `what` after TIMEOUT_S."""
        deadline = time.monotonic() + TIMEOUT_S
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; diagnostics: {self.diagnostics}")
            self.executor.spin_once(timeout_sec=0.02)

    def wait_matched(self, publishers: list[str], subscriptions: list[str]) -> None:
        """Spin until each of `publishers` has a subscriber whose node reports its reader matched with this
        writer (``matched_publishers:<topic>`` in its /diagnostics: the topics are volatile, so a message sent
        before the reader matched is lost), and each topic of `subscriptions` has a publisher."""
        def readers_matched(topic: str) -> bool:
            readers = {i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)} - {self.node.get_name()}
            key = f"{MATCHED_PUBLISHERS}{topic}"
            return bool(readers) and all(int(self.diagnostics.get(r, {}).get(key, "0")) >= 1 for r in readers)

        self.spin_until(lambda: all(self.pub[t].get_subscription_count() >= 1 and readers_matched(t) for t in publishers)
                        and all(self.node.count_publishers(t) >= 1 for t in subscriptions),
                        f"discovery of {publishers} and {subscriptions}")

    def counter(self, node: str, key: str) -> int:
        """Counter `key` of `node`'s last /diagnostics status (0 before it reports it)."""
        return int(self.diagnostics.get(node, {}).get(key, "0"))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
