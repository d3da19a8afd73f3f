"""Kinematics of the platform (eq. 7-8, 14) and of the 3R arm: forward, Jacobian, inverse.

Coordinates are the paper's: q = [x, y, phi, q1, q2, q3], with q_v = [x, y, phi] the pose of C in
`odom` ([m, m, rad]) and q_r = [q1, q2, q3] the arm joint angles [rad] (zero positions and axes in
:mod:`mm_description.params`). V = [v, w]: v the forward speed of the wheel-axle midpoint G and w
the yaw rate, both in `base_link` [m/s, rad/s].

Pure numpy; every function takes plain floats or arrays and returns new arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from mm_description.errors import UnreachableError
from mm_description.params import RobotParams

Array = NDArray[np.float64]


# --- Platform: eq. 14, 7, 8 and the wheel map ------------------------------------------------------


def S(phi: float, d: float) -> Array:
    """Null-space basis S(q_v) of eq. 7-8, from the kinematic model eq. 14 (3x2).

    q_v_dot = S(q_v) V, with V = [v, w]; `d`: distance of C ahead of the axle midpoint [m].
    """
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -d * s], [s, d * c], [0.0, 1.0]])


def S_dot(phi: float, phi_dot: float, d: float) -> Array:
    """Time derivative of S along a motion with yaw rate `phi_dot` [rad/s] (3x2)."""
    c, s = math.cos(phi), math.sin(phi)
    return phi_dot * np.array([[-s, -d * c], [c, -d * s], [0.0, 0.0]])


def A_v(phi: float, d: float) -> Array:
    """Constraint matrix of the platform, eq. 3: A_v q_v_dot = 0 (1x3).

    No lateral slip of the wheels: [-sin phi, cos phi, -d]. The paper's Appendix writes the d = 0 case.
    """
    return np.array([[-math.sin(phi), math.cos(phi), -d]])


def S_pinv(phi: float, d: float) -> Array:
    """Left inverse (S^T S)^-1 S^T of S (2x3): V = S_pinv q_v_dot on the constraint manifold.

    S^T S = diag(1, 1 + d^2) for every phi, so the inverse is explicit.
    """
    return np.diag([1.0, 1.0 / (1.0 + d * d)]) @ S(phi, d).T


def wheel_map(r: float, L: float) -> Array:
    """E such that [theta_R_dot, theta_L_dot] = E V for wheels of radius `r` and half track `L` (2x2).

    The wheels roll without slip: their speeds are (v +- L w) / r whatever d is, since v is the
    speed of the axle midpoint G.
    """
    return np.array([[1.0, L], [1.0, -L]]) / r


def B_v(phi: float, params: RobotParams) -> Array:
    """Input matrix of the platform in eq. 4 (3x2): generalized force on q_v of the wheel torques.

    B_v = (E S_pinv)^T. For d = 0 it is the usual 1/r [[cos, cos], [sin, sin], [L, -L]], and in every
    case S^T B_v = E^T, so tau_v = (S^T B_v)^-1 tau_v_bar = E^-T tau_v_bar.
    """
    return (wheel_map(params.r, params.L) @ S_pinv(phi, params.d)).T


def platform_velocity(wheel_rates: Array, params: RobotParams) -> Array:
    """V = [v, w] from the right and left wheel rates [rad/s] (inverse of :func:`wheel_map`)."""
    return np.linalg.solve(wheel_map(params.r, params.L), np.asarray(wheel_rates, dtype=float))


# --- Arm: forward kinematics, Jacobian, inverse kinematics -------------------------------------------


class Elbow(Enum):
    """Which of the two planar solutions of joints 2 and 3 the inverse kinematics returns.

    DOWN: q3 >= 0, the elbow below the shoulder-wrist line (the paper's runs: q3 in 20-80 deg).
    UP: q3 <= 0.
    """

    DOWN = 1
    UP = -1


def arm_point(q_r: Array, params: RobotParams) -> Array:
    """End-effector position in `base_link` [m] for arm angles `q_r` [rad]."""
    q1, q2, q3 = (float(a) for a in q_r)
    rho = params.L2 * math.cos(q2) + params.L3 * math.cos(q2 + q3)
    height = params.mount_height + params.L1 + params.L2 * math.sin(q2) + params.L3 * math.sin(q2 + q3)
    return np.array([rho * math.cos(q1), rho * math.sin(q1), height])


def end_effector(q: Array, params: RobotParams) -> Array:
    """End-effector position in `odom` [m] for the whole-body coordinates q (6,)."""
    x, y, phi = float(q[0]), float(q[1]), float(q[2])
    p = arm_point(q[3:6], params)
    c, s = math.cos(phi), math.sin(phi)
    return np.array([x + c * p[0] - s * p[1], y + s * p[0] + c * p[1], p[2]])


def end_effector_jacobian(q: Array, params: RobotParams) -> Array:
    """d end_effector / d q (3x6), in `odom`: the whole-body Jacobian with respect to q.

    Multiply by blockdiag(S, I3) for the Jacobian with respect to the admissible velocities [V, q_r_dot].
    """
    phi = float(q[2])  # the Jacobian does not depend on x, y
    q1, q2, q3 = float(q[3]), float(q[4]), float(q[5])
    L2, L3 = params.L2, params.L3
    rho = L2 * math.cos(q2) + L3 * math.cos(q2 + q3)
    d_rho = np.array([0.0, -L2 * math.sin(q2) - L3 * math.sin(q2 + q3), -L3 * math.sin(q2 + q3)])
    d_h = np.array([0.0, L2 * math.cos(q2) + L3 * math.cos(q2 + q3), L3 * math.cos(q2 + q3)])
    a = phi + q1  # direction of the arm's vertical plane in odom
    ca, sa = math.cos(a), math.sin(a)
    J = np.zeros((3, 6))
    J[0, 0] = 1.0
    J[1, 1] = 1.0
    J[0, 2] = -rho * sa
    J[1, 2] = rho * ca
    J[0, 3:] = ca * d_rho + np.array([-rho * sa, 0.0, 0.0])
    J[1, 3:] = sa * d_rho + np.array([rho * ca, 0.0, 0.0])
    J[2, 3:] = d_h
    return J


def arm_ik(point: Array, params: RobotParams, *, elbow: Elbow = Elbow.DOWN) -> Array:
    """Closed-form inverse kinematics: arm angles q_r [rad] that put the end effector at `point`.

    `point`: target in `base_link` [m]. q1 = atan2(y, x) (the arm faces the target); q2, q3 solve the
    planar two-link problem in the arm's vertical plane with the chosen `elbow`.
    Raises :class:`UnreachableError` when the target's distance from joint 2 is outside
    [|L2 - L3|, L2 + L3], or when it lies on the vertical through joint 1 (q1 undefined).
    """
    px, py, pz = float(point[0]), float(point[1]), float(point[2])
    L2, L3 = params.L2, params.L3
    rho = math.hypot(px, py)
    h = pz - params.mount_height - params.L1
    dist = math.hypot(rho, h)
    reach = params.arm_reach
    if not (reach[0] <= dist <= reach[1]) or rho < 1e-9:
        raise UnreachableError(tuple(point), reach)
    q1 = math.atan2(py, px)
    cos_q3 = (dist * dist - L2 * L2 - L3 * L3) / (2.0 * L2 * L3)
    q3 = elbow.value * math.acos(min(1.0, max(-1.0, cos_q3)))
    q2 = math.atan2(h, rho) - math.atan2(L3 * math.sin(q3), L2 + L3 * math.cos(q3))
    return np.array([q1, q2, q3])


def arm_jacobian_solve(q_r: Sequence[float], v: Sequence[float], params: RobotParams) -> tuple[float, float, float]:
    """J_r^-1 v in closed form, J_r = d arm_point / d q_r (3x3, `base_link`): the joint rates [rad/s] that
    move the end effector at `v` [m/s] (or accelerations [rad/s^2] for `v` in [m/s^2]).

    In the arm's vertical plane at azimuth q1, the EE velocity splits into the part across the plane,
    rho q1_dot, and the planar two-link part [rho_dot, h_dot] = J_23 [q2_dot, q3_dot] with
    det J_23 = L2 L3 sin q3 (rho: horizontal distance from the joint-1 axis, h: height). Singular where
    :func:`arm_ik` is undefined (rho = 0) or the elbow is stretched (sin q3 = 0).
    """
    q1, q2, q3 = float(q_r[0]), float(q_r[1]), float(q_r[2])
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    L2, L3 = params.L2, params.L3
    c1, s1 = math.cos(q1), math.sin(q1)
    c2, s2, c23, s23 = math.cos(q2), math.sin(q2), math.cos(q2 + q3), math.sin(q2 + q3)
    rho = L2 * c2 + L3 * c23
    rho_q2, rho_q3 = -L2 * s2 - L3 * s23, -L3 * s23  # d rho / d q2, d rho / d q3
    h_q2, h_q3 = L2 * c2 + L3 * c23, L3 * c23  # d h / d q2, d h / d q3
    v_rho, v_across = c1 * vx + s1 * vy, -s1 * vx + c1 * vy  # along and across the arm's plane
    det = rho_q2 * h_q3 - rho_q3 * h_q2
    return v_across / rho, (h_q3 * v_rho - rho_q3 * vz) / det, (rho_q2 * vz - h_q2 * v_rho) / det


def world_to_base(point: Array, q_v: Array) -> Array:
    """A point given in `odom` [m], expressed in `base_link` at platform pose q_v = [x, y, phi]."""
    x, y, phi = float(q_v[0]), float(q_v[1]), float(q_v[2])
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = float(point[0]) - x, float(point[1]) - y
    return np.array([c * dx + s * dy, -s * dx + c * dy, float(point[2])])
