"""mm_bringup.analysis.columns reads stacked CDR messages exactly as rosbags' general decoder reads each one.

Messages are serialized with rosbags, whose bytes equal the recorder's (Fast CDR, received raw)
for every per-tick topic of this graph: a 40 s bag re-serialized by rosbags is byte-identical.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from mm_bringup.analysis.columns import (
    CdrLayoutError,
    MessageColumns,
    Stack,
    group_by_layout,
    layout_of,
    match,
    payload_rows,
)
from mm_description import topics as T
from mm_description.errors import MmError

TS = get_typestore(Stores.ROS2_JAZZY)
M = TS.types


def _time(k: int) -> Any:
    ns = 1_000_000_000 + 2_000_000 * k
    return M["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(k: int, frame: str = "odom") -> Any:
    return M["std_msgs/msg/Header"](stamp=_time(k), frame_id=frame)


def _vec(x: float, y: float, z: float) -> Any:
    return M["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def odometry(k: int, *, child: str = "base_link") -> Any:
    yaw = 0.01 * k
    pose = M["geometry_msgs/msg/Pose"](
        position=M["geometry_msgs/msg/Point"](x=0.1 * k, y=-0.2 * k, z=0.0),
        orientation=M["geometry_msgs/msg/Quaternion"](x=1e-3, y=-2e-3, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
    twist = M["geometry_msgs/msg/Twist"](linear=_vec(0.3 + k, 0.0, 0.0), angular=_vec(0.0, 0.0, -0.1 * k))
    return M["nav_msgs/msg/Odometry"](
        header=_header(k), child_frame_id=child,
        pose=M["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.arange(36.0) * k),
        twist=M["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=-np.arange(36.0)))


def joint_state(k: int, *, names: tuple[str, ...] = T.WHEEL_JOINTS + T.ARM_JOINTS, effort: bool = True) -> Any:
    n = len(names)
    return M["sensor_msgs/msg/JointState"](
        header=_header(k, ""), name=list(names), position=np.linspace(0.0, 1.0, n) + k,
        velocity=np.linspace(-1.0, 0.0, n) * k, effort=np.full(n, 0.5 * k) if effort else np.zeros(0))


def multidof(k: int) -> Any:
    yaw = 0.02 * k
    tf = M["geometry_msgs/msg/Transform"](
        translation=_vec(0.01 * k, 0.02 * k, 0.0),
        rotation=M["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
    twist = M["geometry_msgs/msg/Twist"](linear=_vec(0.1 * k, 0.0, 0.0), angular=_vec(0.0, 0.0, 0.3))
    accel = M["geometry_msgs/msg/Twist"](linear=_vec(-0.5, 0.0, 0.0), angular=_vec(0.0, 0.0, 0.01 * k))
    point = M["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
        transforms=[tf], velocities=[twist], accelerations=[accel],
        time_from_start=M["builtin_interfaces/msg/Duration"](sec=0, nanosec=0))
    return M["trajectory_msgs/msg/MultiDOFJointTrajectory"](header=_header(k), joint_names=[T.PLATFORM_JOINT],
                                                            points=[point])


def joint_trajectory(k: int, *, effort: int = 0) -> Any:
    point = M["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.array([0.5, 0.8, 0.6]) + k, velocities=np.array([0.1, 0.2, 0.3]) * k,
        accelerations=np.array([-1.0, 0.0, 1.0]) * k, effort=np.ones(effort),
        time_from_start=M["builtin_interfaces/msg/Duration"](sec=k, nanosec=7))
    return M["trajectory_msgs/msg/JointTrajectory"](header=_header(k), joint_names=list(T.ARM_JOINTS), points=[point])


def point_stamped(k: int) -> Any:
    return M["geometry_msgs/msg/PointStamped"](header=_header(k), point=M["geometry_msgs/msg/Point"](
        x=1.0 + k, y=2.0 - k, z=0.25 * k))


BUILDERS = {
    "nav_msgs/msg/Odometry": odometry,
    "sensor_msgs/msg/JointState": joint_state,
    "trajectory_msgs/msg/MultiDOFJointTrajectory": multidof,
    "trajectory_msgs/msg/JointTrajectory": joint_trajectory,
    "geometry_msgs/msg/PointStamped": point_stamped,
}


def _pack(payloads: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(buffer, offsets, sizes) of `payloads` laid end to end, as a TopicMessages holds them."""
    sizes = np.array([len(p) for p in payloads], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    return np.frombuffer(b"".join(payloads), dtype=np.uint8), offsets, sizes


def _assert_same_columns(stack: Stack, messages: list[Any]) -> None:
    """Every field and string of the layout, read from the stack, equals rosbags' decoded values."""
    reference = MessageColumns(messages)
    assert stack.layout.fields and len(stack) == len(messages)
    for path, field in stack.layout.fields.items():
        got, want = stack.numbers(path), reference.numbers(path) if field.count != 1 else None
        if want is None:
            want = reference.number(path)[:, None]
        assert got.shape == want.reshape(len(messages), -1).shape, path
        assert np.array_equal(got, want.reshape(got.shape)), path
    for path in stack.layout.strings:
        assert stack.strings(path) == reference.strings(path), path


@pytest.mark.parametrize("type_name", sorted(BUILDERS))
@pytest.mark.parametrize("little_endian", [True, False])
def test_stacked_fields_equal_the_general_decoder(type_name: str, little_endian: bool) -> None:
    messages = [BUILDERS[type_name](k) for k in range(7)]
    payloads = [bytes(TS.serialize_cdr(m, type_name, little_endian=little_endian)) for m in messages]
    decoded = [TS.deserialize_cdr(p, type_name) for p in payloads]
    buffer, offsets, sizes = _pack(payloads)
    layout = layout_of(payloads[0], type_name, TS)
    assert layout.size == len(payloads[0])
    rows = payload_rows(buffer, offsets, layout.size)
    assert match(layout, rows).all()
    _assert_same_columns(Stack(layout, rows), decoded)


def test_the_odometry_layout_names_every_field_at_its_cdr_offset() -> None:
    data = bytes(TS.serialize_cdr(odometry(3), "nav_msgs/msg/Odometry"))
    layout = layout_of(data, "nav_msgs/msg/Odometry", TS)
    # Offsets count from the payload's start, alignment from the end of the 4-byte header: stamp at 4
    # (sec) and 8 (nanosec); frame_id "odom": length 5 at 12, bytes 16..20; child_frame_id
    # "base_link": length 10 at 24 (4-aligned), bytes 28..37; position.x at 44 (8-aligned: 40 past the header).
    assert layout.fields["header.stamp.sec"].offset == 4
    assert layout.fields["header.stamp.nanosec"].offset == 8
    assert layout.strings == {"header.frame_id": ("odom",), "child_frame_id": ("base_link",)}
    assert layout.fields["pose.pose.position.x"].offset == 44
    assert layout.fields["pose.covariance"].count == 36
    assert list(layout.key_offsets[:4]) == [0, 1, 2, 3]


def test_a_message_of_another_layout_does_not_match() -> None:
    base = joint_state(1)
    variants = {
        "another joint name, same length": joint_state(2, names=("wheel_R", "wheel_L", "q1", "q2", "qX")),
        "an extra joint": joint_state(2, names=(*T.WHEEL_JOINTS, *T.ARM_JOINTS, "caster")),
        "no efforts": joint_state(2, effort=False),
        "another frame id": M["sensor_msgs/msg/JointState"](
            header=_header(2, "odom"), name=base.name, position=base.position, velocity=base.velocity,
            effort=base.effort),
    }
    template = bytes(TS.serialize_cdr(base, "sensor_msgs/msg/JointState"))
    layout = layout_of(template, "sensor_msgs/msg/JointState", TS)
    same = bytes(TS.serialize_cdr(joint_state(9), "sensor_msgs/msg/JointState"))
    for what, msg in variants.items():
        data = bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
        rows = np.frombuffer(data, dtype=np.uint8)[None, :]
        assert len(data) != layout.size or not match(layout, rows)[0], what
    assert match(layout, np.frombuffer(same, dtype=np.uint8)[None, :])[0]
    big_endian = bytes(TS.serialize_cdr(base, "sensor_msgs/msg/JointState", little_endian=False))
    assert len(big_endian) == layout.size and not match(layout, np.frombuffer(big_endian, dtype=np.uint8)[None, :])[0]


def test_group_by_layout_splits_a_topic_and_sends_unreadable_messages_to_the_general_decoder() -> None:
    type_name = "trajectory_msgs/msg/JointTrajectory"
    messages = [joint_trajectory(k, effort=3 if k in (4, 5) else 0) for k in range(10)]
    payloads = [bytes(TS.serialize_cdr(m, type_name)) for m in messages]
    payloads[7] = payloads[7][:-9]  # truncated: not readable with any layout
    buffer, offsets, sizes = _pack(payloads)
    groups = group_by_layout(buffer, offsets, sizes, type_name, TS)
    indices = [list(map(int, idx)) for _, idx in groups]
    assert indices == [[0, 1, 2, 3, 6, 8, 9], [4, 5], [7]]
    assert groups[-1][0] is None
    for layout, idx in groups[:-1]:
        assert layout is not None
        stack = Stack(layout, payload_rows(buffer, offsets[idx], layout.size))
        _assert_same_columns(stack, [TS.deserialize_cdr(payloads[i], type_name) for i in idx])
    assert sorted(i for group in indices for i in group) == list(range(10))


def test_group_by_layout_stops_at_max_layouts() -> None:
    type_name = "sensor_msgs/msg/JointState"
    payloads = [bytes(TS.serialize_cdr(joint_state(k, names=("j",) * (k + 1)), type_name)) for k in range(5)]
    groups = group_by_layout(*_pack(payloads), type_name, TS, max_layouts=2)
    assert [g[0] is None for g in groups] == [False, False, True]
    assert [list(map(int, g[1])) for g in groups] == [[0], [1], [2, 3, 4]]


def test_layout_of_refuses_payloads_that_do_not_fit_their_type() -> None:
    data = bytes(TS.serialize_cdr(point_stamped(1), "geometry_msgs/msg/PointStamped"))
    with pytest.raises(CdrLayoutError, match="ends inside"):
        layout_of(data[:-8], "geometry_msgs/msg/PointStamped", TS)
    with pytest.raises(CdrLayoutError, match="fields end at byte"):
        layout_of(data + bytes(8), "geometry_msgs/msg/PointStamped", TS)
    with pytest.raises(CdrLayoutError, match="encapsulation"):
        layout_of(b"\x00\x07\x00\x00" + data[4:], "geometry_msgs/msg/PointStamped", TS)
    assert issubclass(CdrLayoutError, MmError) and issubclass(CdrLayoutError, ValueError)


def test_payload_rows_is_a_view_for_consecutive_payloads_and_a_copy_otherwise() -> None:
    buffer = np.arange(40, dtype=np.uint8)
    rows = payload_rows(buffer, np.array([8, 16, 24]), 8)
    assert rows.base is not None and rows.tolist() == [list(range(8, 16)), list(range(16, 24)), list(range(24, 32))]
    assert payload_rows(buffer, np.array([30, 2]), 4).tolist() == [[30, 31, 32, 33], [2, 3, 4, 5]]


def test_a_missing_field_is_a_key_error_for_stacks_and_an_index_error_for_messages() -> None:
    type_name = "trajectory_msgs/msg/MultiDOFJointTrajectory"
    empty = M[type_name](header=_header(0), joint_names=[], points=[])
    data = bytes(TS.serialize_cdr(empty, type_name))
    stack = Stack(layout_of(data, type_name, TS), np.frombuffer(data, dtype=np.uint8)[None, :])
    with pytest.raises(KeyError):
        stack.number("points[0].transforms[0].translation.x")
    with pytest.raises(IndexError):
        MessageColumns([TS.deserialize_cdr(data, type_name)]).number("points[0].transforms[0].translation.x")
