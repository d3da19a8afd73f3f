"""The Reference bloc of the paper (Section 3 intro, Fig. 2): workspace trajectory -> platform and arm references.

A trajectory gives, as pure functions of time t [s] on [0, duration]:

- the planar path of the wheel-axle midpoint G in `odom`, (x_G(t), y_G(t)) [m], C3-smooth;
- the end-effector (EE) target p_des(t) [m], C2-smooth, in one of three frames (see :class:`EeFrame`).

Redundancy resolution (the paper does not state its own): the platform follows the given planar path
with its heading along the path's tangent, phi_r = atan2(y_G', x_G'), so that the reference is a
trajectory of the unicycle (eq. 14) with v_r = |G'| and w_r = phi_r'; the pose of C is
(x_r, y_r) = G + d [cos phi_r, sin phi_r]. The arm reference is the closed-form inverse kinematics
(:func:`mm_description.kinematics.arm_ik`) of the EE target expressed in the *reference* platform
frame, q_r_des = IK(R(phi_r)^T (p_des - C_r)); its derivatives come from the arm Jacobian J_r (in
`base_link`): q_r_des_dot = J_r^-1 p_b_dot, q_r_des_ddot = J_r^-1 (p_b_ddot - J_r_dot q_r_des_dot),
where p_b = R(phi_r)^T (p_des - C_r) carries the platform's contribution (its translation and
rotation). All of it is exact and analytic; the tests check it against finite differences.

:meth:`Trajectory.validate` checks v_r > 0 (eq. 17 needs it; a cusp is a heading jump), the arm's reach
and non-singular IK along the whole trajectory. Trajectories are read from files by
:mod:`mm_control.trajectory_file`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import NamedTuple

import numpy as np
from mm_description import kinematics as kin
from mm_description.errors import ConfigError, UnreachableError
from mm_description.params import RobotParams
from numpy.typing import NDArray

from mm_control.reference import ArmReference, PlatformReference, Reference, wrap_angle
from mm_control.signals import SampledSignal, Signal

Array = NDArray[np.float64]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

#: Limits of validation.
V_R_MIN = 1e-3  #: smallest accepted reference speed v_r [m/s] ("v_r > 0", eq. 17, with a margin)
HEADING_JUMP_MAX = 0.1  #: largest mismatch between phi_r steps and the integrated w_r [rad] (a cusp: v_r = 0)
RHO_MIN = 0.01  #: smallest horizontal distance of the EE from the joint-1 axis [m] (q1 undefined at 0)
SIN_Q3_MIN = math.sin(math.radians(3.0))  #: |sin q3| below this: the elbow is stretched (singular)
CHECK_STEP = 0.01  #: time step at which a trajectory is checked [s]


class EeFrame(Enum):
    """Frame of the end-effector target in a trajectory file.

    ODOM: p_des = (x, y, z) in `odom` [m]. PLATFORM: (x, y, z) in the *reference* platform frame
    (`base_link` at (x_r, y_r, phi_r)) [m]. CYLINDRICAL: (azimuth [rad], radius [m], z [m]) about the
    vertical through C in the reference platform frame: the azimuth is q1, radius and z fix q2, q3.
    """

    ODOM = "odom"
    PLATFORM = "platform"
    CYLINDRICAL = "cylindrical"


EE_COMPONENTS: dict[EeFrame, tuple[str, str, str]] = {
    EeFrame.ODOM: ("x", "y", "z"),
    EeFrame.PLATFORM: ("x", "y", "z"),
    EeFrame.CYLINDRICAL: ("azimuth", "radius", "z"),
}


@dataclass(frozen=True, kw_only=True)
class InitialConditions:
    """How the run starts relative to the reference at t = 0 (the paper's arm starts off its reference).

    `platform_error`: q_v_r(0) - q_v(0) in `odom` [m, m, rad]. `platform_velocity`: V(0) [m/s, rad/s].
    `arm_error`: e(0) = q_r_des(0) - q_r(0) [rad] (eq. 22's e). `arm_velocity`: q_r_dot(0) [rad/s].
    """

    platform_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    platform_velocity: tuple[float, float] = (0.0, 0.0)
    arm_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arm_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)


#: The initial errors a study may set per component: ``<name>[i]`` (a study's ``trajectory.initial_state.<name>[i]``).
INITIAL_ERRORS = ("platform_error", "arm_error")
_INITIAL_KEY = re.compile(r"^(platform_error|arm_error)\[([0-2])\]$")


def initial_error_key(key: str) -> tuple[str, int] | None:
    """(name, index) of an initial-error key such as ``arm_error[2]``, or None when it is not one."""
    m = _INITIAL_KEY.match(key)
    return None if m is None else (m.group(1), int(m.group(2)))


def arm_drift(q_r: Sequence[float], q_r_dot: Sequence[float], params: RobotParams) -> Vec3:
    """J_r_dot q_r_dot: the EE acceleration in `base_link` at zero joint acceleration [m/s^2]."""
    q1, q2, q3 = q_r
    d1, d2, d3 = q_r_dot
    L2, L3 = params.L2, params.L3
    d23 = d2 + d3
    c1, s1 = math.cos(q1), math.sin(q1)
    c2, s2, c23, s23 = math.cos(q2), math.sin(q2), math.cos(q2 + q3), math.sin(q2 + q3)
    rho = L2 * c2 + L3 * c23
    rho_dot = -L2 * s2 * d2 - L3 * s23 * d23
    rho_dd0 = -L2 * c2 * d2**2 - L3 * c23 * d23**2
    h_dd0 = -L2 * s2 * d2**2 - L3 * s23 * d23**2
    return (
        rho_dd0 * c1 - 2.0 * rho_dot * s1 * d1 - rho * c1 * d1**2,
        rho_dd0 * s1 + 2.0 * rho_dot * c1 * d1 - rho * s1 * d1**2,
        h_dd0,
    )


# Plane vectors are (x, y) tuples of floats. R(phi) rotates by phi; Omega = R(+90 deg), so
# d/dt R(phi) = phi_dot Omega R(phi) and Omega (x, y) = (-y, x).


def _rotate(c: float, s: float, x: float, y: float) -> Vec2:
    """R(phi) (x, y) for c = cos phi, s = sin phi (R(phi)^T: pass -s)."""
    return c * x - s * y, s * x + c * y



class _PlatformPoint(NamedTuple):
    """The platform reference at one instant, before wrapping (see :class:`PlatformReference`), and the
    position of C with its derivatives in `odom` [m, m/s, m/s^2]."""

    phi_r: float
    v_r: float
    w_r: float
    v_r_dot: float
    w_r_dot: float
    C: Vec2
    C_dot: Vec2
    C_ddot: Vec2

    def reference(self, phi_r: float) -> PlatformReference:
        return PlatformReference(x_r=self.C[0], y_r=self.C[1], phi_r=phi_r, v_r=self.v_r, w_r=self.w_r,
                                 v_r_dot=self.v_r_dot, w_r_dot=self.w_r_dot)


@dataclass(frozen=True, kw_only=True)
class Trajectory:
    """A validated workspace trajectory and its Reference bloc (:func:`mm_control.trajectory_file.load_trajectory`).

    `name`, `source` (file), `duration` [s], `params` (the robot), `elbow` (IK branch), the platform
    path signals `path_x`, `path_y` (of G in `odom`) [m], the EE signals `ee` in frame `ee_frame`,
    and the `initial` conditions of a run.

    The Reference bloc is evaluated every control tick, so it works on plain floats (3-vectors as
    tuples) and builds arrays only for its outputs.
    """

    name: str
    source: str
    duration: float
    params: RobotParams
    elbow: kin.Elbow
    path_x: Signal | SampledSignal
    path_y: Signal | SampledSignal
    ee_frame: EeFrame
    ee: tuple[Signal | SampledSignal, Signal | SampledSignal, Signal | SampledSignal]
    initial: InitialConditions = field(default_factory=InitialConditions)
    description: str = ""

    def with_initial_errors(self, errors: Mapping[str, float]) -> Trajectory:
        """This trajectory with components of its initial errors replaced: `errors` maps ``platform_error[i]``
        ([m, m, rad]) and ``arm_error[i]`` ([rad]) to values; ValueError naming a key that is neither."""
        values = {name: list(getattr(self.initial, name)) for name in INITIAL_ERRORS}
        for key, value in errors.items():
            parsed = initial_error_key(key)
            if parsed is None:
                raise ValueError(f"initial error {key!r}; allowed: platform_error[i] or arm_error[i], i in 0..2")
            values[parsed[0]][parsed[1]] = float(value)
        initial = replace(self.initial, **{name: tuple(v) for name, v in values.items()})
        return replace(self, initial=initial)

    # -- platform ------------------------------------------------------------------------------

    def _platform(self, t: float) -> _PlatformPoint:
        """The platform reference and C_r, C_r_dot, C_r_ddot in `odom` at `t` [s]."""
        x0, x1, x2, x3 = self.path_x.derivatives(t)
        y0, y1, y2, y3 = self.path_y.derivatives(t)
        v = math.hypot(x1, y1)
        if not v > 0.0:
            raise ConfigError("v_r", v, f"> 0 at t = {t} s (eq. 17)", source=self.source)
        phi = math.atan2(y1, x1)
        w = (x1 * y2 - y1 * x2) / v**2
        v_dot = (x1 * x2 + y1 * y2) / v
        w_dot = (x1 * y3 - y1 * x3) / v**2 - 2.0 * w * v_dot / v
        ux, uy = math.cos(phi), math.sin(phi)  # u: the heading
        nx, ny = -uy, ux  # n = Omega u
        d = self.params.d
        C = (x0 + d * ux, y0 + d * uy)
        C_dot = (x1 + d * w * nx, y1 + d * w * ny)
        C_ddot = (x2 + d * (w_dot * nx - w * w * ux), y2 + d * (w_dot * ny - w * w * uy))
        return _PlatformPoint(phi, v, w, v_dot, w_dot, C, C_dot, C_ddot)

    def platform_reference(self, t: float) -> PlatformReference:
        """x_r, y_r, phi_r, v_r, w_r, v_r_dot, w_r_dot at `t` [s]."""
        P = self._platform(t)
        return P.reference(P.phi_r)

    # -- end effector ----------------------------------------------------------------------------

    def _ee_base(self, t: float, phi: float, w: float, w_dot: float, C: Vec2, C_dot: Vec2,
                 C_ddot: Vec2) -> tuple[Vec3, Vec3, Vec3, Vec3, Vec3, Vec3]:
        """EE target in `odom` and in the reference platform frame, with derivatives."""
        a, b, c = (s.derivatives(t) for s in self.ee)
        if self.ee_frame is EeFrame.ODOM:
            p, p_dot, p_ddot = (a[0], b[0], c[0]), (a[1], b[1], c[1]), (a[2], b[2], c[2])
            return p, p_dot, p_ddot, *self._to_base(p, p_dot, p_ddot, phi, w, w_dot, C, C_dot, C_ddot)
        if self.ee_frame is EeFrame.PLATFORM:
            pb, pb_dot, pb_ddot = (a[0], b[0], c[0]), (a[1], b[1], c[1]), (a[2], b[2], c[2])
        else:  # cylindrical: azimuth a, radius b, height c
            ca, sa = math.cos(a[0]), math.sin(a[0])
            rho, rho1, rho2 = b[0], b[1], b[2]
            az1, az2 = a[1], a[2]
            pb = (rho * ca, rho * sa, c[0])
            pb_dot = (rho1 * ca - rho * sa * az1, rho1 * sa + rho * ca * az1, c[1])
            pb_ddot = (
                rho2 * ca - 2.0 * rho1 * sa * az1 - rho * ca * az1**2 - rho * sa * az2,
                rho2 * sa + 2.0 * rho1 * ca * az1 - rho * sa * az1**2 + rho * ca * az2,
                c[2],
            )
        cphi, sphi = math.cos(phi), math.sin(phi)
        Rq = _rotate(cphi, sphi, pb[0], pb[1])
        Rq1 = _rotate(cphi, sphi, pb_dot[0], pb_dot[1])
        Rq2 = _rotate(cphi, sphi, pb_ddot[0], pb_ddot[1])
        # p = C + R q; p' = C' + R q' + w Omega R q; p'' = C'' + R q'' + 2 w Omega R q' + w' Omega R q - w^2 R q
        p = (C[0] + Rq[0], C[1] + Rq[1], pb[2])
        p_dot = (C_dot[0] + Rq1[0] + w * -Rq[1], C_dot[1] + Rq1[1] + w * Rq[0], pb_dot[2])
        p_ddot = (
            C_ddot[0] + Rq2[0] + 2.0 * w * -Rq1[1] + w_dot * -Rq[1] - w * w * Rq[0],
            C_ddot[1] + Rq2[1] + 2.0 * w * Rq1[0] + w_dot * Rq[0] - w * w * Rq[1],
            pb_ddot[2],
        )
        return p, p_dot, p_ddot, pb, pb_dot, pb_ddot

    @staticmethod
    def _to_base(p: Vec3, p_dot: Vec3, p_ddot: Vec3, phi: float, w: float, w_dot: float, C: Vec2,
                 C_dot: Vec2, C_ddot: Vec2) -> tuple[Vec3, Vec3, Vec3]:
        """p_b = R^T (p - C) and its derivatives (d/dt R^T = -w Omega R^T)."""
        cphi, sphi = math.cos(phi), math.sin(phi)
        q = _rotate(cphi, -sphi, p[0] - C[0], p[1] - C[1])
        RTd1 = _rotate(cphi, -sphi, p_dot[0] - C_dot[0], p_dot[1] - C_dot[1])
        RTd2 = _rotate(cphi, -sphi, p_ddot[0] - C_ddot[0], p_ddot[1] - C_ddot[1])
        # q' = R^T delta' - w Omega q; q'' = R^T delta'' - w Omega R^T delta' - w' Omega q - w Omega q'
        q1 = (RTd1[0] - w * -q[1], RTd1[1] - w * q[0])
        q2 = (RTd2[0] - w * -RTd1[1] - w_dot * -q[1] - w * -q1[1],
              RTd2[1] - w * RTd1[0] - w_dot * q[0] - w * q1[0])
        return (q[0], q[1], p[2]), (q1[0], q1[1], p_dot[2]), (q2[0], q2[1], p_ddot[2])

    # -- the Reference bloc ------------------------------------------------------------------------

    def reference(self, t: float) -> Reference:
        """Platform and arm references and the EE target at time `t` [s] (validated on [0, duration]).

        Raises UnreachableError if the EE target at `t` is out of the arm's reach (cannot happen on
        [0, duration] for a trajectory returned by :func:`mm_control.trajectory_file.load_trajectory`).
        """
        P = self._platform(t)
        p, p_dot, p_ddot, pb, pb_dot, pb_ddot = self._ee_base(t, P.phi_r, P.w_r, P.w_r_dot, P.C, P.C_dot,
                                                             P.C_ddot)
        q_r = kin.arm_ik(pb, self.params, elbow=self.elbow).tolist()
        q_r_dot = kin.arm_jacobian_solve(q_r, pb_dot, self.params)  # J_r^-1 p_b_dot
        drift = arm_drift(q_r, q_r_dot, self.params)
        q_r_ddot = kin.arm_jacobian_solve(  # J_r^-1 (p_b_ddot - J_r_dot q_r_dot)
            q_r, (pb_ddot[0] - drift[0], pb_ddot[1] - drift[1], pb_ddot[2] - drift[2]), self.params)
        arm = ArmReference(q_r_des=np.array(q_r), q_r_des_dot=np.array(q_r_dot), q_r_des_ddot=np.array(q_r_ddot))
        return Reference(t=t, platform=P.reference(wrap_angle(P.phi_r)), arm=arm, p_des=np.array(p),
                         p_des_dot=np.array(p_dot), p_des_ddot=np.array(p_ddot))

    def initial_state(self) -> tuple[Array, Array]:
        """(q(0), nu(0)) of a run: q = [x, y, phi, q1, q2, q3] [m, rad], nu = [v, w, q1_dot, q2_dot, q3_dot].

        q(0) = reference(0) - the initial errors (:class:`InitialConditions`).
        """
        ref = self.reference(0.0)
        q_v = ref.platform.q_v_r - np.asarray(self.initial.platform_error)
        q_r = ref.arm.q_r_des - np.asarray(self.initial.arm_error)
        nu = np.concatenate([self.initial.platform_velocity, self.initial.arm_velocity])
        return np.concatenate([q_v, q_r]), nu.astype(float)

    def sample(self, step: float = CHECK_STEP) -> list[Reference]:
        """References on [0, duration] every `step` [s] (the last one at `duration`)."""
        n = max(1, int(math.ceil(self.duration / step - 1e-9)))
        return [self.reference(min(self.duration, k * step)) for k in range(n + 1)]

    # -- validation ------------------------------------------------------------------------------

    def validate(self, *, step: float = CHECK_STEP) -> None:
        """Check v_r > 0, reach and non-singular IK every `step` [s] on [0, duration]; raise ConfigError."""
        reach = self.params.arm_reach
        n = max(1, int(math.ceil(self.duration / step - 1e-9)))
        previous: tuple[float, float, float] | None = None
        for k in range(n + 1):
            t = min(self.duration, k * step)
            ref = self._platform(t)
            if not ref.v_r >= V_R_MIN:
                raise ConfigError("platform", f"v_r = {ref.v_r:.6g} m/s at t = {t:.4g} s",
                                  f"v_r > 0 for all t (eq. 17 needs a nonzero reference speed; >= {V_R_MIN} m/s)",
                                  source=self.source)
            if previous is not None:
                t_prev, phi_prev, w_prev = previous
                mismatch = abs(wrap_angle(ref.phi_r - phi_prev - 0.5 * (t - t_prev) * (ref.w_r + w_prev)))
                if mismatch > HEADING_JUMP_MAX:
                    raise ConfigError("platform", f"heading jumps by {mismatch:.3g} rad between t = {t_prev:.4g} s "
                                      f"and t = {t:.4g} s (the path reverses: v_r passes through 0)",
                                      "v_r > 0 for all t (eq. 17 needs a nonzero reference speed)", source=self.source)
            previous = (t, ref.phi_r, ref.w_r)
            p, _, _, pb, _, _ = self._ee_base(t, ref.phi_r, ref.w_r, ref.w_r_dot, ref.C, ref.C_dot, ref.C_ddot)
            if not all(map(math.isfinite, p)):
                raise ConfigError("end_effector", f"{list(p)} at t = {t:.4g} s", "finite", source=self.source)
            try:
                q_r = kin.arm_ik(pb, self.params, elbow=self.elbow)
            except UnreachableError:
                dist = math.hypot(math.hypot(pb[0], pb[1]), pb[2] - self.params.mount_height - self.params.L1)
                raise ConfigError(
                    "end_effector",
                    f"target {np.round(p, 4).tolist()} in odom at t = {t:.4g} s, {dist:.4f} m from the shoulder",
                    f"within the arm's reach: distance from joint 2 in [{reach[0]:.4f}, {reach[1]:.4f}] m",
                    source=self.source) from None
            rho = math.hypot(pb[0], pb[1])
            if rho < RHO_MIN:
                raise ConfigError("end_effector",
                                  f"horizontal distance {rho:.4f} m from the joint-1 axis at t = {t:.4g} s",
                                  f">= {RHO_MIN} m (q1 is undefined on the axis)", source=self.source)
            if abs(math.sin(q_r[2])) < SIN_Q3_MIN:
                raise ConfigError("end_effector", f"q3 = {math.degrees(q_r[2]):.2f} deg at t = {t:.4g} s",
                                  f"|sin q3| >= {SIN_Q3_MIN:.4f} (stretched elbow is singular)", source=self.source)
