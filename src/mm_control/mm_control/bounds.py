"""The steady errors that friction the laws do not model leaves under the paper's gains (pure: no ROS).

Platform (eq. 17 and eq. 25, on a path with constant v_r > 0 and w_r = 0). A resisting force F_v [N] along the
heading is balanced, once the robot moves steadily at v = v_r, by the velocity feedback alone:
K_dv,11 (v_des - v) = F_v, and eq. 17 gives v_des - v_r = k_x x~ (x~ the longitudinal error, e_phi = 0); so

    x~ = F_v / (K_dv,11 k_x),   F_v = (2 / r) (tau_c + b v_r / r)

for a Coulomb torque tau_c [N m] and a viscous coefficient b [N m s/rad] at each wheel (both wheels turn at
v_r / r), plus rolling resistance c_rr m g on a robot of mass m. The paper's wheels always roll forward on its
trajectory, so this lag is present through the run. A command scale s (the hardware's factor between the law's
torque and the driver's) multiplies K_dv: x~ = F_v / (s K_dv,11 k_x); likewise K_dr for the arm.

Arm (eq. 32, a joint moving at a constant rate q_dot, the sign of its friction fixed). The law's feedback is
-K_dr r with r = e_dot + K e (eq. 22): in steady motion e_dot = 0 and K_dr,i K_i e_i balances the friction,

    e_i = (tau_c,i + b_i |q_dot_i|) / (K_dr,i K_i)

for diagonal gains. Where a joint stops or reverses, the friction (and so the error) changes sign: over a
trajectory the RMSE is below this moving-joint error, so for the arm the figure bounds the error while moving,
not the RMSE.

:func:`largest_friction` inverts both: the friction under which the steady error stays within a given error
(e.g. a Table II figure). docs/findings.md holds the figures (finding 20); tests/test_friction_bounds.py checks
the formulas against runs of the exact-model plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from mm_control.gains import ArmGains, KinematicGains, PlatformGains
from mm_description.params import GRAVITY


def wheel_force(tau_c: float, b: float, v_r: float, r: float) -> float:
    """F_v [N]: the force along the heading that Coulomb `tau_c` [N m] and viscous `b` [N m s/rad] friction at
    each of two wheels of radius `r` [m] exert at the forward speed `v_r` [m/s] > 0."""
    return 2.0 / r * (tau_c + b * v_r / r)


def rolling_force(c_rr: float, mass: float, g: float = GRAVITY) -> float:
    """F_v [N]: rolling resistance c_rr m g of a robot of `mass` [kg] with the coefficient `c_rr` (dimensionless)."""
    return float(c_rr) * float(mass) * float(g)


def platform_lag(F_v: float, platform: PlatformGains, kinematic: KinematicGains, command_scale: float = 1.0
                 ) -> float:
    """x~ [m]: the steady longitudinal error eq. 17 and 25 leave against the resisting force `F_v` [N], the wheels'
    torque commands multiplied by `command_scale` on their way to the motors."""
    return F_v / (command_scale * float(platform.K_dv[0][0]) * kinematic.kx)


def arm_lag(tau: Sequence[float], arm: ArmGains, command_scale: float = 1.0) -> tuple[float, ...]:
    """e [rad] per joint: the steady error of eq. 32 against the friction torques `tau` [N m] of joints
    moving at a constant rate (K and K_dr diagonal), the commands multiplied by `command_scale`."""
    return tuple(float(t) / (command_scale * float(arm.K_dr[i][i]) * float(arm.K[i][i])) for i, t in enumerate(tau))


def largest_friction(error_x: float, platform: PlatformGains, kinematic: KinematicGains, *,
                     arm_errors: Sequence[float] = (), arm: ArmGains | None = None) -> dict[str, float]:
    """The friction each error allows at most: ``F_v`` [N] for the platform's `error_x` [m] (x~ of eq. 17), and
    ``tau_i`` [N m] per joint for `arm_errors` [rad] (with `arm`)."""
    if not (math.isfinite(error_x) and error_x >= 0.0):
        raise ValueError(f"error_x = {error_x!r}; allowed: a finite error >= 0 [m]")
    out = {"F_v": error_x * float(platform.K_dv[0][0]) * kinematic.kx}
    if arm_errors:
        if arm is None:
            raise ValueError("arm_errors need the arm's gains (arm)")
        for i, e in enumerate(arm_errors):
            out[f"tau_{i + 1}"] = float(e) * float(arm.K_dr[i][i]) * float(arm.K[i][i])
    return out
