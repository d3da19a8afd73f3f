"""Dynamics of the mobile manipulator in the paper's coordinates (eq. 1-4, 10-11), with Pinocchio.

q = [x, y, phi, q1, q2, q3] (see :mod:`mm_description.kinematics`), and

    M(q) q_ddot + C(q, q_dot) q_dot + G(q) = B(q) tau - A^T(q) lambda        (eq. 1)

with tau = [tau_R, tau_L, tau_1, tau_2, tau_3] [N m] and A = [A_v, 0] (eq. 2-3).

How the six-coordinate model is obtained. Pinocchio loads the URDF with a planar root joint and
sees eight velocities: the platform's three (in `base_link`: R^T [x_dot, y_dot], phi_dot), the two
wheel spins and the three arm joints; the actuators' reflected rotor inertia enters as Pinocchio's
armature. The wheels roll without slip, theta_dot = T(phi) q_v_dot with T = E S_pinv
(:mod:`kinematics`), so the full velocity is nu = P(q) q_dot, P = [[R3^T, 0], [T, 0], [0, I3]] in
Pinocchio's ordering. Then

    M = P^T M_8 P,   C = P^T (M_8 P_dot + C_8 P),   G = P^T G_8,   B_v = T^T,

where C_8 is Pinocchio's Christoffel-consistent Coriolis matrix. This is the same reduction as the
paper's eq. 10, so M is symmetric positive definite (P1) and M_dot - 2C is skew (P2, and P3 for the
blocks); with zero wheel inertia it is the textbook 6-DoF model of the paper. The rolling
constraints' forces vanish under P^T, the lateral one remains as A_v^T lambda.

Why not a composite (PX, PY, RZ) root, which would make P's first block the identity: Pinocchio 4.1's
``computeCoriolisMatrix`` is wrong for composite joints (C_8 nu differs from RNEA's nonlinear effects
by up to 0.27 N on this robot, where the planar and free-flyer roots agree to 1e-15).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mm_description import kinematics as kin
from mm_description.params import PAPER, RobotParams
from mm_description.topics import ARM_JOINTS, WHEEL_JOINTS
from mm_description.urdf import end_effector_offset, generate_urdf

Array = NDArray[np.float64]

N = 6  #: number of generalized coordinates of the paper's model
P_V = 3  #: platform coordinates [x, y, phi]
M_R = 3  #: arm coordinates [q1, q2, q3]


@dataclass(frozen=True)
class ModelTerms:
    """Every model quantity at one state (q, q_dot), as eq. 4 and eq. 10 name them.

    `M` (6x6) [kg, kg m, kg m^2], `C` (6x6), `G` (6,) [N, N m], `B_v` (3x2) [1/m, -],
    `S`, `S_dot` (3x2), `A_v` (1x3). Blocks are views: M11 = M[:3, :3], M12 = M[:3, 3:], ...
    """

    M: Array
    C: Array
    G: Array
    S: Array
    S_dot: Array
    B_v: Array
    A_v: Array

    @property
    def M11(self) -> Array:
        return self.M[:P_V, :P_V]

    @property
    def M12(self) -> Array:
        return self.M[:P_V, P_V:]

    @property
    def M21(self) -> Array:
        return self.M[P_V:, :P_V]

    @property
    def M22(self) -> Array:
        return self.M[P_V:, P_V:]

    @property
    def C11(self) -> Array:
        return self.C[:P_V, :P_V]

    @property
    def C12(self) -> Array:
        return self.C[:P_V, P_V:]

    @property
    def C21(self) -> Array:
        return self.C[P_V:, :P_V]

    @property
    def C22(self) -> Array:
        return self.C[P_V:, P_V:]

    @property
    def G1(self) -> Array:
        return self.G[:P_V]

    @property
    def G2(self) -> Array:
        return self.G[P_V:]

    @cached_property
    def M11_bar(self) -> Array:
        """Reduced platform inertia S^T M11 S of eq. 10 (2x2)."""
        return self.S.T @ self.M11 @ self.S

    @cached_property
    def C11_bar(self) -> Array:
        """Reduced platform Coriolis matrix S^T M11 S_dot + S^T C11 S of eq. 10 (2x2)."""
        return self.S.T @ (self.M11 @ self.S_dot + self.C11 @ self.S)


class Model:
    """The rigid-body model of the robot, built from the URDF of `params`.

    `armature`: include the actuators' reflected rotor inertia (servo_armature on each arm joint,
    wheel_armature on each wheel). On by default; the real robot has it.
    """

    def __init__(self, params: RobotParams = PAPER, *, armature: bool = True, urdf: str | None = None) -> None:
        self.params = params
        self.armature = armature
        self.pin_model: pin.Model = pin.buildModelFromXML(urdf or generate_urdf(params), pin.JointModelPlanar())
        m = self.pin_model
        self._iq_base = m.joints[m.getJointId("root_joint")].idx_q
        self._iv_base = m.joints[m.getJointId("root_joint")].idx_v
        self._iv_wheels = [m.joints[m.getJointId(j)].idx_v for j in WHEEL_JOINTS]
        self._iv_arm = [m.joints[m.getJointId(j)].idx_v for j in ARM_JOINTS]
        self._iq_arm = [m.joints[m.getJointId(j)].idx_q for j in ARM_JOINTS]
        if armature:
            for i in self._iv_arm:
                m.armature[i] = params.servo_armature
            for i in self._iv_wheels:
                m.armature[i] = params.wheel_armature
        link3 = m.getJointId(ARM_JOINTS[2])
        self.ee_frame = m.addFrame(
            pin.Frame("end_effector", link3, pin.SE3(np.eye(3), np.array(end_effector_offset(params))),
                      pin.FrameType.OP_FRAME)
        )
        self.pin_data: pin.Data = m.createData()
        self._q8 = pin.neutral(m)
        # nu = P q_dot: the arm rows are constant, the base and wheel rows depend on phi.
        self._P_buf = np.zeros((m.nv, N))
        self._P_dot_buf = np.zeros((m.nv, N))
        for k, i in enumerate(self._iv_arm):
            self._P_buf[i, P_V + k] = 1.0

    # -- conversions between the paper's coordinates and Pinocchio's ------------------------------

    def pin_q(self, q: Array) -> Array:
        """Pinocchio configuration for the paper's q; wheel angles at zero (M does not depend on them)."""
        q8 = self._q8.copy()
        i = self._iq_base
        q8[i: i + 4] = (q[0], q[1], np.cos(q[2]), np.sin(q[2]))  # planar joint: x, y, cos, sin
        q8[self._iq_arm] = q[P_V:]
        return q8

    def projection(self, q: Array, q_dot: Array) -> tuple[Array, Array]:
        """P(q) and P_dot(q, q_dot) with nu = P q_dot (8x6 each); fresh arrays."""
        self._fill_projection(float(q[2]), float(q_dot[2]))
        return self._P_buf.copy(), self._P_dot_buf.copy()

    def _fill_projection(self, phi: float, phi_dot: float) -> None:
        """Write P and P_dot into the model's buffers (the hot path: plain floats, no temporaries).

        Base rows: R3^T(phi) (odom velocities to `base_link`). Wheel rows: T = E S_pinv, with
        S_pinv = diag(1, 1/(1+d^2)) S^T and E = [[1, L], [1, -L]] / r.
        """
        p = self.params
        c, s = math.cos(phi), math.sin(phi)
        k = 1.0 / (1.0 + p.d * p.d)
        P, Pd = self._P_buf, self._P_dot_buf
        i = self._iv_base
        P[i, 0], P[i, 1], P[i + 1, 0], P[i + 1, 1], P[i + 2, 2] = c, s, -s, c, 1.0
        Pd[i, 0], Pd[i, 1], Pd[i + 1, 0], Pd[i + 1, 1] = -s * phi_dot, c * phi_dot, -c * phi_dot, -s * phi_dot
        # second row of S_pinv and its derivative, scaled by L / r; first row scaled by 1 / r
        row2 = (-p.d * s * k, p.d * c * k, k)
        row2_dot = (-p.d * c * k * phi_dot, -p.d * s * k * phi_dot, 0.0)
        row1 = (c, s, 0.0)
        row1_dot = (-s * phi_dot, c * phi_dot, 0.0)
        for idx, sign in zip(self._iv_wheels, (1.0, -1.0)):
            for j in range(3):
                P[idx, j] = (row1[j] + sign * p.L * row2[j]) / p.r
                Pd[idx, j] = (row1_dot[j] + sign * p.L * row2_dot[j]) / p.r

    # -- the model terms ---------------------------------------------------------------------------

    def terms(self, q: Array, q_dot: Array) -> ModelTerms:
        """M, C, G, S, S_dot, B_v, A_v at (q, q_dot) [SI]."""
        q = np.asarray(q, dtype=float)
        q_dot = np.asarray(q_dot, dtype=float)
        m, data = self.pin_model, self.pin_data
        phi, phi_dot, d = float(q[2]), float(q_dot[2]), self.params.d
        q8 = self.pin_q(q)
        self._fill_projection(phi, phi_dot)
        P, P_dot = self._P_buf, self._P_dot_buf
        nu = P @ q_dot
        M8 = pin.crba(m, data, q8)  # Pinocchio >= 3 fills both triangles
        C8 = pin.computeCoriolisMatrix(m, data, q8, nu)
        G8 = pin.computeGeneralizedGravity(m, data, q8)
        PT = P.T
        S = kin.S(phi, d)
        B_v = P[self._iv_wheels, :P_V].T.copy()  # B_v = T^T
        return ModelTerms(
            M=PT @ (M8 @ P),
            C=PT @ (M8 @ P_dot + C8 @ P),
            G=PT @ G8,
            S=S,
            S_dot=kin.S_dot(phi, phi_dot, d),
            B_v=B_v,
            A_v=kin.A_v(phi, d),
        )

    def inverse_dynamics(self, q: Array, q_dot: Array, q_ddot: Array) -> Array:
        """M q_ddot + C q_dot + G computed through Pinocchio's RNEA on the full model, mapped by P^T.

        An independent path to the same generalized force, used to check :meth:`terms`.
        """
        P, P_dot = self.projection(q, q_dot)
        tau8 = pin.rnea(self.pin_model, self.pin_data, self.pin_q(q), P @ q_dot, P @ q_ddot + P_dot @ q_dot)
        return P.T @ tau8

    def energy(self, q: Array, q_dot: Array) -> float:
        """Kinetic plus potential energy [J] (armature included)."""
        t = self.terms(q, q_dot)
        return 0.5 * float(q_dot @ t.M @ q_dot) + float(
            pin.computePotentialEnergy(self.pin_model, self.pin_data, self.pin_q(q))
        )

    # -- constrained forward dynamics: the exact-model plant ----------------------------------------

    def forward_dynamics(self, q: Array, nu: Array, tau_v: Array, tau_r: Array,
                         *, tau_extra: Array | None = None) -> Array:
        """Accelerations of the admissible velocities nu = [v, w, q1_dot, q2_dot, q3_dot].

        Eq. 1-2 reduced through S_f = blockdiag(S, I3) (the constraint force drops out, eq. 9):
        S_f^T M S_f nu_dot = S_f^T (B tau + tau_extra - C q_dot - M S_f_dot nu - G), q_dot = S_f nu.
        `tau_v`: right and left wheel torques [N m]; `tau_r`: arm torques [N m]; `tau_extra`:
        any further generalized force on q (6,), e.g. friction. Returns nu_dot (5,).
        """
        q = np.asarray(q, dtype=float)
        nu = np.asarray(nu, dtype=float)
        S = kin.S(float(q[2]), self.params.d)
        q_dot = np.concatenate([S @ nu[:2], nu[2:]])
        t = self.terms(q, q_dot)
        Sf = np.zeros((N, 5))
        Sf[:P_V, :2] = S
        Sf[P_V:, 2:] = np.eye(M_R)
        Sf_dot_nu = np.concatenate([t.S_dot @ nu[:2], np.zeros(M_R)])
        force = np.concatenate([t.B_v @ np.asarray(tau_v, dtype=float), np.asarray(tau_r, dtype=float)])
        if tau_extra is not None:
            force = force + np.asarray(tau_extra, dtype=float)
        rhs = Sf.T @ (force - t.C @ q_dot - t.M @ Sf_dot_nu - t.G)
        return np.linalg.solve(Sf.T @ t.M @ Sf, rhs)

    def q_dot(self, q: Array, nu: Array) -> Array:
        """Generalized velocity q_dot = [S(q_v) V, q_r_dot] from the admissible velocities nu (5,)."""
        S = kin.S(float(q[2]), self.params.d)
        return np.concatenate([S @ np.asarray(nu[:2], dtype=float), np.asarray(nu[2:], dtype=float)])

    def end_effector_pin(self, q: Array) -> Array:
        """End-effector position in `odom` by Pinocchio's frame placement (checks the analytic FK)."""
        pin.framesForwardKinematics(self.pin_model, self.pin_data, self.pin_q(q))
        return self.pin_data.oMf[self.ee_frame].translation.copy()
