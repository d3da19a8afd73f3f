"""Messages <-> arrays for the mm_control nodes, with validation (layouts: mm_description.topics docstring).

Every ``*_from_msg`` function returns plain numbers/arrays or raises :class:`MessageError` (a
ValueError) saying what is wrong: a non-finite value, a wrong length, unknown/missing joint names,
a wrong frame, a wrong point count. The nodes count and log those and never let them reach the maths.
Stamps are integer nanoseconds of sim time (conversions: :mod:`mm_description.runtime.stamps`, re-exported
here).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import PointStamped, Quaternion, Transform, Twist
from mm_description.errors import MmError
from mm_description.runtime.stamps import ns_to_s, ns_to_stamp, set_stamp, stamp_to_ns  # noqa: F401 (re-exported)
from mm_description.topics import PLATFORM_JOINT
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, \
    MultiDOFJointTrajectoryPoint

from mm_control.reference import ArmReference, PlatformReference, Reference

Array = NDArray[np.float64]


class MessageError(MmError, ValueError):
    """A received message is malformed or carries a non-finite value."""


# ------------------------------------------------------------------------------------ helpers


def _finite(values: Sequence[float], what: str) -> Array:
    """`values` (a message's float sequence: array.array, list or tuple) as an array; MessageError if any is
    not finite. Plain-float checks: on the 2- to 5-element arrays of these messages a numpy reduction costs more."""
    _check_finite(values, what)
    return np.array(values, dtype=float)


def _check_finite(values: Iterable[float], what: str) -> None:
    """MessageError if any of `values` is not finite."""
    if not all(map(math.isfinite, values)):
        raise MessageError(f"{what} has a non-finite value: {[float(v) for v in values]}")


@functools.lru_cache(maxsize=64)
def _arm_index(names: tuple[str, ...], arm_joints: tuple[str, ...], wheel_joints: tuple[str, ...]) -> tuple[int, ...]:
    """The index in `names` (a /joint_states name list) of each of `arm_joints`; MessageError for a name not in
    `arm_joints` + `wheel_joints`, a repeated one or a missing arm joint. Cached: a publisher sends the same names
    at every tick (a refused list raises, and is not cached)."""
    known = set(arm_joints) | set(wheel_joints)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise MessageError(f"unknown joint names {unknown}")
    if len(set(names)) != len(names):
        raise MessageError(f"repeated joint names {list(names)}")
    missing = [n for n in arm_joints if n not in names]
    if missing:
        raise MessageError(f"missing joint names {missing}")
    return tuple(names.index(n) for n in arm_joints)


@functools.lru_cache(maxsize=64)
def _reference_index(names: tuple[str, ...], arm_joints: tuple[str, ...]) -> tuple[int, ...]:
    """The index in `names` (an arm reference's joint_names) of each of `arm_joints`; MessageError unless `names`
    is a permutation of them. Cached as :func:`_arm_index`."""
    if sorted(names) != sorted(arm_joints):
        raise MessageError(f"arm reference joint_names {list(names)}; expected {list(arm_joints)}")
    return tuple(names.index(n) for n in arm_joints)


def _finite_floats(values: tuple[float, ...], what: str) -> tuple[float, ...]:
    """`values` as floats; MessageError if any is not finite."""
    out = tuple(map(float, values))
    _check_finite(out, what)
    return out


def yaw_from_quaternion(q: Quaternion, what: str = "orientation") -> float:
    """Yaw [rad] of a quaternion (z-up; roll and pitch ignored), checking it is finite and not degenerate."""
    x, y, z, w = _finite_floats((q.x, q.y, q.z, q.w), what)
    norm2 = x * x + y * y + z * z + w * w
    if not 0.25 < norm2 < 4.0:
        raise MessageError(f"{what} is not a unit quaternion (norm^2 = {norm2:.3g})")
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """The unit quaternion of a rotation by `yaw` [rad] about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


# ------------------------------------------------------------------------------------ inputs


def odometry_from_msg(msg: Odometry, *, frame_id: str, child_frame_id: str) -> tuple[Array, Array]:
    """(q_v, V) from /odom: q_v = [x, y, phi] of C in `odom` [m, m, rad], V = [v, w] in `base_link`."""
    if msg.header.frame_id != frame_id or msg.child_frame_id != child_frame_id:
        raise MessageError(f"frames {msg.header.frame_id!r} -> {msg.child_frame_id!r}; expected "
                           f"{frame_id!r} -> {child_frame_id!r}")
    pose, twist = msg.pose.pose, msg.twist.twist
    p = pose.position
    x, y = _finite_floats((p.x, p.y), "pose position")
    phi = yaw_from_quaternion(pose.orientation, "pose orientation")
    V = _finite((twist.linear.x, twist.angular.z), "twist [linear.x, angular.z]")
    return np.array([x, y, phi]), V


def joint_state_from_msg(msg: JointState, *, arm_joints: Sequence[str], wheel_joints: Sequence[str]
                         ) -> tuple[Array, Array]:
    """(q_r, q_r_dot) [rad, rad/s] in `arm_joints` order from /joint_states.

    Every name must be one of `arm_joints` + `wheel_joints`, each once; every arm joint must be present;
    position and velocity must have one entry per name; every value (effort too, if given) finite.
    """
    names = tuple(msg.name)
    idx = _arm_index(names, tuple(arm_joints), tuple(wheel_joints))
    position, velocity, effort = msg.position, msg.velocity, msg.effort
    n = len(names)
    if len(position) != n or len(velocity) != n:
        raise MessageError(f"{n} names but {len(position)} positions and {len(velocity)} velocities")
    if len(effort) not in (0, n):
        raise MessageError(f"{n} names but {len(effort)} efforts")
    _check_finite(position, "position")
    _check_finite(velocity, "velocity")
    _check_finite(effort, "effort")
    return np.array([position[i] for i in idx]), np.array([velocity[i] for i in idx])


def _single_point(points: Sequence[object], what: str) -> object:
    if len(points) != 1:
        raise MessageError(f"{what} has {len(points)} points; expected 1")
    return points[0]


def _multidof_point(msg: MultiDOFJointTrajectory, what: str, frame_id: str) -> MultiDOFJointTrajectoryPoint:
    if msg.header.frame_id != frame_id:
        raise MessageError(f"{what} frame_id {msg.header.frame_id!r}; expected {frame_id!r}")
    if list(msg.joint_names) != [PLATFORM_JOINT]:
        raise MessageError(f"{what} joint_names {list(msg.joint_names)}; expected {[PLATFORM_JOINT]}")
    point = _single_point(msg.points, what)
    if not len(point.transforms) == len(point.velocities) == len(point.accelerations) == 1:  # type: ignore[attr-defined]
        for field in ("transforms", "velocities", "accelerations"):
            if len(getattr(point, field)) != 1:
                raise MessageError(f"{what} point has {len(getattr(point, field))} {field}; expected 1")
    return point  # type: ignore[return-value]


def platform_reference_from_msg(msg: MultiDOFJointTrajectory, *, frame_id: str) -> PlatformReference:
    """The platform reference (x_r, y_r, phi_r, v_r, w_r, v_r_dot, w_r_dot) from /mm/reference/platform, whose
    header.frame_id must be `frame_id` (``odom``: the frame of x_r, y_r, phi_r)."""
    point = _multidof_point(msg, "platform reference", frame_id)
    tr = point.transforms[0]
    translation, velocity, acceleration = tr.translation, point.velocities[0], point.accelerations[0]
    x, y = _finite_floats((translation.x, translation.y), "platform reference translation")
    phi = yaw_from_quaternion(tr.rotation, "platform reference rotation")
    v, w = _finite_floats((velocity.linear.x, velocity.angular.z), "platform reference velocity")
    v_dot, w_dot = _finite_floats((acceleration.linear.x, acceleration.angular.z), "platform reference acceleration")
    if not v > 0.0:
        raise MessageError(f"platform reference v_r = {v}; eq. 17 needs v_r > 0")
    return PlatformReference(x_r=x, y_r=y, phi_r=phi, v_r=v, w_r=w, v_r_dot=v_dot, w_r_dot=w_dot)


def arm_reference_from_msg(msg: JointTrajectory, *, arm_joints: Sequence[str]) -> ArmReference:
    """q_r_des, q_r_des_dot, q_r_des_ddot in `arm_joints` order from /mm/reference/arm."""
    names = tuple(msg.joint_names)
    idx = _reference_index(names, tuple(arm_joints))
    point = _single_point(msg.points, "arm reference")
    out = []
    for field, values in (("positions", point.positions), ("velocities", point.velocities),  # type: ignore[attr-defined]
                          ("accelerations", point.accelerations)):  # type: ignore[attr-defined]
        if len(values) != len(names):
            raise MessageError(f"arm reference has {len(values)} {field}; expected {len(names)}")
        _check_finite(values, f"arm reference {field}")
        out.append(np.array([values[i] for i in idx]))
    return ArmReference(q_r_des=out[0], q_r_des_dot=out[1], q_r_des_ddot=out[2])


def desired_velocity_from_msg(msg: MultiDOFJointTrajectory, *, frame_id: str) -> tuple[Array, Array]:
    """(V_des, V_des_dot) from /mm/platform/desired_velocity [m/s, rad/s] and [m/s^2, rad/s^2], whose
    header.frame_id must be `frame_id` (``base_link``: V_des is the platform's velocity in it)."""
    point = _multidof_point(msg, "desired velocity", frame_id)
    velocity, acceleration = point.velocities[0], point.accelerations[0]
    V_des = _finite((velocity.linear.x, velocity.angular.z), "V_des")
    V_des_dot = _finite((acceleration.linear.x, acceleration.angular.z), "V_des_dot")
    return V_des, V_des_dot


# ----------------------------------------------------------------------------------- outputs
#
# Each output has a constructor of its message with the fixed parts (frame, joint names, one point) and
# a ``fill_*`` that writes one tick's values into it: a node fills and publishes the same message at
# every tick (publish copies it), which costs a fraction of building the nested message anew.
# ``*_to_msg`` builds and fills a fresh one.


def _floats(values: Array | Sequence[float]) -> list[float]:
    """`values` as a list of Python floats, the same values (a float64 array's ``tolist``: no numpy scalar per
    element)."""
    if isinstance(values, np.ndarray) and values.dtype.char == "d":
        return values.tolist()
    return [float(v) for v in values]


def _set_stamp(msg: object, stamp_ns: int) -> None:
    set_stamp(msg.header.stamp, stamp_ns)  # type: ignore[attr-defined]


def _multidof_msg(frame_id: str) -> MultiDOFJointTrajectory:
    """A MultiDOFJointTrajectory of PLATFORM_JOINT in `frame_id` with one point (one transform, velocity,
    acceleration), all zero but the identity rotation."""
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = frame_id
    msg.joint_names = [PLATFORM_JOINT]
    tr = Transform()
    tr.rotation.w = 1.0
    msg.points = [MultiDOFJointTrajectoryPoint(transforms=[tr], velocities=[Twist()], accelerations=[Twist()],
                                               time_from_start=Duration())]
    return msg


def platform_reference_msg(*, frame_id: str) -> MultiDOFJointTrajectory:
    """The /mm/reference/platform message of :func:`fill_platform_reference`."""
    return _multidof_msg(frame_id)


def fill_platform_reference(msg: MultiDOFJointTrajectory, ref: PlatformReference,
                            stamp_ns: int) -> MultiDOFJointTrajectory:
    """/mm/reference/platform: transforms[0] = (x_r, y_r, 0, yaw phi_r) [m, rad]; velocities[0] = (v_r, w_r)
    [m/s, rad/s]; accelerations[0] = (v_r_dot, w_r_dot) [m/s^2, rad/s^2]."""
    _set_stamp(msg, stamp_ns)
    point = msg.points[0]
    tr = point.transforms[0]
    tr.translation.x, tr.translation.y = float(ref.x_r), float(ref.y_r)
    half = 0.5 * float(ref.phi_r)
    tr.rotation.z, tr.rotation.w = math.sin(half), math.cos(half)
    velocity, acceleration = point.velocities[0], point.accelerations[0]
    velocity.linear.x, velocity.angular.z = float(ref.v_r), float(ref.w_r)
    acceleration.linear.x, acceleration.angular.z = float(ref.v_r_dot), float(ref.w_r_dot)
    return msg


def platform_reference_to_msg(ref: PlatformReference, stamp_ns: int, *, frame_id: str) -> MultiDOFJointTrajectory:
    """A new /mm/reference/platform message (:func:`fill_platform_reference`) in `frame_id`."""
    return fill_platform_reference(platform_reference_msg(frame_id=frame_id), ref, stamp_ns)


def arm_reference_msg(*, arm_joints: Sequence[str]) -> JointTrajectory:
    """The /mm/reference/arm message of :func:`fill_arm_reference`."""
    msg = JointTrajectory()
    msg.joint_names = list(arm_joints)
    msg.points = [JointTrajectoryPoint(time_from_start=Duration())]
    return msg


def fill_arm_reference(msg: JointTrajectory, ref: ArmReference, stamp_ns: int) -> JointTrajectory:
    """/mm/reference/arm: one point with q_r_des [rad], q_r_des_dot [rad/s], q_r_des_ddot [rad/s^2]."""
    _set_stamp(msg, stamp_ns)
    point = msg.points[0]
    point.positions = _floats(ref.q_r_des)
    point.velocities = _floats(ref.q_r_des_dot)
    point.accelerations = _floats(ref.q_r_des_ddot)
    return msg


def arm_reference_to_msg(ref: ArmReference, stamp_ns: int, *, arm_joints: Sequence[str]) -> JointTrajectory:
    """A new /mm/reference/arm message (:func:`fill_arm_reference`)."""
    return fill_arm_reference(arm_reference_msg(arm_joints=arm_joints), ref, stamp_ns)


def end_effector_msg(*, frame_id: str) -> PointStamped:
    """The /mm/reference/end_effector message of :func:`fill_end_effector`."""
    msg = PointStamped()
    msg.header.frame_id = frame_id
    return msg


def fill_end_effector(msg: PointStamped, ref: Reference, stamp_ns: int) -> PointStamped:
    """/mm/reference/end_effector: p_des [m]."""
    _set_stamp(msg, stamp_ns)
    point = msg.point
    point.x, point.y, point.z = _floats(ref.p_des)
    return msg


def desired_velocity_msg(*, frame_id: str) -> MultiDOFJointTrajectory:
    """The /mm/platform/desired_velocity message of :func:`fill_desired_velocity` (identity transform)."""
    return _multidof_msg(frame_id)


def fill_desired_velocity(msg: MultiDOFJointTrajectory, V_des: Array, V_des_dot: Array,
                          stamp_ns: int) -> MultiDOFJointTrajectory:
    """/mm/platform/desired_velocity: velocities[0] = V_des [m/s, rad/s], accelerations[0] = V_des_dot
    [m/s^2, rad/s^2]."""
    v, w = _floats(V_des)
    v_dot, w_dot = _floats(V_des_dot)
    _set_stamp(msg, stamp_ns)
    point = msg.points[0]
    velocity, acceleration = point.velocities[0], point.accelerations[0]
    velocity.linear.x, velocity.angular.z = v, w
    acceleration.linear.x, acceleration.angular.z = v_dot, w_dot
    return msg


def desired_velocity_to_msg(V_des: Array, V_des_dot: Array, stamp_ns: int, *, frame_id: str) -> MultiDOFJointTrajectory:
    """A new /mm/platform/desired_velocity message (:func:`fill_desired_velocity`) in `frame_id`."""
    return fill_desired_velocity(desired_velocity_msg(frame_id=frame_id), V_des, V_des_dot, stamp_ns)


def check_desired_velocity(V_des: Array, V_des_dot: Array) -> None:
    """MessageError unless V_des [m/s, rad/s] and V_des_dot [m/s^2, rad/s^2] are finite (a command to publish)."""
    if not all(map(math.isfinite, _floats(V_des) + _floats(V_des_dot))):
        raise MessageError(f"V_des = {V_des}, V_des_dot = {V_des_dot}")


def effort_msg(names: Sequence[str]) -> JointState:
    """The effort command message of :func:`fill_effort` for joints `names`."""
    msg = JointState()
    msg.name = list(names)
    return msg


def fill_effort(msg: JointState, effort: Array, stamp_ns: int) -> JointState:
    """A JointState carrying only `effort` [N m] for its names; raises MessageError if any value is non-finite
    or the count differs from the names."""
    values = _floats(effort)
    if not all(map(math.isfinite, values)):
        raise MessageError(f"computed effort has a non-finite value: {values}")
    if len(values) != len(msg.name):
        raise MessageError(f"{len(values)} efforts for {len(msg.name)} joints")
    _set_stamp(msg, stamp_ns)
    msg.effort = values
    return msg


def effort_to_msg(names: Sequence[str], effort: Array, stamp_ns: int) -> JointState:
    """A new effort command message (:func:`fill_effort`)."""
    return fill_effort(effort_msg(names), effort, stamp_ns)
