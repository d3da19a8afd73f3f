"""The platform subsystem's laws: Kanayama errors (eq. 15), kinematic controller (eq. 17) with its exact
time derivative, and the torque law (eq. 20-25).

Names. The paper writes V_d both for the reference velocity of eq. 15-17 and for the kinematic
controller's output in eq. 20-32. Here `V_ref` = [v_r, w_r] is the reference (trajectory) velocity and
`V_des` = [v_des, w_des] the output of eq. 17, which the torque law tracks: z = V - V_des (eq. 20).

Frames and units: q_v = [x, y, phi] is the pose of C in `odom` [m, m, rad]; V = [v, w] in `base_link`
(v the forward speed of the axle midpoint G [m/s], w the yaw rate [rad/s]); torques [N m].

Cost. These laws run at the control rate (125-1000 Hz) in Python, where each numpy call on a 2- or 3-vector costs
about as much as the arithmetic of a whole law: scalar algebra is in plain floats, matrix-vector products use
``ndarray.dot`` (half the call overhead of ``@`` at these sizes), and the per-tick results are plain (not
frozen) dataclasses, which build in a third of the time; treat them as read-only.

Batches: :func:`kinematic_control` and :func:`platform_torque` also take N samples at once (q_v (N, 3), V (N, 2),
a :class:`PlatformReference` whose fields are arrays (N,), gains as floats or arrays (N,) / (N, 2, 2), see
:mod:`mm_control.arm`); the same expressions then run on numpy's elementwise functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from mm_description import kinematics as kin
from mm_description.dynamics import V_DIM, Model, ModelTerms
from mm_description.params import RobotParams
from numpy.typing import NDArray

from mm_control.arm import ArmErrors, arm_errors, mat_vec, reduced_model_force, reference_motion
from mm_control.gains import ArmGains, KinematicGains, PlatformGains
from mm_control.reference import ArmReference, PlatformReference, wrap_angle

Array = NDArray[np.float64]


class _Floats:
    """The elementwise functions of the laws on plain floats (one sample)."""

    cos, sin, wrap = staticmethod(math.cos), staticmethod(math.sin), staticmethod(wrap_angle)


class _Arrays:
    """... and on arrays over a batch."""

    cos, sin, wrap = staticmethod(np.cos), staticmethod(np.sin), staticmethod(wrap_angle)


def _kanayama_errors(x: float, y: float, phi: float, ref: PlatformReference,
                     f: type[_Floats] | type[_Arrays] = _Floats) -> tuple[float, float, float]:
    """Eq. 15 in plain floats, or arrays over a batch with `f` = _Arrays (see :func:`kanayama_errors`)."""
    c, s = f.cos(phi), f.sin(phi)
    dx, dy = ref.x_r - x, ref.y_r - y
    return c * dx + s * dy, -s * dx + c * dy, f.wrap(ref.phi_r - phi)


def _kanayama_error_rates(xt: float, yt: float, pt: float, v: float, w: float, ref: PlatformReference,
                          d: float, f: type[_Floats] | type[_Arrays] = _Floats) -> tuple[float, float, float]:
    """The exact rates of eq. 15 in plain floats or arrays (see :func:`kanayama_error_rates`)."""
    c, s = f.cos(pt), f.sin(pt)
    return (w * yt - v + ref.v_r * c - d * ref.w_r * s,
            -w * xt - d * w + ref.v_r * s + d * ref.w_r * c,
            ref.w_r - w)


def kanayama_errors(q_v: Array, ref: PlatformReference) -> Array:
    """Tracking errors [x~, y~, phi~] of eq. 15, in the robot's frame [m, m, rad]; phi~ wrapped to (-pi, pi].

    x~ along the robot's heading, y~ to its left, phi~ = phi_r - phi.
    """
    return np.array(_kanayama_errors(float(q_v[0]), float(q_v[1]), float(q_v[2]), ref))


def kanayama_error_rates(errors: Array, V: Array, ref: PlatformReference, *, d: float) -> Array:
    """Exact time derivative of eq. 15 along q_v_dot = S(q_v) V and q_v_r_dot = S(q_v_r) V_ref [m/s, m/s, rad/s].

    x~' = w y~ - v + v_r cos phi~ - d w_r sin phi~
    y~' = -w x~ - d w + v_r sin phi~ + d w_r cos phi~
    phi~' = w_r - w
    For d = 0 this is eq. 16 (Proposition 1); `d` [m] as in eq. 14.
    """
    xt, yt, pt = (float(a) for a in errors)
    return np.array(_kanayama_error_rates(xt, yt, pt, float(V[0]), float(V[1]), ref, d))


@dataclass
class KinematicCommand:
    """Output of the kinematic controller at one instant.

    `V_des` = [v_des, w_des] (eq. 17) [m/s, rad/s]; `V_des_dot` its exact time derivative
    [m/s^2, rad/s^2]; `errors` = [x~, y~, phi~] (eq. 15); `error_rates` their derivative.
    """

    V_des: Array
    V_des_dot: Array
    errors: Array
    error_rates: Array


def kinematic_control(q_v: Array, V: Array, ref: PlatformReference, gains: KinematicGains, *,
                      d: float) -> KinematicCommand:
    """Eq. 17, V_des = [kx x~ + v_r cos phi~, w_r + k1 v_r y~ + k2 v_r sin phi~], and V_des_dot.

    V_des_dot differentiates eq. 17 with the exact error rates of :func:`kanayama_error_rates` (which
    need the measured V [m/s, rad/s]) and the reference accelerations v_r_dot, w_r_dot; it is what
    eq. 25 and 32 call V_d_dot. Needs v_r > 0 for the stability of eq. 19.

    Over a batch: `q_v` (N, 3), `V` (N, 2), the reference's fields, the gains' kx, k1, k2 and `d` floats or (N,);
    the outputs are (N, 2) and (N, 3).
    """
    batch = np.ndim(q_v) == 2
    if batch:
        f: type[_Floats] | type[_Arrays] = _Arrays
        x, y, phi, v, w = q_v[:, 0], q_v[:, 1], q_v[:, 2], V[:, 0], V[:, 1]
    else:
        f = _Floats
        x, y, phi, v, w = float(q_v[0]), float(q_v[1]), float(q_v[2]), float(V[0]), float(V[1])
    xt, yt, pt = _kanayama_errors(x, y, phi, ref, f)
    xt_dot, yt_dot, pt_dot = _kanayama_error_rates(xt, yt, pt, v, w, ref, d, f)
    c, s = f.cos(pt), f.sin(pt)
    v_r, w_r, v_r_dot, w_r_dot = ref.v_r, ref.w_r, ref.v_r_dot, ref.w_r_dot
    kx, k1, k2 = gains.kx, gains.k1, gains.k2
    V_des = (kx * xt + v_r * c, w_r + k1 * v_r * yt + k2 * v_r * s)
    V_des_dot = (
        kx * xt_dot + v_r_dot * c - v_r * s * pt_dot,
        w_r_dot + k1 * (v_r_dot * yt + v_r * yt_dot) + k2 * (v_r_dot * s + v_r * c * pt_dot),
    )
    pack = (lambda values: np.stack(values, axis=-1)) if batch else np.array
    return KinematicCommand(V_des=pack(V_des), V_des_dot=pack(V_des_dot), errors=pack((xt, yt, pt)),
                            error_rates=pack((xt_dot, yt_dot, pt_dot)))


@dataclass
class PlatformTorque:
    """Output of the platform torque law: `tau_v_bar` (eq. 25) [N, N m] on [v, w]; `tau_v` = [tau_R, tau_L]
    wheel torques [N m]; `z` = V - V_des (eq. 20) [m/s, rad/s]."""

    tau_v_bar: Array
    tau_v: Array
    z: Array


@lru_cache(maxsize=8)
def ST_B_v_inv(r: float, L: float) -> Array:
    """(S^T B_v)^-1 = E^-T (2x2, constant; :func:`mm_description.kinematics.B_v`) for wheel radius `r` and half
    track `L` [m]: tau_v = (S^T B_v)^-1 tau_v_bar. Read-only."""
    inv = np.linalg.inv(kin.wheel_map(r, L).T)
    inv.setflags(write=False)
    return inv


def platform_torque(terms: ModelTerms, *, V: Array, V_des: Array, V_des_dot: Array, arm_errors: ArmErrors,
                    arm_ref: ArmReference, K: Array, K_dv: Array, params: RobotParams | None = None,
                    wheel_inverse: Array | None = None) -> PlatformTorque:
    """Eq. 25 and tau_v = (S^T B_v)^-1 tau_v_bar.

    tau_v_bar = S^T (C12 K e + M12 K (r - K e)) + M11_bar V_des_dot + C11_bar V_des + f1_bar - K_dv z,
    f1_bar = S^T (M12 q_r_des_ddot + C12 q_r_des_dot + G1) (eq. 24), z = V - V_des (eq. 20).
    `terms`: the model at the measured state (q, q_dot); `arm_errors`: e, r of eq. 22 (r - K e = e_dot);
    `K` (3x3) [1/s], `K_dv` (2x2). The coupling S^T M12 r_dot of eq. 24 is not compensated (it is not
    measurable); eq. 27 keeps it in the closed loop.

    Evaluated as the platform rows of :func:`mm_control.arm.reduced_model_force` minus K_dv z (the same sum,
    regrouped). (S^T B_v)^-1 is :func:`ST_B_v_inv` of `params`, or `wheel_inverse` (2x2 or (N, 2, 2) over a batch).
    """
    V_des = np.asarray(V_des, dtype=float)
    z = np.asarray(V, dtype=float) - V_des
    motion = reference_motion(V_des, np.asarray(V_des_dot, dtype=float), arm_errors, arm_ref, K)
    tau_v_bar = reduced_model_force(terms, motion)[..., :V_DIM] - mat_vec(K_dv, z)
    if wheel_inverse is None:
        if params is None:
            raise ValueError("platform_torque: give params or wheel_inverse")
        wheel_inverse = ST_B_v_inv(params.r, params.L)
    return PlatformTorque(tau_v_bar=tau_v_bar, tau_v=mat_vec(wheel_inverse, tau_v_bar), z=z)


@dataclass
class PlatformOutput:
    """Everything the platform controller computes in one tick (see :class:`PlatformController`)."""

    command: KinematicCommand
    torque: PlatformTorque
    arm_errors: ArmErrors
    terms: ModelTerms

    @property
    def tau_v(self) -> Array:
        """Wheel torques [tau_R, tau_L] [N m]."""
        return self.torque.tau_v


class PlatformController:
    """The platform side of the decentralized controller: eq. 15-17 and 20-25 on a model.

    `model`: the controller's model of the robot (mm_description.dynamics.Model; armature on by default).
    """

    def __init__(self, model: Model, *, kinematic: KinematicGains, platform: PlatformGains,
                 arm: ArmGains) -> None:
        self.model = model
        self.kinematic = kinematic
        self.platform = platform
        self.arm = arm

    def compute(self, q: Array, nu: Array, platform_ref: PlatformReference, arm_ref: ArmReference) -> PlatformOutput:
        """One tick. `q` = [x, y, phi, q1, q2, q3] [m, rad]; `nu` = [v, w, q1_dot, q2_dot, q3_dot] measured."""
        q = np.asarray(q, dtype=float)
        nu = np.asarray(nu, dtype=float)
        params = self.model.params
        V = nu[:V_DIM]
        command = kinematic_control(q[:3], V, platform_ref, self.kinematic, d=params.d)
        errs = arm_errors(q[3:], nu[V_DIM:], arm_ref, self.arm.K)
        terms = self.model.terms_nu(q, nu)
        torque = platform_torque(terms, V=V, V_des=command.V_des, V_des_dot=command.V_des_dot, arm_errors=errs,
                                 arm_ref=arm_ref, K=self.arm.K, K_dv=self.platform.K_dv, params=params)
        return PlatformOutput(command=command, torque=torque, arm_errors=errs, terms=terms)
