"""The bridge node: the simulated robot (plant + hardware + radio) on the ROS graph.

Publishes /clock, /joint_states, /odom, /ground_truth/odom, /robot_description (latched: transient local),
/diagnostics; subscribes /mm/platform/wheel_effort and /mm/arm/joint_effort (layouts in
:mod:`mm_description.topics`). All maths lives in :mod:`mm_sim.sim`, the clock's state machines in
:mod:`mm_sim.lockstep` and :mod:`mm_sim.realtime`; this shell converts messages (:mod:`mm_sim.conversions`)
and calls them. Lockstep protocol and parameters: the README.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from typing import Any, cast

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from mm_description import topics
from mm_description.runtime.hosted import Progress
from mm_description.runtime.diagnostics import ThrottledLog, diagnostics_msg
from mm_description.runtime.parameters import declare_schema
from mm_description.runtime.process import run_node
from mm_description.runtime.qos import contract_qos as qos
from mm_description.runtime.qos import wait_for_acks
from mm_description.runtime.stamps import ns_to_stamp, stamp_to_ns
from mm_description.urdf import generate_urdf
from mm_sim import conversions as conv
from mm_sim.bridge_config import PARAMETERS, BridgeConfig, Mode
from mm_sim.bridge_status import bridge_status
from mm_description.runtime.robot_parameters import ROBOT, declare_robot
from mm_sim.graph_gate import unmatched
from mm_sim.config import Drive, HardwareConfig, load_hardware_file, load_preset
from mm_sim.lockstep import ARM, WHEEL, Advance, Lockstep, Rejected
from mm_sim.loop_stats import LoopStats
from mm_sim.rate import control_rate_warning
from mm_sim.realtime import NewestCommands, Schedule
from mm_sim.sim import HOLD, Simulator, make_plant

#: The recorder's node name.
RECORDER = "recorder"
#: Wall seconds between two warnings of one kind (rejected commands of one topic; lockstep timeouts).
LOG_PERIOD_S = 1.0
#: Wall seconds, in all, the last tick's messages get to be acknowledged by every reader before the bridge ends
#: (a lost sample is sent again on the writer's heartbeat, every 0.1 s with the graph's profile:
#: mm_description.runtime.dds). Below the 5 s a supervisor leaves a SIGINT before its SIGTERM.
ACK_TIMEOUT_S = 3.0
#: The same wait when a signal stops the bridge before its end, within the process's bounded teardown (4 s).
ACK_TEARDOWN_S = 2.0
#: Wall seconds of start-up after which the bridge says, every as many seconds, which match the first tick waits for.
STARTUP_LOG_AFTER_S = 5.0


class Bridge(Node):
    """The bridge node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("bridge")
        values = declare_schema(self, PARAMETERS.values())
        self.cfg = cfg = BridgeConfig.from_mapping(values)
        hw = load_hardware_file(cfg.hardware_file) if cfg.hardware_file else load_preset(cfg.hardware)
        # The simulated robot: the preset's, with the robot.* parameters (mm run writes every field).
        self.hw: HardwareConfig = replace(hw, robot=declare_robot(self, ROBOT, hw.robot))
        warning = control_rate_warning(cfg.control_rate_hz, self.hw.robot, armature=self.hw.actuators.armature,
                                       K_dr=cfg.K_dr,
                                       voltage_drive=self.hw.actuators.servo is Drive.VOLTAGE)
        if warning:
            self.get_logger().warning(warning)
        self.sim = Simulator(make_plant(cfg.plant, self.hw, physics_dt=cfg.physics_dt), self.hw,
                             control_dt=cfg.control_dt, seed=cfg.seed, watchdog_timeout_s=cfg.watchdog_timeout_s)
        self.sim.reset(np.array(cfg.q0))
        self._dt_ns = round(1e9 / cfg.control_rate_hz)

        self.pub_clock = self.create_publisher(ClockMsg, topics.CLOCK.name, qos(topics.CLOCK))
        self.pub_joints = self.create_publisher(JointState, cfg.joint_states_topic, qos(topics.JOINT_STATES))
        self.pub_odom = self.create_publisher(conv.Odometry, cfg.odom_topic, qos(topics.ODOM))
        self.pub_truth = self.create_publisher(conv.Odometry, cfg.ground_truth_topic, qos(topics.GROUND_TRUTH_ODOM))
        self.pub_truth_joints = self.create_publisher(JointState, cfg.ground_truth_joint_states_topic,
                                                      qos(topics.GROUND_TRUTH_JOINT_STATES))
        self.pub_diag = self.create_publisher(DiagnosticArray, cfg.diagnostics_topic, qos(topics.DIAGNOSTICS))
        if cfg.publish_robot_description:
            self.pub_urdf = self.create_publisher(String, cfg.robot_description_topic, qos(topics.ROBOT_DESCRIPTION))
            self.pub_urdf.publish(String(data=generate_urdf(self.hw.robot)))
        self._effort_subs = (
            self.create_subscription(JointState, cfg.wheel_effort_topic, lambda m: self._on_effort(WHEEL, m),
                                     qos(topics.WHEEL_EFFORT)),
            self.create_subscription(JointState, cfg.arm_effort_topic, lambda m: self._on_effort(ARM, m),
                                     qos(topics.ARM_EFFORT)))
        self._names = {WHEEL: topics.WHEEL_JOINTS, ARM: topics.ARM_JOINTS}
        self._topic_of = {WHEEL: cfg.wheel_effort_topic, ARM: cfg.arm_effort_topic}
        self._msg_joints, self._msg_odom, self._msg_truth = conv.joint_state(), conv.odometry(), conv.odometry()
        self._msg_truth_joints = conv.joint_state()
        self._lockstep = Lockstep(cfg.lockstep_timeout_s,
                                  cfg.first_tick_timeout_s if cfg.wait_for_graph else cfg.lockstep_timeout_s)
        self._newest = NewestCommands(self._dt_ns, (WHEEL, ARM), HOLD)  # realtime
        self.counters: dict[str, int] = {"rejected": 0, "lockstep_timeouts": 0, "missed_ticks": 0, "stale_ticks": 0}
        for side in (WHEEL, ARM):
            self.counters[f"rejected.{self._topic_of[side]}"] = 0
        #: Warnings throttled per key (a topic; lockstep timeouts): one busy topic never hides another.
        self._throttled_log = ThrottledLog(self.get_logger().warning, LOG_PERIOD_S)
        self._startup_log = ThrottledLog(self.get_logger().info, STARTUP_LOG_AFTER_S)
        self._created_s = time.monotonic()
        self.done = False
        #: Completed by _finish, after the last tick: ends the process's spin (mm_description.runtime.hosted.RunClock).
        self.finished: Future = Future()
        #: Wall-clock periods of the control loop (both modes), reported in the final /diagnostics.
        self.loop_stats = LoopStats(cfg.control_dt)
        self._started = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        #: The nodes the first tick waits for (wait_for_nodes, and the recorder with wait_for_recorder), and
        #: with them any node that reports its readers' matched writers before the first tick.
        self._awaited = set(cfg.wait_for_nodes) | ({RECORDER} if cfg.wait_for_recorder else set())
        #: Per node that reports them (its last /diagnostics): (writer?, topic) -> matched count of its reader
        #: (matched publishers) or of its writer (matched subscriptions).
        self._matches: dict[str, dict[tuple[bool, str], str]] = {}
        if cfg.wait_for_graph:
            self._status_sub = self.create_subscription(
                DiagnosticArray, cfg.diagnostics_topic, self._on_status, qos(topics.DIAGNOSTICS))
        self._start_timer = self.create_timer(0.02, self._try_start, clock=steady)
        self._watch_timer = None
        self._rt_timer = None
        self._schedule: Schedule | None = None  # realtime: the wall-clock schedule, from the first tick
        #: Messages published per per-tick topic (reported as ``published.<topic>`` in the final /diagnostics).
        self.published = {name: 0 for name in (topics.CLOCK.name, cfg.joint_states_topic, cfg.odom_topic,
                                               cfg.ground_truth_topic, cfg.ground_truth_joint_states_topic)}
        self._diag_k = -1  # tick of the last periodic /diagnostics
        self.get_logger().info(
            f"bridge: plant {cfg.plant.value}, hardware {self.hw.name}, {cfg.mode.value}, control "
            f"{cfg.control_rate_hz:g} Hz, physics {cfg.physics_hz:g} Hz, seed {cfg.seed}")

    # -- start-up ---------------------------------------------------------------------------------------

    def _graph_ready(self) -> bool:
        c = self.cfg
        if not (all(sub.get_publisher_count() > 0 for sub in self._effort_subs)
                and self.pub_joints.get_subscription_count() > 0 and self.pub_odom.get_subscription_count() > 0
                and (not c.wait_for_recorder or (self.pub_truth.get_subscription_count() > 0
                                                 and self.pub_truth_joints.get_subscription_count() > 0))
                and all(self.count_publishers(topic) > 0 for topic in c.wait_for_topics)):
            return False
        missing = self._unmatched()
        if missing and time.monotonic() - self._created_s > STARTUP_LOG_AFTER_S:
            self._startup_log("start-up", "the first tick waits for: " + "; ".join(missing))
        return not missing

    def _unmatched(self) -> list[str]:
        """graph_gate.unmatched over the nodes' reports and the bridge's own endpoints."""
        own_writers = (self.pub_clock, self.pub_joints, self.pub_odom, self.pub_truth, self.pub_truth_joints)
        own: dict[tuple[bool, str], str] = {(True, pub.topic_name): str(pub.get_subscription_count())
                                            for pub in own_writers}
        own.update({(False, sub.topic_name): str(sub.get_publisher_count()) for sub in self._effort_subs})

        def graph_count(writer: bool, topic: str) -> int:
            return self.count_publishers(topic) if writer else self.count_subscribers(topic)

        return unmatched({**self._matches, self.get_name(): own}, self._awaited, graph_count,
                         ignored=(self.cfg.diagnostics_topic, self.cfg.robot_description_topic))

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            matches = {(kv.key.startswith(topics.MATCHED_SUBSCRIPTIONS), kv.key.split(":", 1)[1]): kv.value
                       for kv in status.values
                       if kv.key.startswith((topics.MATCHED_PUBLISHERS, topics.MATCHED_SUBSCRIPTIONS))}
            if (matches or status.name in self._awaited) and status.name != self.get_name():
                self._matches[status.name] = matches

    def _try_start(self) -> None:
        if self._started or (self.cfg.wait_for_graph and not self._graph_ready()):
            return
        self._started = True
        self._start_timer.cancel()
        self.get_logger().info(f"first tick after {time.monotonic() - self._created_s:.2f} s of start-up"
                               + (": every reader and writer of the graph matched" if self.cfg.wait_for_graph else ""))
        if self.cfg.wait_for_graph:  # only the start waits for the nodes' reports
            self.destroy_subscription(self._status_sub)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.cfg.mode is Mode.LOCKSTEP:
            period = min(0.01, self.cfg.lockstep_timeout_s / 4.0)
            self._watch_timer = self.create_timer(period, self._check_deadline, clock=steady)
            self._publish_tick()
        else:
            start = time.monotonic()
            self._schedule = Schedule(self.cfg.control_dt, start, end_tick=self.cfg.duration_ticks)
            self._publish_tick(due_s=start)
            self._rt_timer = self.create_timer(self.cfg.control_dt, self._realtime_tick, clock=steady)

    # -- one tick -----------------------------------------------------------------------------------------

    def _publish_tick(self, *, due_s: float | None = None) -> None:
        """Publish /clock t_k and the state stamped t_k; in lockstep, start waiting for the commands.
        `due_s`: wall time [s] the tick was due (real time; its jitter is measured against it)."""
        self.loop_stats.tick(time.monotonic(), due_s=due_s)
        ob = self.sim.observe()
        t_ns = ob.k * self._dt_ns
        stamp = ns_to_stamp(t_ns)
        self.pub_clock.publish(ClockMsg(clock=stamp))
        self.pub_joints.publish(conv.fill_joint_state(self._msg_joints, stamp, ob.measurement, ob.tau_applied))
        m = ob.measurement
        self.pub_odom.publish(conv.fill_odometry(self._msg_odom, stamp, m.odom_pose, m.odom_twist))
        self.pub_truth.publish(conv.fill_truth(self._msg_truth, stamp, ob.truth))
        self.pub_truth_joints.publish(conv.fill_truth_joint_state(self._msg_truth_joints, stamp, ob.truth))
        for name in self.published:
            self.published[name] += 1
        period = self.cfg.diagnostics_period_ticks
        if ob.k // period > self._diag_k // period:  # every period ticks (real time: the first tick past one)
            self._diag_k = ob.k
            self._publish_diagnostics(stamp)
        if self.cfg.mode is Mode.LOCKSTEP:
            self._lockstep.wait(t_ns, time.monotonic())

    def _advance(self, step: Advance) -> None:
        self.sim.advance(step.wheel, step.arm)
        if self.cfg.duration_ticks and self.sim.k >= self.cfg.duration_ticks:
            self._finish()
            return
        if self.cfg.mode is Mode.LOCKSTEP:
            self._publish_tick()

    def _finish(self) -> None:
        # The state at t_end is not published: every tick that was published got its commands, so
        # each per-tick topic of the run holds exactly duration_ticks messages.
        self._lockstep.stop()
        self._publish_diagnostics(ns_to_stamp(self.sim.k * self._dt_ns), final=True)
        self._deliver(ACK_TIMEOUT_S)
        self.done = True
        self.finished.set_result(True)

    def _check_deadline(self) -> None:
        step = None if self.done else self._lockstep.expire(time.monotonic())
        if step is None:
            return
        self.counters["lockstep_timeouts"] = self._lockstep.timeouts
        self._throttled_log("lockstep timeout", f"lockstep timeout at t = {step.t_ns * 1e-9:.3f} s: "
                            f"missing {list(step.missing)}; zero torque")
        self._advance(step)

    def _realtime_tick(self) -> None:
        """Step the plant to the newest tick the wall clock has reached (mm_sim.realtime), each period with the
        command the motor drivers hold, and publish that tick's state (or end the run)."""
        schedule = self._schedule
        if self.done or schedule is None:
            return
        now = time.monotonic()
        plan = schedule.plan(now, self.sim.k)
        if plan is None:
            return
        for _ in range(plan.steps):
            commands, command_tick = self._newest.take()
            schedule.stale_step(self.sim.k, command_tick)
            self.sim.advance(commands[WHEEL], commands[ARM])  # type: ignore[arg-type]
        schedule.stepped_for(time.monotonic() - now)
        self.counters["missed_ticks"] = schedule.missed
        self.counters["stale_ticks"] = schedule.stale
        if plan.final:
            self._finish()
            return
        self._publish_tick(due_s=schedule.due_s(plan.target))

    # -- commands ------------------------------------------------------------------------------------------

    def _reject(self, side: str, reason: str, text: str) -> None:
        self.counters["rejected"] += 1
        self.counters[f"rejected.{self._topic_of[side]}"] += 1
        key = f"rejected.{reason}"
        self.counters[key] = self.counters.get(key, 0) + 1
        self._throttled_log(self._topic_of[side], f"rejected command on {self._topic_of[side]}: {text}")

    def _on_effort(self, side: str, msg: JointState) -> None:
        try:
            effort = conv.parse_effort(msg, self._names[side])
            t_ns = stamp_to_ns(msg.header.stamp)
        except conv.CommandRejected as err:
            self._reject(side, err.reason, str(err))
            return
        if self.done or not self._started:
            return
        if self.cfg.mode is Mode.REALTIME:
            refused = self._newest.put(side, t_ns, effort, self.sim.k * self._dt_ns)
            if refused is not None:
                self._reject(side, "stamp", refused)
            return
        outcome = self._lockstep.command(side, t_ns, effort)
        if isinstance(outcome, Rejected):
            self._reject(side, outcome.reason, outcome.text)
        elif outcome is not None:
            self._advance(outcome)

    def _publish_diagnostics(self, stamp: Any, *, final: bool = False) -> None:
        """The counters; the last report (`final`) adds ``finished`` = 1 and the wall-clock loop statistics
        ``loop.*`` (:class:`mm_sim.loop_stats.LoopStats`: achieved rate, jitter p50/p99, missed deadlines)."""
        counters: dict[str, int | float] = dict(self.counters)
        counters.update(self.sim.counters())
        if final:  # `finished` marks the last report (a launch's recorder ends on it, with `ticks`)
            counters.update(self.loop_stats.summary(missed=self.counters["missed_ticks"]))
            counters[topics.FINISHED] = 1
            counters.update({f"{topics.PUBLISHED}{name}": n for name, n in self.published.items()})
            if self._schedule is not None:
                counters.update(self._schedule.summary(time.monotonic(), self.sim.k))
        healthy, message = bridge_status(counters)
        self.pub_diag.publish(diagnostics_msg(
            name=self.get_name(), level=DiagnosticStatus.OK if healthy else DiagnosticStatus.WARN,
            message=message, values=dict(sorted(counters.items())),
            stamp_ns=stamp_to_ns(stamp), hardware_id="mm_sim", float_digits=None))

    def progress(self) -> Progress:
        """Ticks stepped and messages published per per-tick topic (mm_description.runtime.hosted.RunClock)."""
        return Progress(ticks=int(self.sim.k), published=dict(self.published),
                        realtime=self.cfg.mode is Mode.REALTIME)

    def _deliver(self, timeout_s: float) -> None:
        """Wait (at most `timeout_s` [s]) until every reader has acknowledged every message the bridge published,
        so that none is lost with the process; a writer still waiting by then is logged."""
        pending = wait_for_acks((self.pub_clock, self.pub_joints, self.pub_odom, self.pub_truth,
                                 self.pub_truth_joints, self.pub_diag), timeout_s)
        if pending:
            self.get_logger().warning(f"not acknowledged by every reader within {timeout_s} s: {', '.join(pending)}")

    def destroy_node(self) -> None:
        if not self.done and self.context.ok():  # stopped by a signal: the ticks published so far still arrive
            self._deliver(ACK_TEARDOWN_S)
        self.sim.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console script ``bridge``: run until `duration_s` of sim time (exit 0) or a shutdown signal."""
    return run_node(Bridge, args, until=lambda node: cast(Bridge, node).finished)


if __name__ == "__main__":
    sys.exit(main())
