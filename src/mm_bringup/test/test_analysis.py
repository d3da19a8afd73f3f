"""Bag analysis reproduces known errors from a synthetic bag, and refuses bags it cannot use."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from mm_bringup.analysis.tracking import (METRIC_KEYS, AnalysisError, compute_metrics, format_table, load_run,
                                          tracking_errors, uncovered, write_report)
from mm_bringup.bag import BagWriter
from mm_description import topics as T

TS = get_typestore(Stores.ROS2_JAZZY)
M = TS.types
RATE = 100.0
N = 400


def _header(k: int, frame: str = "odom"):  # noqa: ANN202
    ns = int(round(k / RATE * 1e9))
    return M["std_msgs/msg/Header"](stamp=M["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                    frame_id=frame)


def _vec(x: float = 0.0, y: float = 0.0, z: float = 0.0):  # noqa: ANN202
    return M["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _quat(yaw: float):  # noqa: ANN202
    return M["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _odom(k: int, x: float, y: float, phi: float):  # noqa: ANN202
    pose = M["geometry_msgs/msg/Pose"](position=M["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=_quat(phi))
    twist = M["geometry_msgs/msg/Twist"](linear=_vec(0.1), angular=_vec())
    return M["nav_msgs/msg/Odometry"](
        header=_header(k), child_frame_id="base_link",
        pose=M["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=M["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def _joints(k: int, q_r: np.ndarray):  # noqa: ANN202
    return M["sensor_msgs/msg/JointState"](header=_header(k, ""), name=list(T.WHEEL_JOINTS + T.ARM_JOINTS),
                                           position=np.array([0.0, 0.0, *q_r]), velocity=np.zeros(5),
                                           effort=np.zeros(5))


def _platform_ref(k: int, x: float, y: float, phi: float):  # noqa: ANN202
    tf = M["geometry_msgs/msg/Transform"](translation=_vec(x, y, 0.0), rotation=_quat(phi))
    tw = M["geometry_msgs/msg/Twist"](linear=_vec(0.1), angular=_vec())
    point = M["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
        transforms=[tf], velocities=[tw], accelerations=[tw],
        time_from_start=M["builtin_interfaces/msg/Duration"](sec=0, nanosec=0))
    return M["trajectory_msgs/msg/MultiDOFJointTrajectory"](header=_header(k), joint_names=[T.PLATFORM_JOINT],
                                                            points=[point])


def _arm_ref(k: int, q: np.ndarray):  # noqa: ANN202
    point = M["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=q, velocities=np.zeros(3), accelerations=np.zeros(3), effort=np.zeros(0),
        time_from_start=M["builtin_interfaces/msg/Duration"](sec=0, nanosec=0))
    return M["trajectory_msgs/msg/JointTrajectory"](header=_header(k), joint_names=list(T.ARM_JOINTS), points=[point])


def _write(bag: BagWriter, topic: T.Topic, msg: object, k: int) -> None:
    bag.write(topic.name, topic.type, TS.serialize_cdr(msg, topic.type), int(k / RATE * 1e9))


@pytest.fixture(scope="module")
def synthetic_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 s at 100 Hz: x lags by 1 cm, phi leads by 0.02 rad, q2 oscillates by 0.5 deg amplitude."""
    path = tmp_path_factory.mktemp("analysis") / "bag"
    with BagWriter(path) as bag:
        for k in range(N):
            t = k / RATE
            x_r, y_r, phi_r = 0.1 * t, 0.02 * t, 0.1
            q_des = np.array([0.5, 0.8, 0.6])
            q = q_des - np.array([0.0, math.radians(0.5) * math.sin(2 * math.pi * t), 0.0])
            _write(bag, T.GROUND_TRUTH_ODOM, _odom(k, x_r - 0.01, y_r, phi_r - 0.02), k)
            _write(bag, T.ODOM, _odom(k, x_r - 0.02, y_r, phi_r), k)
            _write(bag, T.JOINT_STATES, _joints(k, q), k)
            _write(bag, T.GROUND_TRUTH_JOINT_STATES, _joints(k, q), k)
            _write(bag, T.REFERENCE_PLATFORM, _platform_ref(k, x_r, y_r, phi_r), k)
            if k != 7:  # one reference lost: that tick cannot be analysed
                _write(bag, T.REFERENCE_ARM, _arm_ref(k, q_des), k)
    return path


def test_rmse_reproduces_the_known_errors(synthetic_bag: Path) -> None:
    run = load_run(synthetic_bag)
    assert len(run.t) == N - 1
    m = compute_metrics(run, info={"controller": "decentralized"})
    assert m["rmse_true"]["x_m"] == pytest.approx(0.01, rel=1e-9)
    assert m["rmse_measured"]["x_m"] == pytest.approx(0.02, rel=1e-9)
    assert m["rmse_true"]["y_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["rmse_true"]["phi_rad"] == pytest.approx(0.02, rel=1e-6)
    assert m["rmse_measured"]["phi_rad"] == pytest.approx(0.0, abs=1e-9)
    # a whole number of periods of a 0.5 deg sine in the window: RMS = 0.5 / sqrt(2)
    assert m["rmse_true"]["q2_deg"] == pytest.approx(0.5 / math.sqrt(2), rel=2e-2)
    assert m["rmse_true"]["q1_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["max_abs_true"]["q2_deg"] == pytest.approx(0.5, rel=1e-3)
    assert m["window"]["arm_s"][0] == pytest.approx((N - 1) / RATE / 2, abs=0.02)
    assert m["messages"][T.REFERENCE_ARM.name] == N - 1


def test_heading_error_is_wrapped() -> None:
    from mm_bringup.analysis.tracking import wrap_angle

    assert wrap_angle(np.array([2 * math.pi - 0.1]))[0] == pytest.approx(-0.1)


def test_errors_have_the_papers_sign_convention(synthetic_bag: Path) -> None:
    e = tracking_errors(load_run(synthetic_bag), true=True)
    assert np.all(e[:, 0] > 0)  # x_r - x with the robot behind


def test_table_lists_every_metric() -> None:
    text = format_table({"a": {"x_m": 1.0}})
    assert "q3_deg" in text and "1.0000" in text


def test_a_short_runs_report_marks_the_joint_rows_whose_paper_window_it_misses(synthetic_bag: Path,
                                                                                 tmp_path: Path) -> None:
    metrics = compute_metrics(load_run(synthetic_bag), info={"controller": "decentralized"})
    write_report(metrics, tmp_path / "report.md")
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    rmse = text.split("```")[1]  # the RMSE table beside the paper's
    rows = {line.split()[0]: line for line in rmse.splitlines() if line.split()[:1] and line.split()[0] in METRIC_KEYS}
    assert all("window not covered" in rows[q] for q in ("q1_deg", "q2_deg", "q3_deg"))
    assert not any("window not covered" in rows[p] for p in ("x_m", "y_m", "phi_rad"))
    assert "q1_deg, q2_deg, q3_deg: window not covered, no comparison with the paper (the paper's value is over " \
           "20–40 s of its run; this run lasts 4.0 s)." in text
    assert uncovered(39.998) == {} and set(uncovered(30.0)) == {"q1_deg", "q2_deg", "q3_deg"}


def test_a_bag_without_ground_truth_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with BagWriter(path) as bag:
        _write(bag, T.ODOM, _odom(0, 0.0, 0.0, 0.0), 0)
    with pytest.raises(AnalysisError, match="ground_truth"):
        load_run(path)


# ---------------------------------------------------------------- fast decoding vs general decoder


def _reference_run_arrays(bag_dir: Path) -> dict[str, np.ndarray]:
    """The per-tick arrays, decoded message by message with rosbags.

    Every topic keyed by header stamp, the later message winning; rows on the sorted stamps that
    every required topic has; NaN rows where an optional topic has no message.
    """
    from mm_bringup.bag import read_messages

    def yaw(o) -> float:  # noqa: ANN001
        return math.atan2(2.0 * (o.w * o.z + o.x * o.y), 1.0 - 2.0 * (o.y * o.y + o.z * o.z))

    def odom(m) -> list[float]:  # noqa: ANN001
        p, tw = m.pose.pose.position, m.twist.twist
        return [p.x, p.y, yaw(m.pose.pose.orientation), tw.linear.x, tw.angular.z]

    def joints(m) -> list[float]:  # noqa: ANN001
        index = {n: i for i, n in enumerate(m.name)}
        out = []
        for n in T.WHEEL_JOINTS + T.ARM_JOINTS:
            i = index[n]
            out += [float(a[i]) if len(a) > i else math.nan for a in (m.position, m.velocity, m.effort)]
        return out

    def multidof(m) -> list[float]:  # noqa: ANN001
        pt = m.points[0]
        tr, ve, ac = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
        return [tr.translation.x, tr.translation.y, yaw(tr.rotation), ve.linear.x, ve.angular.z, ac.linear.x,
                ac.angular.z]

    def arm(m) -> list[float]:  # noqa: ANN001
        pt = m.points[0]
        return [*pt.positions, *pt.velocities, *pt.accelerations]

    decoders = {
        T.GROUND_TRUTH_ODOM.name: ("gt_odom", odom, 5), T.ODOM.name: ("odom", odom, 5),
        T.GROUND_TRUTH_JOINT_STATES.name: ("gt_joints", joints, 15), T.JOINT_STATES.name: ("joints", joints, 15),
        T.REFERENCE_PLATFORM.name: ("ref_platform", multidof, 7), T.REFERENCE_ARM.name: ("ref_arm", arm, 9),
        T.PLATFORM_DESIRED_VELOCITY.name: ("V_des", multidof, 7),
        T.REFERENCE_END_EFFECTOR.name: ("ee_des", lambda m: [m.point.x, m.point.y, m.point.z], 3),
        T.WHEEL_EFFORT.name: ("wheel_effort", lambda m: [float(v) for v in m.effort], 2),
        T.ARM_EFFORT.name: ("arm_effort", lambda m: [float(v) for v in m.effort], 3),
    }
    series: dict[str, dict[int, list[float]]] = {topic: {} for topic in decoders}
    for topic, type_name, _, data in read_messages(bag_dir, topics=list(decoders)):
        msg = TS.deserialize_cdr(data, type_name)
        series[topic][msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = decoders[topic][1](msg)
    required = (T.GROUND_TRUTH_ODOM.name, T.ODOM.name, T.JOINT_STATES.name, T.REFERENCE_PLATFORM.name,
                T.REFERENCE_ARM.name)
    stamps = sorted(set.intersection(*(set(series[n]) for n in required)))
    out = {"t": np.array(stamps, dtype=float) * 1e-9}
    for topic, (field, _, width) in decoders.items():
        out[field] = np.array([series[topic].get(s, [math.nan] * width) for s in stamps], dtype=float)
    return out


def _effort_state(k: int, names: tuple[str, ...]):  # noqa: ANN202
    return M["sensor_msgs/msg/JointState"](header=_header(k, ""), name=list(names), position=np.zeros(0),
                                           velocity=np.zeros(0), effort=np.linspace(-1.0, 1.0, len(names)) * k)


def _point_stamped(k: int):  # noqa: ANN202
    return M["geometry_msgs/msg/PointStamped"](header=_header(k), point=M["geometry_msgs/msg/Point"](
        x=0.01 * k, y=0.5, z=0.4 + 1e-4 * k))


def _varied_joints(k: int, q_r: np.ndarray):  # noqa: ANN202
    """A JointState as the bridge publishes it, with velocities and efforts that change each tick."""
    msg = _joints(k, q_r)
    msg.velocity = np.linspace(-0.5, 0.5, 5) * math.sin(k)
    msg.effort = np.linspace(0.1, 0.9, 5) * k
    return msg


@pytest.fixture(scope="module")
def graph_like_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every topic the analysis reads, with the graph's layouts, and a few messages that differ.

    Odd messages: a JointState with the joints in another order plus a caster joint; one without
    efforts; a big-endian Odometry; an Odometry with another child frame; a JointTrajectory point
    with efforts; an arm reference sent twice for one stamp (the second counts); a lost platform
    reference; an extra end-effector message at a stamp no other topic has.
    """
    path = tmp_path_factory.mktemp("graph_like") / "bag"
    n = 120
    with BagWriter(path, chunk_size=4096) as bag:
        for k in range(n):
            t = k / RATE
            phi = 0.3 * math.sin(t)
            q_des = np.array([0.5, 0.8, 0.6]) + 0.01 * k
            q = q_des - 0.001 * np.array([1.0, -2.0, 3.0]) * math.cos(k)
            gt = _odom(k, 0.1 * t - 0.01, 0.02 * t, phi)
            gt.twist.twist.linear.x, gt.twist.twist.angular.z = 0.1 + 0.01 * math.sin(k), 0.2 * math.cos(k)
            if k == 11:
                gt.child_frame_id = "base_footprint"
            little = k != 23
            bag.write(T.GROUND_TRUTH_ODOM.name, T.GROUND_TRUTH_ODOM.type,
                      TS.serialize_cdr(gt, T.GROUND_TRUTH_ODOM.type, little_endian=little), int(t * 1e9))
            _write(bag, T.ODOM, _odom(k, 0.1 * t - 0.02, 0.02 * t, phi + 0.01), k)
            joints = _varied_joints(k, q)
            if k == 31:
                order = [4, 0, 3, 1, 2]
                joints = M["sensor_msgs/msg/JointState"](
                    header=joints.header, name=[joints.name[i] for i in order] + ["caster"],
                    position=np.append(joints.position[order], 9.0), velocity=np.append(joints.velocity[order], 9.0),
                    effort=np.append(joints.effort[order], 9.0))
            if k == 32:
                joints.effort = np.zeros(0)
            _write(bag, T.JOINT_STATES, joints, k)
            _write(bag, T.GROUND_TRUTH_JOINT_STATES, _varied_joints(k, q + 1e-4), k)
            if k != 50:
                _write(bag, T.REFERENCE_PLATFORM, _platform_ref(k, 0.1 * t, 0.02 * t, phi), k)
            arm_ref = _arm_ref(k, q_des)
            arm_ref.points[0].velocities = np.array([0.01, -0.02, 0.03]) * k
            if k == 60:
                arm_ref.points[0].effort = np.ones(3)
            _write(bag, T.REFERENCE_ARM, arm_ref, k)
            if k == 70:
                arm_ref.points[0].positions = q_des + 0.5  # the same stamp again: this one counts
                _write(bag, T.REFERENCE_ARM, arm_ref, k)
            v_des = _platform_ref(k, 0.0, 0.0, 0.0)
            v_des.points[0].velocities[0].linear.x, v_des.points[0].velocities[0].angular.z = 0.1, 0.05 * math.sin(k)
            _write(bag, T.PLATFORM_DESIRED_VELOCITY, v_des, k)
            _write(bag, T.REFERENCE_END_EFFECTOR, _point_stamped(k), k)
            _write(bag, T.WHEEL_EFFORT, _effort_state(k, T.WHEEL_JOINTS), k)
            _write(bag, T.ARM_EFFORT, _effort_state(k, T.ARM_JOINTS), k)
        _write(bag, T.REFERENCE_END_EFFECTOR, _point_stamped(n + 5), n + 5)
    return path


def _assert_run_equals(run, arrays: dict[str, np.ndarray]) -> None:  # noqa: ANN001
    for name, want in arrays.items():
        got = getattr(run, name)
        assert got.shape == want.shape, name
        assert np.array_equal(got, want, equal_nan=True), name


def test_fast_decoding_equals_rosbags_message_by_message(graph_like_bag: Path) -> None:
    reference = _reference_run_arrays(graph_like_bag)
    assert len(reference["t"]) == 119  # the lost platform reference
    assert np.isnan(reference["joints"][32, 2::3]).all() and not np.isnan(reference["joints"][31]).any()
    _assert_run_equals(load_run(graph_like_bag), reference)
    _assert_run_equals(load_run(graph_like_bag, vectorized=False), reference)


def test_the_later_of_two_messages_with_one_stamp_counts(graph_like_bag: Path) -> None:
    run = load_run(graph_like_bag)
    k = int(np.flatnonzero(np.isclose(run.t, 70 / RATE))[0])
    assert run.ref_arm[k, :3] == pytest.approx(np.array([0.5, 0.8, 0.6]) + 0.7 + 0.5)


def test_a_message_without_a_wanted_joint_is_reported_with_its_topic_and_stamp(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with BagWriter(path) as bag:
        _write(bag, T.GROUND_TRUTH_ODOM, _odom(0, 0.0, 0.0, 0.0), 0)
        broken = _joints(3, np.zeros(3))
        broken.name = ["a", "b", "c", "d", "e"]
        _write(bag, T.JOINT_STATES, broken, 3)
    for vectorized in (True, False):
        with pytest.raises(AnalysisError, match=r"malformed /joint_states message at stamp 30000000 ns"):
            load_run(path, vectorized=vectorized)


def test_lyapunov_series_equals_the_per_tick_products_bit_for_bit(graph_like_bag: Path) -> None:
    """V1, V2, V3 (eq. 38-39) from the stacked products equal the products of one tick at a time."""
    import pinocchio as pin

    from mm_bringup.analysis.tracking import lyapunov_series
    from mm_description import kinematics as kin
    from mm_description.dynamics import Model
    from mm_description.params import PAPER

    run = load_run(graph_like_bag)
    K = np.diag([17.5, 25.0, 15.2])
    got = lyapunov_series(run, K=K)
    model = Model(PAPER)
    q = run.q(true=True)
    z = run.gt_odom[:, 3:5] - run.V_des[:, 3:5]
    r = run.ref_arm[:, 3:6] - run.q_r_dot(true=True) + (run.ref_arm[:, :3] - q[:, 3:]) @ K.T
    assert np.isfinite(got["V3"]).sum() == len(run.t) > 100
    for k in range(len(run.t)):
        P, _ = model.projection(q[k], np.zeros(6))
        M6 = P.T @ (pin.crba(model.pin_model, model.pin_data, model.pin_q(q[k])) @ P)
        S = kin.S(q[k, 2], PAPER.d)
        x = np.concatenate([S @ z[k], -r[k]])
        assert got["V1"][k] == 0.5 * z[k] @ (S.T @ M6[:3, :3] @ S) @ z[k]
        assert got["V2"][k] == 0.5 * r[k] @ M6[3:, 3:] @ r[k]
        assert got["V3"][k] == 0.5 * x @ M6 @ x
    # the same M as the model's own (up to rounding: Model.terms may take another path to it)
    np.testing.assert_allclose(M6, model.terms(q[-1], np.zeros(6)).M, rtol=1e-12, atol=1e-12)


def test_lyapunov_series_uses_the_arm_K_in_force_at_each_tick_after_a_live_change(graph_like_bag: Path) -> None:
    """A live change of the arm controller's K (reported on /diagnostics) enters r = e_dot + K e (eq. 22) from the
    first tick computed with it; the platform controller's K, or another arm gain, does not."""
    from dataclasses import replace

    from mm_bringup.analysis.tracking import lyapunov_series

    run = load_run(graph_like_bag)
    K0, K1 = np.diag([17.5, 25.0, 15.2]), np.diag([5.0, 6.0, 7.0])
    k = len(run.t) // 2
    change = {"t_s": float(run.t[k]), "node": "arm_controller", "name": "K", "old": [17.5, 25.0, 15.2],
              "new": [5.0, 6.0, 7.0]}
    others = [{**change, "node": "platform_controller"}, {**change, "name": "K_dr", "new": [1.0, 1.0, 1.0]}]
    got = lyapunov_series(replace(run, gain_changes=[*others, change]), K=K0)["V2"]
    before, after = lyapunov_series(run, K=K0)["V2"], lyapunov_series(run, K=K1)["V2"]
    assert np.array_equal(got[:k], before[:k]) and np.array_equal(got[k:], after[k:])
    assert not np.array_equal(before[k:], after[k:])
