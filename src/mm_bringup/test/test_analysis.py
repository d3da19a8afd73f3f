"""Bag analysis reproduces known errors from a synthetic bag, and refuses bags it cannot use."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from mm_bringup.analysis import AnalysisError, compute_metrics, format_table, load_run, tracking_errors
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
    from mm_bringup.analysis import wrap_angle

    assert wrap_angle(np.array([2 * math.pi - 0.1]))[0] == pytest.approx(-0.1)


def test_errors_have_the_papers_sign_convention(synthetic_bag: Path) -> None:
    e = tracking_errors(load_run(synthetic_bag), true=True)
    assert np.all(e[:, 0] > 0)  # x_r - x with the robot behind


def test_table_lists_every_metric() -> None:
    text = format_table({"a": {"x_m": 1.0}})
    assert "q3_deg" in text and "1.0000" in text


def test_a_bag_without_ground_truth_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with BagWriter(path) as bag:
        _write(bag, T.ODOM, _odom(0, 0.0, 0.0, 0.0), 0)
    with pytest.raises(AnalysisError, match="ground_truth"):
        load_run(path)
