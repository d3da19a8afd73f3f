"""Topic-level tests of the mm_control nodes: the four console scripts run as subprocesses on their own ROS
domain; this process feeds them messages and checks that they publish what the library computes for the
same inputs, and that NaN or malformed input is rejected, counted on /diagnostics, and survived."""

from __future__ import annotations

import math
import os
import subprocess
from collections.abc import Iterator

import numpy as np
import pytest
from mm_bringup.orchestration.processes import find_executable, lease_domain
from mm_bringup.testing import (CONTROL_INPUTS, CONTROL_NODES, CONTROL_OUTPUTS, NodeProcesses, Peer, reference_messages,
                                sensor_messages)
from mm_description import topics
from mm_description.dynamics import Model
from mm_description.params import PAPER
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from mm_control import conversions as conv
from mm_control.arm import ArmController
from mm_control.computed_torque import ComputedTorqueController
from mm_control.gains import load_gains
from mm_control.platform import PlatformController
from mm_control.trajectory_file import load_trajectory

GAINS = load_gains()
TRAJ = load_trajectory("paper")
SEC = 1_000_000_000

@pytest.fixture(scope="module")
def harness() -> Iterator[Peer]:
    with lease_domain() as lease:
        yield from _harness(lease.domain_id)


def _harness(domain: int) -> Iterator[Peer]:
    procs = NodeProcesses(domain)
    procs.start(CONTROL_NODES)
    h = Peer("control_nodes_test", domain, CONTROL_INPUTS, CONTROL_OUTPUTS)
    try:
        yield h
    finally:
        h.close()
        procs.assert_clean_exit()


# -------------------------------------------------------------------------------- messages


def _state(t: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A robot state near the paper reference at `t`: q (6,), nu (5,)."""
    rng = np.random.default_rng(seed)
    ref = TRAJ.reference(t)
    q = np.concatenate([ref.platform.q_v_r, ref.arm.q_r_des]) + rng.normal(0.0, 0.03, 6)
    nu = np.concatenate([ref.platform.V_ref, ref.arm.q_r_des_dot]) + rng.normal(0.0, 0.05, 5)
    return q, nu


def _odom(q: np.ndarray, nu: np.ndarray, stamp_ns: int) -> Odometry:
    return sensor_messages(q, nu, stamp_ns)[0]


def _joints(q: np.ndarray, nu: np.ndarray, stamp_ns: int) -> JointState:
    return sensor_messages(q, nu, stamp_ns, wheel_angles=(0.3, -0.2), wheel_rates=(1.5, 1.4))[1]


def _references(t: float, stamp_ns: int) -> tuple[MultiDOFJointTrajectory, JointTrajectory]:
    msgs = reference_messages(TRAJ.reference(t), stamp_ns)
    return msgs["/mm/reference/platform"], msgs["/mm/reference/arm"]


def _efforts(msg: JointState) -> np.ndarray:
    return np.array(msg.effort)


# ------------------------------------------------------------------------------------ tests


def test_platform_controller_publishes_the_library_torque_and_survives_nan(harness: Peer) -> None:
    h = harness
    h.wait_matched(["/odom", "/joint_states", "/mm/reference/platform", "/mm/reference/arm"],
                   ["/mm/platform/wheel_effort", "/mm/platform/desired_velocity"])
    lib = PlatformController(Model(PAPER), kinematic=GAINS.kinematic, platform=GAINS.platform, arm=GAINS.arm)
    for k, t in enumerate((5.0, 5.002)):
        stamp = int(round(t * SEC))
        q, nu = _state(t, k)
        odom, joints = _odom(q, nu, stamp), _joints(q, nu, stamp)
        pref, aref = _references(t, stamp)
        for topic, msg in (("/odom", odom), ("/joint_states", joints), ("/mm/reference/platform", pref),
                           ("/mm/reference/arm", aref)):
            h.pub[topic].publish(msg)
        h.spin_until(lambda: stamp in h.by_stamp("/mm/platform/wheel_effort")
                     and stamp in h.by_stamp("/mm/platform/desired_velocity"), f"wheel effort at {t} s")
        # the library on the very same (converted) inputs
        q_v, V = conv.odometry_from_msg(odom, frame_id="odom", child_frame_id="base_link")
        q_r, q_r_dot = conv.joint_state_from_msg(joints, arm_joints=topics.ARM_JOINTS,
                                                 wheel_joints=topics.WHEEL_JOINTS)
        out = lib.compute(np.concatenate([q_v, q_r]), np.concatenate([V, q_r_dot]),
                          conv.platform_reference_from_msg(pref, frame_id="odom"),
                          conv.arm_reference_from_msg(aref, arm_joints=topics.ARM_JOINTS))
        np.testing.assert_allclose(_efforts(h.by_stamp("/mm/platform/wheel_effort")[stamp]), out.tau_v, rtol=1e-12,
                                   atol=1e-14)
        V_des, V_des_dot = conv.desired_velocity_from_msg(h.by_stamp("/mm/platform/desired_velocity")[stamp],
                                                          frame_id="base_link")
        np.testing.assert_allclose(V_des, out.command.V_des, rtol=1e-12)
        np.testing.assert_allclose(V_des_dot, out.command.V_des_dot, rtol=1e-12)
    assert list(h.by_stamp("/mm/platform/wheel_effort")[stamp].name) == list(topics.WHEEL_JOINTS)

    # NaN in /odom, an unknown joint name, a wrong-length reference: rejected and counted, no command
    stamp = int(round(5.004 * SEC))
    q, nu = _state(5.004, 7)
    bad_odom = _odom(q, nu, stamp)
    bad_odom.twist.twist.angular.z = math.nan
    bad_joints = _joints(q, nu, stamp)
    bad_joints.name = [*topics.WHEEL_JOINTS, "arm_joint_1", "arm_joint_2", "gripper"]
    pref, aref = _references(5.004, stamp)
    aref.points[0].accelerations = [0.0, 0.0]
    for topic, msg in (("/odom", bad_odom), ("/joint_states", bad_joints), ("/mm/reference/platform", pref),
                       ("/mm/reference/arm", aref)):
        h.pub[topic].publish(msg)
    h.spin_until(lambda: h.counter("platform_controller", "rejected./odom") >= 1
                 and h.counter("platform_controller", "rejected./joint_states") >= 1
                 and h.counter("platform_controller", "rejected./mm/reference/arm") >= 1,
                 "rejections on /diagnostics")
    # still alive: the next tick is computed
    stamp2 = int(round(5.006 * SEC))
    q, nu = _state(5.006, 8)
    pref, aref = _references(5.006, stamp2)
    for topic, msg in (("/odom", _odom(q, nu, stamp2)), ("/joint_states", _joints(q, nu, stamp2)),
                       ("/mm/reference/platform", pref), ("/mm/reference/arm", aref)):
        h.pub[topic].publish(msg)
    h.spin_until(lambda: stamp2 in h.by_stamp("/mm/platform/wheel_effort"), "wheel effort after the NaN")
    assert stamp not in h.by_stamp("/mm/platform/wheel_effort")
    assert all(np.all(np.isfinite(_efforts(m))) for m in h.by_stamp("/mm/platform/wheel_effort").values())
    diag = h.diagnostics["platform_controller"]
    assert {"V1", "V2", "V3", "W", "D_v", "ticks"} <= set(diag)
    assert float(diag["V3"]) > 0.0


def test_arm_controller_publishes_the_library_torque_and_survives_nan(harness: Peer) -> None:
    h = harness
    h.wait_matched(["/odom", "/joint_states", "/mm/reference/arm", "/test/desired_velocity"],
                   ["/mm/arm/joint_effort"])
    lib = ArmController(Model(PAPER), arm=GAINS.arm)
    t = 12.0
    stamp = int(round(t * SEC))
    q, nu = _state(t, 3)
    odom, joints = _odom(q, nu, stamp), _joints(q, nu, stamp)
    _, aref = _references(t, stamp)
    V_des, V_des_dot = np.array([0.08, 0.02]), np.array([0.01, -0.03])
    vel = conv.desired_velocity_to_msg(V_des, V_des_dot, stamp, frame_id="base_link")
    for topic, msg in (("/joint_states", joints), ("/odom", odom), ("/mm/reference/arm", aref),
                       ("/test/desired_velocity", vel)):
        h.pub[topic].publish(msg)
    h.spin_until(lambda: stamp in h.by_stamp("/mm/arm/joint_effort"), "arm effort")
    q_v, V = conv.odometry_from_msg(odom, frame_id="odom", child_frame_id="base_link")
    out = lib.compute(np.concatenate([q_v, q[3:]]), np.concatenate([V, nu[2:]]),
                      conv.arm_reference_from_msg(aref, arm_joints=topics.ARM_JOINTS), V_des, V_des_dot)
    np.testing.assert_allclose(_efforts(h.by_stamp("/mm/arm/joint_effort")[stamp]), out.tau_r, rtol=1e-12,
                               atol=1e-14)

    stamp_nan = int(round(12.002 * SEC))
    bad = conv.desired_velocity_to_msg(np.array([math.nan, 0.0]), V_des_dot, stamp_nan, frame_id="base_link")
    _, aref = _references(12.002, stamp_nan)
    for topic, msg in (("/joint_states", _joints(q, nu, stamp_nan)), ("/odom", _odom(q, nu, stamp_nan)),
                       ("/mm/reference/arm", aref), ("/test/desired_velocity", bad)):
        h.pub[topic].publish(msg)
    h.spin_until(lambda: h.counter("arm_controller", "rejected./test/desired_velocity") >= 1, "NaN rejection")
    stale = _joints(q, nu, stamp)  # a stamp from the past
    h.pub["/joint_states"].publish(stale)
    h.spin_until(lambda: h.counter("arm_controller", "rejected./joint_states") >= 1, "stale-stamp rejection")
    stamp2 = int(round(12.004 * SEC))
    _, aref = _references(12.004, stamp2)
    vel = conv.desired_velocity_to_msg(V_des, V_des_dot, stamp2, frame_id="base_link")
    for topic, msg in (("/joint_states", _joints(q, nu, stamp2)), ("/odom", _odom(q, nu, stamp2)),
                       ("/mm/reference/arm", aref), ("/test/desired_velocity", vel)):
        h.pub[topic].publish(msg)
    h.spin_until(lambda: stamp2 in h.by_stamp("/mm/arm/joint_effort"), "arm effort after the NaN")
    assert stamp_nan not in h.by_stamp("/mm/arm/joint_effort")
    assert {"V1", "V2", "V3", "D_r"} <= set(h.diagnostics["arm_controller"])


def test_computed_torque_controller_publishes_both_library_torques(harness: Peer) -> None:
    h = harness
    h.wait_matched(["/odom", "/joint_states", "/mm/reference/platform", "/mm/reference/arm"],
                   ["/ct/wheel_effort", "/ct/joint_effort"])
    lib = ComputedTorqueController(Model(PAPER), gains=GAINS.computed_torque)
    # The node already ticked on the platform test's inputs (last stamp 5.006 s, shared topics) and
    # rejects inputs stamped more than 1 s after its last tick when no /clock has come (far future).
    t = 5.5
    stamp = int(round(t * SEC))
    q, nu = _state(t, 5)
    odom, joints = _odom(q, nu, stamp), _joints(q, nu, stamp)
    pref, aref = _references(t, stamp)
    for topic, msg in (("/odom", odom), ("/joint_states", joints), ("/mm/reference/platform", pref),
                       ("/mm/reference/arm", aref)):
        h.pub[topic].publish(msg)
    h.spin_until(lambda: stamp in h.by_stamp("/ct/wheel_effort") and stamp in h.by_stamp("/ct/joint_effort"),
                 "computed-torque efforts")
    q_v, V = conv.odometry_from_msg(odom, frame_id="odom", child_frame_id="base_link")
    out = lib.compute(np.concatenate([q_v, q[3:]]), np.concatenate([V, nu[2:]]),
                      conv.platform_reference_from_msg(pref, frame_id="odom"),
                      conv.arm_reference_from_msg(aref, arm_joints=topics.ARM_JOINTS))
    np.testing.assert_allclose(_efforts(h.by_stamp("/ct/wheel_effort")[stamp]), out.tau_v, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(_efforts(h.by_stamp("/ct/joint_effort")[stamp]), out.tau_r, rtol=1e-12, atol=1e-14)
    # /diagnostics comes every 50 ticks or from the node's 1 s idle timer: wait for it.
    h.spin_until(lambda: "e_x" in h.diagnostics.get("computed_torque_controller", {}),
                 "computed-torque diagnostics of a tick")
    assert {"e_x", "e_phi", "e_q3", "ticks"} <= set(h.diagnostics["computed_torque_controller"])


def test_trajectory_generator_publishes_the_reference_of_each_clock_tick_until_the_end(harness: Peer) -> None:
    h = harness
    h.wait_matched(["/clock"], ["/gen/platform", "/gen/arm"])
    for t in (1.5, 1.502):
        stamp = int(round(t * SEC))
        h.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(stamp)))
        h.spin_until(lambda: stamp in h.by_stamp("/gen/platform") and stamp in h.by_stamp("/gen/arm"),
                     f"references at {t} s")
        ref = TRAJ.reference(t)
        p = conv.platform_reference_from_msg(h.by_stamp("/gen/platform")[stamp], frame_id="odom")
        np.testing.assert_allclose([p.x_r, p.y_r, p.phi_r, p.v_r, p.w_r, p.v_r_dot, p.w_r_dot],
                                   [ref.platform.x_r, ref.platform.y_r, ref.platform.phi_r, ref.platform.v_r,
                                    ref.platform.w_r, ref.platform.v_r_dot, ref.platform.w_r_dot],
                                   rtol=1e-12, atol=1e-15)
        a = conv.arm_reference_from_msg(h.by_stamp("/gen/arm")[stamp], arm_joints=topics.ARM_JOINTS)
        np.testing.assert_allclose(a.q_r_des_ddot, ref.arm.q_r_des_ddot, rtol=1e-12, atol=1e-15)
    h.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(SEC)))  # goes back in time: rejected
    h.spin_until(lambda: h.counter("trajectory_generator", "rejected./clock") >= 1, "clock rejection")
    # walk the clock to the end: a /clock jumping more than 1 s ahead is rejected as from the far future
    for stamp in range(2 * SEC, 40 * SEC + 1, SEC // 2):
        h.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(stamp)))
        h.spin_until(lambda: stamp in h.by_stamp("/gen/platform"), f"references at {stamp} ns")
    end = 41 * SEC
    h.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(end)))
    h.spin_until(lambda: h.diagnostic_messages.get("trajectory_generator", "").startswith("finished"),
                 "the finished status")
    assert end not in h.by_stamp("/gen/platform")


@pytest.mark.parametrize(("args", "expected"), [
    (["-p", "kx:=0.0"], ["kx", "0.0", "> 0"]),
    (["-p", "K_dv:=[3.9, -0.09]"], ["K_dv", "-0.09", "positive definite"]),
])
def test_invalid_gain_fails_at_start_naming_parameter_value_and_range(args: list[str], expected: list[str],
                                                                      ros_domain: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.run([find_executable("platform_controller"), "--ros-args", *args], env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    for text in expected:
        assert text in proc.stderr + proc.stdout


@pytest.mark.parametrize(("args", "expected"), [
    (["-p", "odom_topic:=bad topic"], ["odom_topic", "'bad topic'", "a ROS 2 topic name", "' ' at index 3"]),
    (["-p", "joint_states_topic:=/joint_states/"], ["joint_states_topic", "ends with '/'"]),
], ids=["space", "trailing_slash"])
def test_an_invalid_topic_name_fails_at_start_in_one_line_naming_the_parameter(
        args: list[str], expected: list[str], ros_domain: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.run([find_executable("arm_controller"), "--ros-args", *args], env=env, capture_output=True,
                          text=True, timeout=60)
    output = proc.stderr + proc.stdout
    assert proc.returncode == 2, output
    assert "Traceback" not in output, output
    assert len([line for line in output.splitlines() if "invalid parameter" in line]) == 1, output
    for text in expected:
        assert text in output, output
