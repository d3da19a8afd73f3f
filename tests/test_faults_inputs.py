"""Fault matrix 2: malformed input on every input topic of every node.

NaN, inf, wrong-length arrays, unknown joint names, wrong frames (of /odom, the platform reference and the
desired velocity), stamps from the past and from the far future, sent to the real node processes on their own
ROS domain:

- bridge: /mm/platform/wheel_effort, /mm/arm/joint_effort;
- platform_controller: /odom, /joint_states, /mm/reference/platform, /mm/reference/arm;
- arm_controller: /odom, /joint_states, /mm/reference/arm, /mm/platform/desired_velocity;
- computed_torque_controller: /odom, /joint_states, /mm/reference/platform, /mm/reference/arm;
- trajectory_generator: /clock (integers only: past and far-future stamps);
- the recorder has no input it interprets (it stores raw bytes).

Each bad message must be counted as rejected on /diagnostics (``rejected.<topic>``), no node may crash,
every node must still compute the next good tick, and no published value may be non-finite.
"""

from __future__ import annotations

import array
import math
import subprocess
from collections.abc import Callable, Iterator
from copy import deepcopy
from typing import Any

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from mm_bringup.orchestration.processes import lease_domain
from mm_bringup.testing import (CONTROL_INPUTS, CONTROL_NODES, CONTROL_OUTPUTS, DESIRED_VELOCITY, Peer,
                                assert_clean_exit, reference_messages, sensor_messages, start_nodes, stop_nodes)
from mm_control import conversions as conv
from mm_control.nodes.common import MAX_FUTURE_NS
from mm_control.trajectory_file import load_trajectory
from mm_description import topics

SEC = 1_000_000_000
DT = 2_000_000
TRAJ = load_trajectory("paper")
FAR_FUTURE_NS = 100 * SEC
assert FAR_FUTURE_NS > MAX_FUTURE_NS

INPUTS: dict[str, list[str]] = {
    "platform_controller": ["/odom", "/joint_states", "/mm/reference/platform", "/mm/reference/arm"],
    "arm_controller": ["/odom", "/joint_states", "/mm/reference/arm", DESIRED_VELOCITY],
    "computed_torque_controller": ["/odom", "/joint_states", "/mm/reference/platform", "/mm/reference/arm"],
}


def numbers(msg: Any) -> list[float]:
    """Every float field of a message, recursively (sequences included)."""
    out: list[float] = []
    if isinstance(msg, float):
        return [msg]
    if isinstance(msg, (list, tuple, array.array, np.ndarray)):
        for item in msg:
            out += numbers(float(item) if isinstance(item, (np.floating, float)) else item)
        return out
    if hasattr(msg, "get_fields_and_field_types"):
        for name in msg.get_fields_and_field_types():
            out += numbers(getattr(msg, name))
    return out


# ------------------------------------------------------------------------------- good messages


def good_messages(stamp_ns: int) -> dict[str, Any]:
    """One consistent set of inputs for tick `stamp_ns` near the paper reference."""
    t = stamp_ns * 1e-9
    ref = TRAJ.reference(t)
    q = np.concatenate([ref.platform.q_v_r, ref.arm.q_r_des]) + 0.01
    nu = np.concatenate([ref.platform.V_ref, ref.arm.q_r_des_dot])
    odom, joints = sensor_messages(q, nu, stamp_ns, wheel_angles=(0.3, -0.2), wheel_rates=(1.5, 1.4))
    return {
        "/odom": odom, "/joint_states": joints, **reference_messages(ref, stamp_ns),
        DESIRED_VELOCITY: conv.desired_velocity_to_msg(np.array([0.08, 0.02]), np.array([0.01, -0.03]), stamp_ns,
                                                       frame_id=topics.BASE_FRAME),
    }


def _restamp(msg: Any, stamp_ns: int) -> Any:
    out = deepcopy(msg)
    out.header.stamp = conv.ns_to_stamp(stamp_ns)
    return out


def bad_messages(topic: str, good: Any, *, past_ns: int, future_ns: int) -> dict[str, Any]:
    """The faults of `topic`, each a corrupted copy of `good`: {fault name: message}."""
    faults: dict[str, Any] = {"past stamp": _restamp(good, past_ns), "far-future stamp": _restamp(good, future_ns)}

    def variant(mutate: Callable[[Any], None]) -> Any:
        msg = deepcopy(good)
        mutate(msg)
        return msg

    if topic == "/odom":
        faults["nan"] = variant(lambda m: setattr(m.pose.pose.position, "x", math.nan))
        faults["inf"] = variant(lambda m: setattr(m.twist.twist.angular, "z", math.inf))
        faults["unknown frame (no names in Odometry)"] = variant(lambda m: setattr(m, "child_frame_id", "gripper"))
        faults["degenerate quaternion (no arrays in Odometry)"] = variant(
            lambda m: setattr(m.pose.pose.orientation, "w", 0.0) or setattr(m.pose.pose.orientation, "z", 0.0))
    elif topic == "/joint_states":
        faults["nan"] = variant(lambda m: setattr(m, "position", [*m.position[:4], math.nan]))
        faults["inf"] = variant(lambda m: setattr(m, "velocity", [math.inf, *m.velocity[1:]]))
        faults["wrong length"] = variant(lambda m: setattr(m, "position", list(m.position[:4])))
        faults["unknown joint"] = variant(lambda m: setattr(m, "name", [*m.name[:4], "gripper"]))
    elif topic in ("/mm/reference/platform", DESIRED_VELOCITY):
        faults["nan"] = variant(lambda m: setattr(m.points[0].velocities[0].linear, "x", math.nan))
        faults["inf"] = variant(lambda m: setattr(m.points[0].accelerations[0].angular, "z", -math.inf))
        faults["wrong length"] = variant(lambda m: setattr(m.points[0], "accelerations", []))
        faults["unknown joint"] = variant(lambda m: setattr(m, "joint_names", ["base"]))
        # the reference is in odom, V_des in base_link: each in the other's frame
        wrong_frame = topics.BASE_FRAME if topic == "/mm/reference/platform" else topics.ODOM_FRAME
        faults["wrong frame"] = variant(lambda m: setattr(m.header, "frame_id", wrong_frame))
    elif topic == "/mm/reference/arm":
        faults["nan"] = variant(lambda m: setattr(m.points[0], "positions", [math.nan, *m.points[0].positions[1:]]))
        faults["inf"] = variant(lambda m: setattr(m.points[0], "accelerations",
                                                  [*m.points[0].accelerations[:2], math.inf]))
        faults["wrong length"] = variant(lambda m: setattr(m.points[0], "velocities", list(m.points[0].velocities[:2])))
        faults["unknown joint"] = variant(lambda m: setattr(m, "joint_names", ["q1", "q2", "gripper"]))
    else:
        raise KeyError(topic)
    return faults


# ----------------------------------------------------------------------------- control nodes


@pytest.fixture(scope="module")
def control() -> Iterator[tuple[Peer, dict[str, subprocess.Popen[str]]]]:
    with lease_domain() as lease:
        yield from _control(lease.domain_id)


def _control(domain: int) -> Iterator[tuple[Peer, dict[str, subprocess.Popen[str]]]]:
    procs = start_nodes(CONTROL_NODES, domain)
    peer = Peer("faults_peer", domain, CONTROL_INPUTS, CONTROL_OUTPUTS)
    try:
        yield peer, procs
    finally:
        rejected = {name: [t for t in INPUTS.get(name, []) if peer.counter(name, f"rejected.{t}") > 0]
                    for name in procs}
        peer.close()
        outputs = stop_nodes(procs)
        assert_clean_exit(procs, outputs)
        for name in procs:
            for topic in rejected[name]:  # the log is throttled per topic: one topic never hides another
                assert f"rejected a message on {topic} " in outputs[name], f"{name}, {topic}:\n{outputs[name]}"


def test_every_malformed_input_of_every_controller_is_rejected_counted_and_survived(control) -> None:  # noqa: ANN001
    peer, procs = control
    p = peer
    # /clock: the generator's subscription and the time source of each of the four nodes
    p.spin_until(lambda: all(p.pub[t].get_subscription_count() >= 1 for t in CONTROL_INPUTS)
                 and p.pub["/clock"].get_subscription_count() >= 5
                 and all(p.node.count_publishers(t) >= 1 for t in ("/mm/platform/wheel_effort",
                                                                   "/mm/arm/joint_effort", "/ct/wheel_effort")),
                 "discovery")
    p.wait_matched((), CONTROL_OUTPUTS)  # every writer has matched the peer's reader: the first tick is not lost
    t0 = 7 * SEC
    p.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(t0)))  # the nodes' sim time: the far-future reference
    p.spin_until(lambda: t0 in p.by_stamp("/gen/platform"), "references at t0")
    effort_topics = ("/mm/platform/wheel_effort", "/mm/arm/joint_effort", "/ct/wheel_effort")

    def tick(stamp_ns: int) -> None:
        for topic, msg in good_messages(stamp_ns).items():
            p.pub[topic].publish(msg)
        p.spin_until(lambda: all(stamp_ns in p.by_stamp(t) for t in effort_topics), f"every effort at {stamp_ns} ns")

    tick(t0)
    p.spin_until(lambda: all(p.counter(n, "ticks") >= 1 for n in INPUTS), "first diagnostics")
    before = {(n, t): p.counter(n, f"rejected.{t}") for n, ts in INPUTS.items() for t in ts}
    future_before = {n: p.counter(n, "rejected_future_stamp") for n in INPUTS}
    t1 = t0 + DT
    good = good_messages(t1)
    sent: dict[str, int] = {}
    for topic in INPUTS["arm_controller"] + ["/mm/reference/platform"]:
        faults = bad_messages(topic, good[topic], past_ns=t0, future_ns=t0 + FAR_FUTURE_NS)
        for msg in faults.values():
            p.pub[topic].publish(msg)
        sent[topic] = len(faults)
        p.executor.spin_once(timeout_sec=0.01)

    def all_counted() -> bool:
        return all(p.counter(n, f"rejected.{t}") >= before[n, t] + sent[t] for n, ts in INPUTS.items() for t in ts)

    p.spin_until(all_counted, "every fault counted as rejected")
    for (n, t), count in before.items():
        assert p.counter(n, f"rejected.{t}") == count + sent[t], (n, t)  # each fault exactly once
    for n, topics_of_node in INPUTS.items():
        assert p.counter(n, "rejected_future_stamp") == future_before[n] + len(topics_of_node), n
    tick(t1)  # every controller survived and computes the next good tick
    for topic in effort_topics:
        assert set(p.by_stamp(topic)) == {t0, t1}, topic  # nothing published for a rejected input
    for topic in CONTROL_OUTPUTS:
        for msg in p.received[topic]:
            assert all(math.isfinite(v) for v in numbers(msg)), (topic, msg)
    assert not {"nan", "inf", "-inf"} & {v.lower() for v in p.diagnostic_values_seen}
    assert all(proc.poll() is None for proc in procs.values())


def test_the_trajectory_generator_rejects_clock_from_the_past_and_far_future(control) -> None:  # noqa: ANN001
    peer, procs = control
    p = peer
    p.spin_until(lambda: p.pub["/clock"].get_subscription_count() >= 1
                 and p.node.count_publishers("/gen/platform") >= 1, "discovery")
    p.wait_matched((), ("/gen/platform",))
    t0 = 7 * SEC + SEC // 2  # within MAX_FUTURE_NS of the previous test's /clock
    p.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(t0)))
    p.spin_until(lambda: t0 in p.by_stamp("/gen/platform"), "references at t0")
    rejected = p.counter("trajectory_generator", "rejected./clock")
    future = p.counter("trajectory_generator", "rejected_future_stamp")
    for stamp in (t0 - SEC, t0, t0 + FAR_FUTURE_NS):  # past, repeated, far future
        p.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(stamp)))
    p.spin_until(lambda: p.counter("trajectory_generator", "rejected./clock") >= rejected + 3, "clock rejections")
    assert p.counter("trajectory_generator", "rejected_future_stamp") == future + 1
    t1 = t0 + DT
    p.pub["/clock"].publish(Clock(clock=conv.ns_to_stamp(t1)))  # still tracking: the far-future clock was ignored
    p.spin_until(lambda: t1 in p.by_stamp("/gen/platform"), "references after the faults")
    assert t0 + FAR_FUTURE_NS not in p.by_stamp("/gen/platform")
    for topic in ("/gen/platform", "/gen/arm"):
        for msg in p.received[topic]:
            assert all(math.isfinite(v) for v in numbers(msg)), topic
    assert procs["trajectory_generator"].poll() is None


# ------------------------------------------------------------------------------------- bridge


def test_every_malformed_effort_command_is_rejected_counted_and_survived_by_the_bridge(ros_domain: int) -> None:
    domain = ros_domain
    proc = start_nodes({"bridge": ["plant:=model", "hardware:=ideal", "mode:=lockstep", "lockstep_timeout_s:=0.05",
                                   "duration_s:=60.0", "diagnostics_period_ticks:=1"]}, domain, params=())["bridge"]
    wheel, arm = topics.WHEEL_EFFORT.name, topics.ARM_EFFORT.name
    peer = Peer("faults_peer", domain, {wheel: JointState, arm: JointState},
                {"/joint_states": JointState, "/odom": Odometry, "/ground_truth/odom": Odometry,
                 "/ground_truth/joint_states": JointState})
    p = peer
    try:
        p.spin_until(lambda: len(p.received["/joint_states"]) >= 5 and "bridge" in p.diagnostics, "bridge ticking")
        names = {wheel: list(topics.WHEEL_JOINTS), arm: list(topics.ARM_JOINTS)}
        before = {t: p.counter("bridge", f"rejected.{t}") for t in names}
        reasons_before = {r: p.counter("bridge", f"rejected.{r}") for r in ("names", "length", "non_finite", "stamp")}
        t_k = conv.stamp_to_ns(p.received["/joint_states"][-1].header.stamp)
        sent = {}
        for topic, joint_names in names.items():
            good = JointState(name=joint_names, effort=[0.0] * len(joint_names))
            good.header.stamp = conv.ns_to_stamp(t_k)
            faults = {
                "nan": JointState(name=joint_names, effort=[math.nan, *([0.0] * (len(joint_names) - 1))]),
                "inf": JointState(name=joint_names, effort=[*([0.0] * (len(joint_names) - 1)), math.inf]),
                "wrong length": JointState(name=joint_names, effort=[0.0] * (len(joint_names) + 1)),
                "unknown joint": JointState(name=[*joint_names[:-1], "gripper"], effort=[0.0] * len(joint_names)),
                "past stamp": _restamp(good, t_k - 3 * DT),
                "far-future stamp": _restamp(good, t_k + FAR_FUTURE_NS),
            }
            for msg in faults.values():
                if msg is not faults["past stamp"] and msg is not faults["far-future stamp"]:
                    msg.header.stamp = conv.ns_to_stamp(t_k)
                p.pub[topic].publish(msg)
            sent[topic] = len(faults)
        p.spin_until(lambda: all(p.counter("bridge", f"rejected.{t}") >= before[t] + sent[t] for t in names),
                     "every fault counted")
        for topic in names:
            assert p.counter("bridge", f"rejected.{topic}") == before[topic] + sent[topic], topic
        # per reason, over both topics: 1 NaN + 1 inf, 1 wrong length, 1 unknown name, 2 stamps per topic
        expected = {"non_finite": 4, "length": 2, "names": 2, "stamp": 4}
        for reason, n in expected.items():
            assert p.counter("bridge", f"rejected.{reason}") == reasons_before[reason] + n, reason
        ticks = len(p.received["/joint_states"])
        p.spin_until(lambda: len(p.received["/joint_states"]) > ticks + 3, "ticks after the faults")
        assert proc.poll() is None, proc.communicate()[0]
        for topic in ("/joint_states", "/odom", "/ground_truth/odom", "/ground_truth/joint_states"):
            for msg in p.received[topic]:
                assert all(math.isfinite(v) for v in numbers(msg)), topic
        # no command was ever accepted: the applied torques stayed zero
        assert all(not any(m.effort) for m in p.received["/ground_truth/joint_states"])
    finally:
        p.close()
        output = stop_nodes({"bridge": proc})["bridge"]
    assert proc.returncode == 0, output
    assert "Traceback" not in output, output
    for topic in (wheel, arm):  # logged per topic: the wheels' faults do not hide the arm's
        assert f"rejected command on {topic}: " in output, output
