"""Messages <-> arrays for the bridge (the only mm_sim module besides nodes/ that imports ROS messages).

Layouts: :mod:`mm_description.topics`. Every outgoing stamp is the sim time t_k of the tick (stamps and
/diagnostics: :mod:`mm_description.runtime`).
The fill_* functions write into a preallocated message (cheap per tick); parse_effort validates an
incoming command and raises :class:`CommandRejected` with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from sensor_msgs.msg import JointState

from mm_description.errors import MmError
from mm_description.topics import ARM_JOINTS, BASE_FRAME, ODOM_FRAME, WHEEL_JOINTS
from mm_sim.hardware import Measurement
from mm_sim.plant import Truth

Array = NDArray[np.float64]
JOINT_NAMES: list[str] = list(WHEEL_JOINTS) + list(ARM_JOINTS)


class CommandRejected(MmError, ValueError):
    """An effort command is malformed; `reason` is a short counter key (e.g. ``non_finite``)."""

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


def joint_state(frame_id: str = "") -> JointState:
    """A preallocated /joint_states message with the contract's joint names."""
    msg = JointState()
    msg.header.frame_id = frame_id
    msg.name = JOINT_NAMES
    return msg


def fill_joint_state(msg: JointState, stamp: Time, m: Measurement, tau_applied: Array) -> JointState:
    """Positions [rad] and velocities [rad/s] as the sensors report them, effort = torques applied
    during the previous step [N m]; order WHEEL_JOINTS + ARM_JOINTS."""
    msg.header.stamp = stamp
    msg.position = _floats(m.wheel_angles, 2) + _floats(m.q_r, 3)
    msg.velocity = _floats(m.wheel_rates, 2) + _floats(m.q_r_dot, 3)
    msg.effort = _floats(tau_applied)
    return msg


def _floats(a: Array, n: int | None = None) -> list[float]:
    """The first `n` (None: all) elements of the array `a` as Python floats, the same values (a float64 array's
    ``tolist``: no numpy scalar per element)."""
    values = a.tolist() if isinstance(a, np.ndarray) and a.dtype.char == "d" else [float(v) for v in a]
    return values if n is None or len(values) == n else values[:n]


def odometry() -> Odometry:
    """A preallocated Odometry message, `odom` -> `base_link`."""
    msg = Odometry()
    msg.header.frame_id = ODOM_FRAME
    msg.child_frame_id = BASE_FRAME
    return msg


def fill_odometry(msg: Odometry, stamp: Time, pose: Sequence[float], twist: Sequence[float],
                  *, lateral_speed: float = 0.0) -> Odometry:
    """Pose of C (x, y [m], yaw phi [rad], z = 0) in `odom`; twist in `base_link`: linear.x = v [m/s],
    linear.y = lateral slip speed [m/s] (0 unless measured), angular.z = w [rad/s]."""
    msg.header.stamp = stamp
    p = msg.pose.pose
    x, y, phi = _floats(pose, 3)
    v, w = _floats(twist, 2)
    position, orientation, t = p.position, p.orientation, msg.twist.twist
    position.x, position.y = x, y
    half = 0.5 * phi
    orientation.z, orientation.w = math.sin(half), math.cos(half)
    linear = t.linear
    linear.x = v
    linear.y = float(lateral_speed)
    t.angular.z = w
    return msg


def fill_truth(msg: Odometry, stamp: Time, truth: Truth) -> Odometry:
    """/ground_truth/odom from the plant's exact state."""
    return fill_odometry(msg, stamp, truth.q[:3], truth.V, lateral_speed=truth.lateral_speed)


def fill_truth_joint_state(msg: JointState, stamp: Time, truth: Truth) -> JointState:
    """/ground_truth/joint_states: exact angles [rad] and rates [rad/s] of the plant, effort = the motor
    torques applied during the last physics step [N m]; order WHEEL_JOINTS + ARM_JOINTS."""
    msg.header.stamp = stamp
    msg.position = _floats(truth.wheel_angles, 2) + _floats(truth.q[3:6])
    msg.velocity = _floats(truth.wheel_rates, 2) + _floats(truth.q_r_dot)
    msg.effort = _floats(truth.tau_motor)
    return msg


def parse_effort(msg: JointState, names: Sequence[str]) -> Array:
    """The effort vector in the order of `names` [N m]; raises :class:`CommandRejected`.

    Rejected: names not exactly a permutation of `names` (``names``), effort length different from
    the names (``length``), any non-finite effort (``non_finite``).
    """
    got = list(msg.name)
    if len(got) != len(names) or set(got) != set(names):
        raise CommandRejected("names", f"expected joints {list(names)}, got {got}")
    effort = msg.effort
    if len(effort) != len(got):
        raise CommandRejected("length", f"{len(effort)} efforts for {len(got)} joints")
    if not all(map(math.isfinite, effort)):  # plain floats: on 2-3 values a numpy reduction costs more
        raise CommandRejected("non_finite", f"effort {[float(v) for v in effort]}")
    values = np.array(effort, dtype=float)
    if got == list(names):
        return values
    return values[[got.index(n) for n in names]]
