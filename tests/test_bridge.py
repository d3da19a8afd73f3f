"""Topic-level tests of the bridge node: each test starts the real node on its own ROS domain and
drives it from a scripted controller in this process (lockstep unless stated)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from mm_bringup.orchestration.processes import lease_domain
from mm_bringup.testing import contract_qos
from mm_description import topics
from mm_description.dynamics import Model
from mm_description.params import PAPER

MODEL = Model(PAPER)
Q0 = [0.0, 0.0, 0.0, 0.0, 0.6, 0.8]

#: controller(k, joint_state) -> (wheel message fields, arm message fields) or None to stay silent.
#: One tick's commands: (wheel joint names, efforts) and (arm joint names, efforts), each None for none.
Commands = "tuple[tuple[list[str], list[float]] | None, tuple[list[str], list[float]] | None]"
Controller = Callable[[int, JointState], Commands]


def hold_arm(js: JointState) -> list[float]:
    """Gravity compensation + PD on the reported arm angles (keeps the arm at Q0)."""
    q = np.array(js.position[2:5])
    qd = np.array(js.velocity[2:5])
    G = MODEL.terms(np.concatenate([[0.0, 0.0, 0.0], q]), np.zeros(6)).G2
    return (G + 20.0 * (np.array(Q0[3:]) - q) - 1.0 * qd).tolist()


def wheels_and_hold(tau_R: float, tau_L: float) -> Controller:
    def ctl(k: int, js: JointState) -> Commands:
        return (list(topics.WHEEL_JOINTS), [tau_R, tau_L]), (list(topics.ARM_JOINTS), hold_arm(js))
    return ctl


class Run:
    """One bridge process plus a driver node on a fresh domain; collects what the bridge publishes."""

    def __init__(self, controller: Controller, *, params: dict[str, object], stamp_offset_ns: int = 0,
                 timeout_s: float = 90.0) -> None:
        self.lease = lease_domain()  # released when the run ends (below)
        self.domain = self.lease.domain_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = Node("bridge_test_driver", context=self.context)
        self.controller = controller
        self.stamp_offset_ns = stamp_offset_ns
        self.joint_states: list[JointState] = []
        self.odom: list[Odometry] = []
        self.truth: list[Odometry] = []
        self.raw: dict[str, list[bytes]] = {t: [] for t in ("/joint_states", "/odom", "/ground_truth/odom")}
        self.diagnostics: dict[str, str] = {}
        n = self.node
        n.create_subscription(JointState, "/joint_states", self._on_joints, contract_qos("/joint_states"))
        n.create_subscription(Odometry, "/odom", self.odom.append, contract_qos("/odom"))
        n.create_subscription(Odometry, "/ground_truth/odom", self.truth.append, contract_qos("/ground_truth/odom"))
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, contract_qos("/diagnostics"))
        for topic, kind in (("/joint_states", JointState), ("/odom", Odometry), ("/ground_truth/odom", Odometry)):
            n.create_subscription(kind, topic, self.raw[topic].append, contract_qos(topic), raw=True)
        # The start-up handshake (mm_description.topics.MATCHED_PUBLISHERS): the bridge's first tick waits
        # until this driver reports its readers matched, as every node of a run does.
        self._readers = [s for s in n.subscriptions if s.topic_name != "/diagnostics"]
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", contract_qos("/diagnostics"))
        n.create_timer(0.05, self._report_matches)
        params = {"wait_for_nodes": [n.get_name()], **params}
        self.pub_wheel = n.create_publisher(JointState, "/mm/platform/wheel_effort",
                                            contract_qos("/mm/platform/wheel_effort"))
        self.pub_arm = n.create_publisher(JointState, "/mm/arm/joint_effort", contract_qos("/mm/arm/joint_effort"))
        args = [sys.executable, "-m", "mm_sim.nodes.bridge", "--ros-args"]
        for key, value in params.items():
            args += ["-p", f"{key}:={_ros_value(value)}"]
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain))
        self.proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(n)
        deadline = time.monotonic() + timeout_s
        try:
            while self.proc.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            # drain what is still queued
            for _ in range(50):
                executor.spin_once(timeout_sec=0.01)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            self.output = self.proc.communicate()[0]
            executor.shutdown()
            n.destroy_node()
            rclpy.try_shutdown(context=self.context)
            self.lease.release()
        self.returncode = self.proc.returncode

    def _on_joints(self, msg: JointState) -> None:
        self.joint_states.append(msg)
        k = len(self.joint_states) - 1
        wheel, arm = self.controller(k, msg)
        stamp = msg.header.stamp
        if self.stamp_offset_ns:
            ns = stamp.sec * 1_000_000_000 + stamp.nanosec + self.stamp_offset_ns
            stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        for pub, fields in ((self.pub_wheel, wheel), (self.pub_arm, arm)):
            if fields is None:
                continue
            out = JointState()
            out.header.stamp = stamp
            out.name, out.effort = fields
            pub.publish(out)

    def _report_matches(self) -> None:
        values = [KeyValue(key=f"{topics.MATCHED_PUBLISHERS}{sub.topic_name}", value=str(sub.get_publisher_count()))
                  for sub in self._readers]
        self.pub_diag.publish(DiagnosticArray(status=[DiagnosticStatus(name=self.node.get_name(), values=values)]))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "bridge":
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def counter(self, key: str) -> int:
        return int(self.diagnostics.get(key, "0"))

    def truth_pose(self) -> np.ndarray:
        """[x, y, phi] of every /ground_truth/odom message."""
        return np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                          2.0 * np.arctan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w)] for m in self.truth])


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(repr(v if isinstance(v, str) else float(v)) for v in value) + "]"
    return str(value)


#: The bridge at 500 Hz: these tests count its 2 ms ticks (their scripts, stamps and integrations are per 2 ms).
BASE = {"q0": Q0, "lockstep_timeout_s": 2.0, "diagnostics_period_ticks": 50, "control_rate_hz": 500.0}


def test_equal_wheel_torques_drive_straight() -> None:
    run = Run(wheels_and_hold(0.04, 0.04), params={**BASE, "plant": "pybullet", "hardware": "ideal",
                                                   "duration_s": 0.5})
    assert run.returncode == 0, run.output
    assert len(run.truth) == 250  # one state per tick; the state at t_end is not published
    pose = run.truth_pose()[-1]
    assert pose[0] > 0.03
    assert abs(pose[1]) < 1e-3 and abs(pose[2]) < 1e-3
    assert run.counter("lockstep_timeouts") == 0


def test_opposite_wheel_torques_turn_in_place() -> None:
    run = Run(wheels_and_hold(0.03, -0.03), params={**BASE, "plant": "pybullet", "hardware": "ideal",
                                                    "duration_s": 0.5})
    assert run.returncode == 0, run.output
    pose = run.truth_pose()[-1]
    assert pose[2] > 0.3
    assert np.hypot(pose[0], pose[1]) < 5e-3


def test_encoder_odometry_stays_within_1_mm_of_ground_truth_over_a_10_s_straight_run() -> None:
    """Paper hardware (12000 counts per wheel rev, radio delay); measured drift 3e-5 m over ~1.7 m."""
    def ctl(k: int, js: JointState) -> Commands:
        v = 0.5 * PAPER.r * (js.velocity[0] + js.velocity[1])
        tau = 0.3 * (0.2 - v) + 0.02
        return (list(topics.WHEEL_JOINTS), [tau, tau]), (list(topics.ARM_JOINTS), hold_arm(js))

    run = Run(ctl, params={**BASE, "plant": "pybullet", "hardware": "paper", "duration_s": 10.0,
                           "diagnostics_period_ticks": 1000})
    assert run.returncode == 0, run.output
    assert len(run.odom) == len(run.truth) == 5000
    odom = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in run.odom])
    truth = run.truth_pose()[:, :2]
    assert truth[-1, 0] > 1.0
    drift = np.hypot(*(odom - truth).T).max()
    assert drift < 1e-3, drift


def _script(k: int) -> tuple[list[float], list[float]]:
    t = 0.002 * k
    G0 = MODEL.terms(np.array(Q0), np.zeros(6)).G2
    wheels = [0.05 + 0.03 * np.sin(4 * t), 0.05 - 0.03 * np.sin(4 * t)]
    arm = (G0 + np.array([0.004 * np.sin(3 * t), 0.01 * np.sin(5 * t), 0.004 * np.cos(4 * t)])).tolist()
    return wheels, arm


def test_model_plant_through_the_bridge_matches_forward_dynamics_integrated_alone() -> None:
    ticks = 100

    def ctl(k: int, js: JointState) -> Commands:
        w, a = _script(k)
        return (list(topics.WHEEL_JOINTS), w), (list(topics.ARM_JOINTS), a)

    run = Run(ctl, params={**BASE, "plant": "model", "hardware": "ideal", "duration_s": ticks * 0.002})
    assert run.returncode == 0, run.output
    # Independent integration: RK4 of Model.forward_dynamics at the 2 kHz physics step, torque held per tick.
    q, nu, h = np.array(Q0), np.zeros(5), 0.0005
    expected = [q.copy()]
    for k in range(ticks):
        w, a = (np.array(x) for x in _script(k))
        for _ in range(4):
            def f(q_: np.ndarray, nu_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                return MODEL.q_dot(q_, nu_), MODEL.forward_dynamics(q_, nu_, w, a)
            k1 = f(q, nu)
            k2 = f(q + h / 2 * k1[0], nu + h / 2 * k1[1])
            k3 = f(q + h / 2 * k2[0], nu + h / 2 * k2[1])
            k4 = f(q + h * k3[0], nu + h * k3[1])
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            nu = nu + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        expected.append(q.copy())
    expected_arr = np.array(expected)
    pose = run.truth_pose()
    arm = np.array([m.position[2:5] for m in run.joint_states])
    assert len(pose) == ticks  # states at t_0 .. t_{N-1}
    assert np.abs(expected_arr[-2, :2] - expected_arr[0, :2]).max() > 0.01  # it moved
    np.testing.assert_allclose(pose, expected_arr[:-1, :3], atol=1e-9)
    np.testing.assert_allclose(arm, expected_arr[:-1, 3:], atol=1e-9)


def test_two_lockstep_runs_with_the_same_seed_are_bit_identical(tmp_path: Path) -> None:
    preset = yaml.safe_load((Path(__file__).resolve().parents[1] / "src/mm_sim/mm_sim/presets/paper.yaml").read_text())
    preset["link"].update(command_loss=0.1, command_jitter_s=0.016, sensor_loss=0.1, sensor_jitter_s=0.008)
    lossy = tmp_path / "lossy.yaml"
    lossy.write_text(yaml.safe_dump(preset))
    params = {**BASE, "plant": "pybullet", "hardware_file": str(lossy), "duration_s": 0.3, "seed": 11}

    def ctl(k: int, js: JointState) -> Commands:
        return (list(topics.WHEEL_JOINTS), [0.05, 0.02]), (list(topics.ARM_JOINTS), hold_arm(js))

    a, b = Run(ctl, params=params), Run(ctl, params=params)
    assert a.returncode == b.returncode == 0, a.output + b.output
    for topic in a.raw:
        assert len(a.raw[topic]) == 150
        assert a.raw[topic] == b.raw[topic], topic
    assert a.counter("radio.command_lost") > 0  # the seeded radio was really exercised
    c = Run(ctl, params={**params, "seed": 12})
    assert c.raw["/joint_states"] != a.raw["/joint_states"]


def test_stale_commands_are_rejected_and_the_watchdog_zeroes_torque() -> None:
    """Commands stamped one tick in the past: rejected; every tick times out and runs with zero torque."""
    run = Run(wheels_and_hold(0.2, 0.2), params={**BASE, "plant": "model", "hardware": "ideal", "duration_s": 0.04,
                                                 "lockstep_timeout_s": 0.02}, stamp_offset_ns=-2_000_000)
    assert run.returncode == 0, run.output
    assert run.counter("rejected.stamp") > 0
    assert run.counter("lockstep_timeouts") == 20
    assert run.counter("watchdog_trips") == 40  # both subsystems, every tick
    assert all(e == 0.0 for m in run.joint_states for e in m.effort)


def test_realtime_watchdog_trips_when_the_command_stream_stops() -> None:
    def ctl(k: int, js: JointState) -> Commands:
        if k >= 20:
            return None, None
        return (list(topics.WHEEL_JOINTS), [0.1, 0.1]), (list(topics.ARM_JOINTS), hold_arm(js))

    # PyBullet, which computes faster than real time: a real-time plant that cannot keep up steps up to 50 ms of
    # sim per wake-up with one held command (mm_sim.realtime), which no PD loop survives.
    run = Run(ctl, params={**BASE, "plant": "pybullet", "hardware": "ideal", "mode": "realtime", "duration_s": 0.6,
                           "watchdog_timeout_s": 0.05})
    assert run.returncode == 0, run.output
    assert run.counter("watchdog_trips") > 0
    assert run.joint_states[-1].effort[:2] == pytest.approx([0.0, 0.0])
    assert any(m.effort[0] == pytest.approx(0.1) for m in run.joint_states)


def test_nan_and_malformed_commands_are_rejected_without_a_crash() -> None:
    bad: list[tuple[list[str], list[float]]] = [
        (list(topics.WHEEL_JOINTS), [float("nan"), 0.0]),
        (list(topics.WHEEL_JOINTS), [float("inf"), 0.0]),
        (["wheel_right_joint", "elbow"], [0.1, 0.1]),
        (list(topics.WHEEL_JOINTS), [0.1]),
        ([], []),
        (list(reversed(topics.WHEEL_JOINTS)) + ["extra"], [0.1, 0.1, 0.1]),
    ]

    def ctl(k: int, js: JointState) -> Commands:
        arm = (list(topics.ARM_JOINTS), hold_arm(js))
        if k < len(bad):
            return bad[k], arm  # bad wheel command: rejected; the tick times out, wheels get zero
        # valid, with the names in reversed order (allowed: reordered by name)
        return (list(reversed(topics.WHEEL_JOINTS)), [0.02, 0.05]), arm

    run = Run(ctl, params={**BASE, "plant": "pybullet", "hardware": "paper", "duration_s": 0.1,
                           "lockstep_timeout_s": 0.05})
    assert run.returncode == 0, run.output
    # A command that arrives after its tick timed out (a loaded machine, 50 ms) is rejected by its stamp too.
    assert run.counter("rejected") - run.counter("rejected.stamp") == len(bad)
    assert run.counter("rejected.non_finite") == 2
    assert run.counter("rejected.names") == 3
    assert run.counter("rejected.length") == 1
    assert run.counter("lockstep_timeouts") >= len(bad)
    assert len(run.joint_states) == 50
    # after the bad ticks the reordered command is applied: R = 0.05, L = 0.02 (one tick of radio delay)
    assert run.joint_states[-1].effort[:2] == pytest.approx([0.05, 0.02])
