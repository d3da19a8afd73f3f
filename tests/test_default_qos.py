"""Any ROS peer with the default QoS (reliable, volatile, depth 10) talks to the graph as is.

Every node's every input accepts a default-QoS publisher (`ros2 topic pub`, a teleop, a user's node),
and every writer of a per-tick topic is volatile, so a late default-QoS subscriber (`ros2 topic echo`,
which adapts to the writers' durability) gets no burst of old ticks. /robot_description alone is latched.
That no first tick is lost to discovery on volatile topics is checked by every `mm run` of the suite: its
bag must hold one message per tick on every per-tick topic (mm_bringup.orchestration.run_checks.check_counts).
"""

from __future__ import annotations

import time

import rclpy
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from mm_bringup.testing import CONTROL_NODES, DESIRED_VELOCITY, TIMEOUT_S, start_nodes, stop_nodes
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from mm_description import topics as T

#: Every input topic of the bridge and the mm_control nodes (as the test kit's CONTROL_NODES remaps them apart).
INPUTS: dict[str, type] = {
    T.CLOCK.name: Clock, T.JOINT_STATES.name: JointState, T.ODOM.name: Odometry,
    T.REFERENCE_PLATFORM.name: MultiDOFJointTrajectory, T.REFERENCE_ARM.name: JointTrajectory,
    DESIRED_VELOCITY: MultiDOFJointTrajectory,
    T.WHEEL_EFFORT.name: JointState, T.ARM_EFFORT.name: JointState,
}
#: Outputs whose writers' durability a late subscriber adapts to.
OUTPUTS: dict[str, type] = {
    T.ODOM.name: Odometry, T.JOINT_STATES.name: JointState, T.GROUND_TRUTH_ODOM.name: Odometry,
    T.GROUND_TRUTH_JOINT_STATES.name: JointState, "/gen/platform": MultiDOFJointTrajectory,
    "/gen/arm": JointTrajectory, "/gen/end_effector": PointStamped,
    T.PLATFORM_DESIRED_VELOCITY.name: MultiDOFJointTrajectory, T.ROBOT_DESCRIPTION.name: String,
}


def test_default_qos_publishers_reach_every_input_and_every_per_tick_writer_is_volatile(ros_domain: int) -> None:
    nodes = dict(CONTROL_NODES, bridge=[])
    procs = start_nodes(nodes, ros_domain, params=())
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = Node("default_qos_peer", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        pubs = {topic: node.create_publisher(kind, topic, 10) for topic, kind in INPUTS.items()}  # ROS's default
        deadline = time.monotonic() + TIMEOUT_S
        unmatched = dict(pubs)
        writers: dict[str, list[DurabilityPolicy]] = {}
        while (unmatched or len(writers) < len(OUTPUTS)) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            unmatched = {t: p for t, p in unmatched.items() if p.get_subscription_count() == 0}
            for topic in OUTPUTS:
                infos = node.get_publishers_info_by_topic(topic)
                if infos:
                    writers[topic] = [info.qos_profile.durability for info in infos]
        assert not unmatched, f"no reader accepted a default-QoS publisher on {sorted(unmatched)}"
        assert set(writers) == set(OUTPUTS), f"no writer seen on {sorted(set(OUTPUTS) - set(writers))}"
        for topic, durabilities in writers.items():
            expected = (DurabilityPolicy.TRANSIENT_LOCAL if topic == T.ROBOT_DESCRIPTION.name
                        else DurabilityPolicy.VOLATILE)
            assert durabilities == [expected] * len(durabilities), (topic, durabilities)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        outputs = stop_nodes(procs)
    for name, proc in procs.items():
        assert proc.returncode == 0, f"{name} exited with {proc.returncode}:\n{outputs[name]}"
