"""trajectory_generator: the Reference bloc (Fig. 2) as a pure function of sim time.

On each /clock message t_k (lockstep: the bridge publishes /clock, then the state), it publishes
/mm/reference/platform, /mm/reference/arm and /mm/reference/end_effector stamped t_k, for the
trajectory time t = t_k - start_time in [0, duration]. Before start_time it publishes the reference of
t = 0 (the initial reference held, counted as ``before_start``), so every tick has its references. Past the
end it publishes nothing and says so on /diagnostics (message "finished ..."). A /clock that does not
advance is rejected and counted. One that jumps more than MAX_FUTURE_NS ahead is rejected and counted
(``rejected_future_stamp``) too, and becomes the base of the next one: a clock that goes on from the jump
(within MAX_FUTURE_NS of it) is followed from its next tick (counted as ``clock_jumps``), as the
controllers' sim time follows /clock; a lone far-future /clock is ignored (the next tick near the last
accepted one is accepted).
"""

from __future__ import annotations

from mm_description import topics
from mm_description.runtime.process import run_node
from mm_description.runtime.robot_parameters import MODEL, declare_robot
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from geometry_msgs.msg import PointStamped

from mm_control import conversions as conv
from mm_control.nodes.common import MAX_FUTURE_NS, REJECT_LOG_PERIOD_S, TICK_ERRORS, MmNode
from mm_control.parameters import TRAJECTORY_GENERATOR, TRAJECTORY_GENERATOR_NODE
from mm_control.trajectory_file import load_trajectory

NODE = TRAJECTORY_GENERATOR_NODE


class TrajectoryGeneratorNode(MmNode):
    """Publishes the references of a validated trajectory file at each /clock tick."""

    def __init__(self) -> None:
        super().__init__(NODE, TRAJECTORY_GENERATOR)
        name = self.params["trajectory"]
        self.start_time = float(self.params["start_time"])
        self.odom_frame = self.params["odom_frame"]
        self.arm_joints = list(self.params["arm_joints"])
        # a ConfigError is reported by run(), exit 2
        self.trajectory = load_trajectory(name, params=declare_robot(self, MODEL))
        self.clock_topic = self.params["clock_topic"]
        self.platform_pub = self.advertise(
            MultiDOFJointTrajectory, self.params["platform_reference_topic"],
            topics.REFERENCE_PLATFORM)
        self.arm_pub = self.advertise(
            JointTrajectory, self.params["arm_reference_topic"], topics.REFERENCE_ARM)
        self.ee_pub = self.advertise(
            PointStamped, self.params["end_effector_topic"],
            topics.REFERENCE_END_EFFECTOR)
        self.platform_msg = conv.platform_reference_msg(frame_id=self.odom_frame)  # filled at every tick
        self.arm_msg = conv.arm_reference_msg(arm_joints=self.arm_joints)
        self.ee_msg = conv.end_effector_msg(frame_id=self.odom_frame)
        self.subscribe(Clock, self.clock_topic, self.on_clock, topics.CLOCK)
        self.last_clock_ns: int | None = None  # the last accepted /clock [ns]
        self.jump_clock_ns: int | None = None  # the last /clock rejected as a jump, since the last accepted one [ns]
        self.finished = False
        self.get_logger().info(f"ready: trajectory {self.trajectory.name!r} from {self.trajectory.source}, "
                               f"{self.trajectory.duration:g} s, starting at sim time {self.start_time:g} s")

    def status_message(self) -> str:
        if self.finished:
            return (f"finished: trajectory {self.trajectory.name!r} ended at t = {self.trajectory.duration:g} s; "
                    "not publishing")
        if self.last_clock_ns is not None and conv.ns_to_s(self.last_clock_ns) - self.start_time < -1e-12:
            return (f"holding the initial reference of trajectory {self.trajectory.name!r} until sim time "
                    f"{self.start_time:g} s")
        return f"publishing trajectory {self.trajectory.name!r}"

    def idle_message(self) -> str:
        return self.status_message() if self.finished else "waiting for /clock"

    def _goes_on_from_jump(self, stamp_ns: int) -> bool:
        """Whether `stamp_ns` [ns] advances by at most MAX_FUTURE_NS from the last /clock rejected as a jump."""
        jump = self.jump_clock_ns
        return jump is not None and jump < stamp_ns <= jump + MAX_FUTURE_NS

    def on_clock(self, msg: Clock) -> None:
        stamp_ns = conv.stamp_to_ns(msg.clock)
        if self.last_clock_ns is not None and stamp_ns <= self.last_clock_ns:
            self.reject(self.clock_topic, f"clock {stamp_ns} ns does not advance past {self.last_clock_ns} ns")
            return
        if self.last_clock_ns is not None and stamp_ns > self.last_clock_ns + MAX_FUTURE_NS:
            if not self._goes_on_from_jump(stamp_ns):
                self.counters["rejected_future_stamp"] += 1
                self.reject(self.clock_topic, f"clock {stamp_ns} ns jumps more than {MAX_FUTURE_NS} ns past "
                                              f"{self.last_clock_ns} ns; the next clock may go on from it")
                self.jump_clock_ns = stamp_ns
                return
            self.counters["clock_jumps"] += 1
            self.get_logger().warning(f"/clock jumped from {self.last_clock_ns} ns to {self.jump_clock_ns} ns and "
                                      f"goes on from there ({stamp_ns} ns): following it",
                                      throttle_duration_sec=REJECT_LOG_PERIOD_S)
        self.last_clock_ns, self.jump_clock_ns = stamp_ns, None
        self.last_stamp_ns = stamp_ns
        t = conv.ns_to_s(stamp_ns) - self.start_time
        if t < -1e-12:
            self.counters["before_start"] += 1  # the initial reference, held until start_time
        elif t > self.trajectory.duration + 1e-9:
            if not self.finished:
                self.finished = True
                self.get_logger().info(self.status_message())
                self.publish_diagnostics(stamp_ns, message=self.status_message())
            self.counters["after_end"] += 1
            return
        try:
            ref = self.trajectory.reference(max(0.0, min(t, self.trajectory.duration)))
            platform_msg = conv.fill_platform_reference(self.platform_msg, ref.platform, stamp_ns)
            arm_msg = conv.fill_arm_reference(self.arm_msg, ref.arm, stamp_ns)
            ee_msg = conv.fill_end_effector(self.ee_msg, ref, stamp_ns)
        except TICK_ERRORS as exc:  # ConfigError (v_r = 0 between the validation's samples, eq. 17), the IK's
            self.counters["failed_ticks"] += 1  # UnreachableError: this tick publishes nothing, the node goes on
            self.get_logger().error(f"no reference at t = {t:.4f} s: {exc}", throttle_duration_sec=REJECT_LOG_PERIOD_S)
            return
        self.platform_pub.publish(platform_msg)
        self.arm_pub.publish(arm_msg)
        self.ee_pub.publish(ee_msg)
        self.counters["ticks"] += 1
        if self.counters["ticks"] % self.diagnostics_period == 0:
            self.publish_diagnostics(stamp_ns, message=self.status_message(),
                                     extra={"t": t, "duration": self.trajectory.duration})


def main(args: list[str] | None = None) -> int:
    """Console script ``trajectory_generator``."""
    return run_node(TrajectoryGeneratorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
