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

The control laws need the model only on the constraint manifold, q_dot = S_f nu with S_f = blockdiag(S, I3)
and nu = [v, w, q_r_dot]. There Pinocchio's velocity is nu_8 = P S_f nu = Q nu with a constant Q
(R3^T S = [[1, 0], [0, d], [0, 1]], T S = E), so the reduced model of eq. 9-11 and 28-31 is

    M_bar = S_f^T M S_f = Q^T M_8 Q,   C_bar = S_f^T (M S_f_dot + C S_f) = Q^T C_8 Q,   G_bar = Q^T G_8

(Q_dot = 0 removes the P_dot and S_dot products). :meth:`Model.terms` computes these at once and the
six-coordinate M, C, G on first use.

Why not a composite (PX, PY, RZ) root, which would make P's first block the identity: Pinocchio 4.1's
``computeCoriolisMatrix`` is wrong for composite joints (C_8 nu differs from RNEA's nonlinear effects
by up to 0.27 N on this robot, where the planar and free-flyer roots agree to 1e-15).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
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
V_DIM = 2  #: platform admissible velocities V = [v, w]
N_NU = V_DIM + M_R  #: admissible velocities nu = [v, w, q1_dot, q2_dot, q3_dot]


@dataclass
class ModelTerms:
    """Every model quantity at one state (q, q_dot), as eq. 4 and eq. 10 name them.

    Computed at once (`M_C_bar` = [M_bar, C_bar] and `G_bar`): the model reduced to the admissible
    velocities nu = [V, q_r_dot] by S_f = blockdiag(S, I3) (q_dot = S_f nu), which is what the laws use,

        `M_bar` = S_f^T M S_f (5x5),  `C_bar` = S_f^T (M S_f_dot + C S_f) (5x5),  `G_bar` = S_f^T G (5,),

        M_bar = [[M11_bar, S^T M12], [M21 S, M22]],   C_bar = [[C11_bar, S^T C12], [M21 S_dot + C21 S, C22]],
        G_bar = [S^T G1, G2]                                                       (eq. 9-11, 28-31)

    [kg, kg m, kg m^2; N s, N m s; N, N m]. They come straight from Pinocchio's terms `M_8`, `C_8`, `G_8`
    through the constant map Q = P S_f of :class:`Model` (M_bar = Q^T M_8 Q, C_bar = Q^T C_8 Q since
    Q_dot = 0, G_bar = Q^T G_8).

    Computed on first use: the six-coordinate `M` (6x6), `C` (6x6), `G` (6,) and their blocks
    (M11 = M[:3, :3], M12 = M[:3, 3:], ...), `S`, `S_dot` (3x2), `B_v` (3x2) [1/m, -], `A_v` (1x3).
    M22, C22 and G2 are the reduced model's arm blocks (the arm rows of S_f are the identity, so they
    are the same numbers). `phi` [rad], `phi_dot` [rad/s]: the heading and yaw rate of the state.
    A plain (not frozen) dataclass: it is built at every control tick; treat it as read-only.
    """

    M_C_bar: Array  #: [M_bar, C_bar] (5x10), one matrix so that the laws take one product
    G_bar: Array
    phi: float
    phi_dot: float
    M_8: Array = field(repr=False)
    C_8: Array = field(repr=False)
    G_8: Array = field(repr=False)
    model: Model = field(repr=False, compare=False)

    # -- the reduced model's blocks (no further computation) ---------------------------------------

    @property
    def M_bar(self) -> Array:
        """S_f^T M S_f (5x5)."""
        return self.M_C_bar[:, :N_NU]

    @property
    def C_bar(self) -> Array:
        """S_f^T (M S_f_dot + C S_f) (5x5)."""
        return self.M_C_bar[:, N_NU:]

    @property
    def M11_bar(self) -> Array:
        """Reduced platform inertia S^T M11 S of eq. 10 (2x2) [kg, kg m^2]."""
        return self.M_bar[:V_DIM, :V_DIM]

    @property
    def C11_bar(self) -> Array:
        """Reduced platform Coriolis matrix S^T M11 S_dot + S^T C11 S of eq. 10 (2x2)."""
        return self.C_bar[:V_DIM, :V_DIM]

    @property
    def M22(self) -> Array:
        return self.M_bar[V_DIM:, V_DIM:]

    @property
    def C22(self) -> Array:
        return self.C_bar[V_DIM:, V_DIM:]

    @property
    def G2(self) -> Array:
        return self.G_bar[V_DIM:]

    # -- the six-coordinate model, on first use -------------------------------------------------------

    @cached_property
    def _projection(self) -> tuple[Array, Array]:
        return self.model.projection_at(self.phi, self.phi_dot)

    @cached_property
    def M(self) -> Array:
        """M = P^T M_8 P (6x6)."""
        P, _ = self._projection
        return P.T @ (self.M_8 @ P)

    @cached_property
    def C(self) -> Array:
        """C = P^T (M_8 P_dot + C_8 P) (6x6)."""
        P, P_dot = self._projection
        return P.T @ (self.M_8 @ P_dot + self.C_8 @ P)

    @cached_property
    def G(self) -> Array:
        """G = P^T G_8 (6,)."""
        P, _ = self._projection
        return P.T @ self.G_8

    @cached_property
    def S(self) -> Array:
        return kin.S(self.phi, self.model.params.d)

    @cached_property
    def S_dot(self) -> Array:
        return kin.S_dot(self.phi, self.phi_dot, self.model.params.d)

    @cached_property
    def B_v(self) -> Array:
        """B_v = T^T (3x2), T the wheel rows of P."""
        P, _ = self._projection
        return P[self.model._iv_wheels, :P_V].T.copy()  # noqa: SLF001 - the rows Model itself laid out

    @cached_property
    def A_v(self) -> Array:
        return kin.A_v(self.phi, self.model.params.d)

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
    def C11(self) -> Array:
        return self.C[:P_V, :P_V]

    @property
    def C12(self) -> Array:
        return self.C[:P_V, P_V:]

    @property
    def C21(self) -> Array:
        return self.C[P_V:, :P_V]

    @property
    def G1(self) -> Array:
        return self.G[:P_V]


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
        self._q8_buf = self._q8.copy()  # the hot path's configuration (overwritten by every terms call)
        self._nu8_buf = np.zeros(m.nv)
        # nu = P q_dot: the arm rows are constant, the base and wheel rows depend on phi.
        self._P_buf = np.zeros((m.nv, N))
        self._P_dot_buf = np.zeros((m.nv, N))
        for k, i in enumerate(self._iv_arm):
            self._P_buf[i, P_V + k] = 1.0
        # Q = P S_f maps the admissible velocities nu to Pinocchio's: R3^T S = [[1, 0], [0, d], [0, 1]] and
        # T S = E S_pinv S = E for every phi, so Q is constant (test_dynamics checks Q = P S_f).
        p = params
        Q = np.zeros((m.nv, N_NU))
        i = self._iv_base
        Q[i, 0], Q[i + 1, 1], Q[i + 2, 1] = 1.0, p.d, 1.0
        for idx, sign in zip(self._iv_wheels, (1.0, -1.0)):  # right, left: (v +- L w) / r
            Q[idx, 0], Q[idx, 1] = 1.0 / p.r, sign * p.L / p.r
        for k, i in enumerate(self._iv_arm):
            Q[i, V_DIM + k] = 1.0
        Q.setflags(write=False)
        self.Q: Array = Q  #: nu_8 = Q nu (8x5), constant
        self._QT = np.ascontiguousarray(Q.T)
        self._Q_blk = np.zeros((2 * m.nv, 2 * N_NU))  # blockdiag(Q, Q)
        self._Q_blk[:m.nv, :N_NU] = self._Q_blk[m.nv:, N_NU:] = Q
        if self._iq_arm != list(range(self._iq_arm[0], self._iq_arm[0] + M_R)):
            raise ValueError(f"arm joints not contiguous in Pinocchio's q: {self._iq_arm}")
        self._iv_arm_slice = slice(self._iv_arm[0], self._iv_arm[0] + M_R)
        if self._iv_arm != list(range(self._iv_arm[0], self._iv_arm[0] + M_R)):
            raise ValueError(f"arm joints not contiguous in Pinocchio's v: {self._iv_arm}")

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
        return self.projection_at(float(q[2]), float(q_dot[2]))

    def projection_at(self, phi: float, phi_dot: float) -> tuple[Array, Array]:
        """P and P_dot at heading `phi` [rad] and yaw rate `phi_dot` [rad/s] (8x6 each); fresh arrays."""
        self._fill_projection(phi, phi_dot)
        return self._P_buf.copy(), self._P_dot_buf.copy()

    def projections_at(self, phi: Array) -> Array:
        """P at each heading of `phi` [rad] (n,), all at once (n x 8 x 6); fresh array.

        Each entry is made by the same float operations, in the same order, as :meth:`projection_at` makes it
        for one heading (cosine and sine by ``math``, as there), so each value is bit for bit the same.
        """
        p = self.params
        phi = np.asarray(phi, dtype=float)
        n = len(phi)
        c = np.fromiter(map(math.cos, phi.tolist()), dtype=float, count=n)
        s = np.fromiter(map(math.sin, phi.tolist()), dtype=float, count=n)
        self._fill_projection(0.0, 0.0)  # the constant arm rows
        P = np.broadcast_to(self._P_buf, (n, *self._P_buf.shape)).copy()
        i = self._iv_base
        P[:, i, 0], P[:, i, 1], P[:, i + 1, 0], P[:, i + 1, 1], P[:, i + 2, 2] = c, s, -s, c, 1.0
        k = 1.0 / (1.0 + p.d * p.d)
        row2 = (-p.d * s * k, p.d * c * k, np.full(n, k))
        row1 = (c, s, np.zeros(n))
        for idx, sign in zip(self._iv_wheels, (1.0, -1.0)):
            for j in range(3):
                P[:, idx, j] = (row1[j] + sign * p.L * row2[j]) / p.r
        return P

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
        """M, C, G, S, S_dot, B_v, A_v and the reduced model at (q, q_dot) [SI]; any q_dot (6,).

        Pinocchio's velocity is nu_8 = P q_dot: R3^T q_v_dot on the base, T q_v_dot = E S_pinv q_v_dot on
        the wheels, q_r_dot on the arm (the rows of :meth:`_fill_projection`, applied in plain floats).
        """
        p = self.params
        xd, yd, phi_dot, q1d, q2d, q3d = np.asarray(q_dot, dtype=float).tolist()
        phi = float(q[2])
        c, s = math.cos(phi), math.sin(phi)
        v = c * xd + s * yd  # S_pinv q_v_dot
        w = (p.d * (c * yd - s * xd) + phi_dot) / (1.0 + p.d * p.d)
        nu8 = self._nu8_buf
        i = self._iv_base
        nu8[i], nu8[i + 1], nu8[i + 2] = v, c * yd - s * xd, phi_dot
        i_R, i_L = self._iv_wheels
        nu8[i_R], nu8[i_L] = (v + p.L * w) / p.r, (v - p.L * w) / p.r
        nu8[self._iv_arm_slice] = (q1d, q2d, q3d)
        return self._terms(q, phi_dot, nu8)

    def terms_nu(self, q: Array, nu: Array) -> ModelTerms:
        """The same terms on the constraint manifold, q_dot = S_f(q) nu, from the admissible velocities
        `nu` = [v, w, q1_dot, q2_dot, q3_dot] [m/s, rad/s] (5,): Pinocchio's velocity is then Q nu."""
        return self._terms(q, float(nu[1]), self.Q.dot(nu))

    def _terms(self, q: Array, phi_dot: float, nu8: Array) -> ModelTerms:
        """Pinocchio's M_8, C_8 (at nu8), G_8 at the paper's q, and the reduced model Q^T (.) Q."""
        m, data = self.pin_model, self.pin_data
        x, y, phi, q1, q2, q3 = np.asarray(q, dtype=float).tolist()
        q8, i, j = self._q8_buf, self._iq_base, self._iq_arm[0]
        q8[i], q8[i + 1], q8[i + 2], q8[i + 3] = x, y, math.cos(phi), math.sin(phi)  # planar joint: x, y, cos, sin
        q8[j], q8[j + 1], q8[j + 2] = q1, q2, q3
        M8 = pin.crba(m, data, q8)  # Pinocchio >= 3 fills both triangles; returns a fresh array
        C8 = pin.computeCoriolisMatrix(m, data, q8, nu8)
        G8 = pin.computeGeneralizedGravity(m, data, q8)
        # [M_bar, C_bar] = Q^T [M_8, C_8] blockdiag(Q, Q); ndarray.dot rather than @: half the call overhead here.
        M_C_bar = self._QT.dot(np.concatenate((M8, C8), axis=1)).dot(self._Q_blk)
        return ModelTerms(M_C_bar=M_C_bar, G_bar=self._QT.dot(G8), phi=phi, phi_dot=phi_dot, M_8=M8, C_8=C8, G_8=G8,
                          model=self)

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
