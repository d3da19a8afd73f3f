"""pd_arm_controller: a PD joint controller for the arm, in place of the paper's arm_controller.

Per control tick t_k, when /joint_states and /mm/reference/arm stamped t_k are both in, it publishes
/mm/arm/joint_effort stamped t_k: tau = Kp (q_r_des - q_r) + Kd (q_r_des_dot - q_r_dot) [N m] (pd.py).
The stamp is what drives the lockstep: the bridge steps the plant to t_k+1 once both torques stamped
t_k are in, so exactly one command per state, with the state's stamp.

Written against ROS message types: topic names and joint names are the experiment's contract (docs/graph.md),
given here as parameters with the contract's values as defaults; the QoS is ROS's default (reliable, volatile).
Its mm imports are the parent watch (`mm_description.runtime.parent.watch_parent`: the node stops when the
process that started it dies) and `mm_description.runtime.process.try_shutdown` (rclpy's, safe against its own
signal handler's shutdown in another thread), which its package depends on anyway; a node without mm copies
their recipes (docs/extending.md). Before the first tick it reports on /diagnostics how many writers each of its
readers has matched (keys ``matched_publishers:<topic>``) and how many readers its writer has matched
(``matched_subscriptions:<topic>``): the bridge holds the first tick until every node that reports them has
matched every peer, so no message of tick 0 is lost on the volatile topics.
"""

from __future__ import annotations

import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from mm_description.runtime.parent import watch_parent
from mm_description.runtime.process import try_shutdown
from mm_example_controller.pd import check_gains, pd_torque

#: ROS's default QoS (reliable, volatile, keep last 10), which every topic of the experiment accepts.
PER_TICK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
#: Wall seconds between two start-up reports of the readers' matched writers.
REPORT_PERIOD_S = 0.05
#: Ticks kept while waiting for the other input of the same stamp.
PENDING = 50
#: The node's parameters: default and description (read-only). A table of its own, not mm_description.schema,
#: as a node in another language would have them.
PARAMETERS = {
    "arm_joints": (["arm_joint_1", "arm_joint_2", "arm_joint_3"], "arm joint names q1, q2, q3, in this order"),
    "kp": ([20.0, 20.0, 10.0], "proportional gains per joint [N m/rad], each finite and >= 0"),
    "kd": ([0.5, 0.5, 0.3], "derivative gains per joint [N m s/rad], each finite and >= 0"),
    "joint_states_topic": ("/joint_states", "sensor_msgs/JointState in: the arm's q_r, q_r_dot"),
    "arm_reference_topic": ("/mm/reference/arm", "trajectory_msgs/JointTrajectory in: q_r_des, q_r_des_dot"),
    "joint_effort_topic": ("/mm/arm/joint_effort", "sensor_msgs/JointState out: the arm torques [N m]"),
}


def stamp_ns(msg: JointState | JointTrajectory) -> int:
    """The header stamp of `msg` [ns]."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class PdArmController(Node):
    """The rclpy node: matches the state and the reference of each tick on their stamps, publishes the PD torque."""

    def __init__(self) -> None:
        super().__init__("pd_arm_controller")
        value = {p.name: p.value for p in self.declare_parameters("", [
            (name, default, ParameterDescriptor(name=name, description=text, read_only=True))
            for name, (default, text) in PARAMETERS.items()])}
        self.joints = list(value["arm_joints"])
        self.kp = check_gains("kp", value["kp"], len(self.joints))
        self.kd = check_gains("kd", value["kd"], len(self.joints))
        topic = {name: value[f"{name}_topic"] for name in ("joint_states", "arm_reference", "joint_effort")}
        self.states: dict[int, tuple[list[float], list[float]]] = {}  # stamp -> (q_r, q_r_dot)
        self.references: dict[int, tuple[list[float], list[float]]] = {}  # stamp -> (q_r_des, q_r_des_dot)
        self.pub = self.create_publisher(JointState, topic["joint_effort"], PER_TICK_QOS)
        self.readers = [self.create_subscription(JointState, topic["joint_states"], self.on_state, PER_TICK_QOS),
                        self.create_subscription(JointTrajectory, topic["arm_reference"], self.on_reference,
                                                 PER_TICK_QOS)]
        self.diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", PER_TICK_QOS)
        self.report_timer = self.create_timer(REPORT_PERIOD_S, self.report_matches)
        self.parent_watch = watch_parent(self)  # its parent dying (even by SIGKILL) is a SIGTERM
        self.get_logger().info(f"ready: kp={self.kp}, kd={self.kd}, joints={self.joints}")

    def report_matches(self) -> None:
        """The start-up handshake: each reader's matched writers on /diagnostics, until the first tick."""
        values = [KeyValue(key=f"matched_publishers:{r.topic_name}", value=str(r.get_publisher_count()))
                  for r in self.readers]
        values.append(KeyValue(key=f"matched_subscriptions:{self.pub.topic_name}",
                               value=str(self.pub.get_subscription_count())))
        self.diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(name=self.get_name(), values=values)]))

    def on_state(self, msg: JointState) -> None:
        index = {name: i for i, name in enumerate(msg.name)}
        if not all(j in index for j in self.joints) or len(msg.velocity) != len(msg.name):
            self.get_logger().warning(f"ignored a joint state without {self.joints} and their velocities",
                                      throttle_duration_sec=5.0)
            return
        self.states[stamp_ns(msg)] = ([msg.position[index[j]] for j in self.joints],
                                      [msg.velocity[index[j]] for j in self.joints])
        self.answer(stamp_ns(msg))

    def on_reference(self, msg: JointTrajectory) -> None:
        if list(msg.joint_names) != self.joints or not msg.points:
            self.get_logger().warning(f"ignored a reference whose joints are not {self.joints}",
                                      throttle_duration_sec=5.0)
            return
        point = msg.points[0]
        self.references[stamp_ns(msg)] = (list(point.positions), list(point.velocities))
        self.answer(stamp_ns(msg))

    def answer(self, stamp: int) -> None:
        """Publish the torque of tick `stamp` once its state and reference are both in; forget older ticks."""
        if stamp in self.states and stamp in self.references:
            (q, q_dot), (q_des, q_des_dot) = self.states[stamp], self.references[stamp]
            out = JointState(name=self.joints, effort=pd_torque(q, q_dot, q_des, q_des_dot, self.kp, self.kd))
            out.header.stamp.sec, out.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            self.pub.publish(out)
            self.report_timer.cancel()
            for pending in (self.states, self.references):
                for old in [s for s in pending if s <= stamp]:
                    del pending[old]
        for pending in (self.states, self.references):
            while len(pending) > PENDING:
                del pending[min(pending)]


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM or its parent's exit (exit status 0); a bad parameter exits 2
    naming it."""
    rclpy.init(args=args)
    try:
        node = PdArmController()
    except ValueError as exc:
        print(f"pd_arm_controller: {exc}", file=sys.stderr)
        try_shutdown()
        return 2
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal can shut the context down while the executor builds its wait set; rcl then reports an
        # invalid context (RCLError, a RuntimeError) instead of ExternalShutdownException.
        if rclpy.ok():
            raise
    finally:
        try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
