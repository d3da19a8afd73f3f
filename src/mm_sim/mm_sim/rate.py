"""Is the control rate fast enough for the arm law? (the sampled-loop finding)

The arm law of eq. 28-32 contains the damping term -K_dr r on the sliding variable r; with the
inertia M22 the closed velocity loop has the modes M22^-1 K_dr (rates [1/s]). A sampled loop with
one tick of delay is only stable when every mode rate lambda times the control period is below 1,
i.e. control_rate_hz > max lambda. M22 depends on q2, q3 (not on q1), so the rate is maximised
over a grid of the arm's joint range. With Table I inertias and no armature the fastest mode is
about 1600-1900 1/s (link 1 spinning with links 2, 3 folded up); the servos' reflected rotor
inertia (4e-3 kg m^2) brings it to about 120 1/s.

A voltage drive (:class:`mm_sim.config.Drive`) adds the motors' back-EMF damping B = T_s / omega_0 inside
the plant, between two ticks. :func:`sampled_arm_radius` then takes the exact discrete loop: over one
period dt the arm's velocity obeys M22 w' = -B w + tau, tau = -K_dr w held from one tick earlier, so
w_{k+1} = A w_k - G w_{k-1} with A = expm(-M22^-1 B dt), G = (M22^-1 B)^-1 (I - A) M22^-1 K_dr; it is
stable when the spectral radius of [[A, -G], [I, 0]] is below 1. With B = 0 that is max lambda dt < 1.

The functions that compute a rate import M22's Pinocchio model (:func:`mm_description.arm_modes.arm_inertias`)
when called, so the bridge's parameter schema (:mod:`mm_sim.bridge_config`), which reads :data:`K_DR_PAPER`, loads
no Pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mm_description.errors import ConfigError
from mm_description.params import RobotParams

#: The paper's K_dr (Section 5).
K_DR_PAPER: tuple[float, float, float] = (0.5, 0.1, 0.1)


def arm_mode_rate(params: RobotParams, *, armature: bool, K_dr: Sequence[float] = K_DR_PAPER,
                  grid: int = 9) -> float:
    """Largest eigenvalue of M22(q2, q3)^-1 K_dr over a `grid` x `grid` sampling of the joint range [1/s].

    `K_dr`: the diagonal of K_dr [N m s/rad]. q2 in [-pi/2, 0.8 pi], q3 in [-0.8 pi, 0.8 pi] (the
    URDF limits).
    """
    from mm_description.arm_modes import arm_inertias, arm_mode_rates  # noqa: PLC0415 - Pinocchio (module docstring)

    K = np.asarray(K_dr, dtype=float)
    if K.shape != (3,) or not np.isfinite(K).all() or (K <= 0.0).any():
        raise ConfigError("K_dr", list(K_dr), "three finite values > 0")
    return max(0.0, *(float(arm_mode_rates(M22, np.diag(K))[-1])
                      for M22 in arm_inertias(params, armature=armature, grid=grid)))


def control_rate_warning(control_rate_hz: float, params: RobotParams, *, armature: bool,
                         K_dr: Sequence[float] = K_DR_PAPER, voltage_drive: bool = False) -> str | None:
    """A warning text when `control_rate_hz` [Hz] is too slow for the arm law, else None.

    Torque drive: below the arm's fastest mode rate. Voltage drive: the sampled loop with the back-EMF
    damping (:func:`sampled_arm_radius`) has a spectral radius of 1 or more."""
    if voltage_drive:
        radius = sampled_arm_radius(control_rate_hz, params, armature=armature, K_dr=K_dr,
                                    damping=back_emf_damping(params))
        if radius < 1.0:
            return None
        lowest = lowest_control_rate(params, armature=armature, K_dr=K_dr, damping=back_emf_damping(params))
        return (f"control rate {control_rate_hz:g} Hz is too slow for the arm law on a voltage drive: the "
                f"sampled loop's spectral radius is {radius:.3f} (>= 1); it needs more than {lowest:.0f} Hz")
    rate = arm_mode_rate(params, armature=armature, K_dr=K_dr)
    if rate / control_rate_hz < 1.0:
        return None
    return (f"control rate {control_rate_hz:g} Hz is too slow for the arm law: the fastest mode of "
            f"M22^-1 K_dr is {rate:.0f} 1/s (armature {'on' if armature else 'off'}), and a sampled loop "
            f"with one tick of delay needs rate x period < 1, i.e. more than {rate:.0f} Hz")


def back_emf_damping(params: RobotParams) -> float:
    """T_s / omega_0 of an MX-64T on a voltage drive [N m s/rad] (stall torque over no-load speed)."""
    return params.servo_torque_limit / params.servo_speed_limit


def sampled_arm_radius(control_rate_hz: float, params: RobotParams, *, armature: bool,
                       K_dr: Sequence[float] = K_DR_PAPER, damping: float = 0.0, grid: int = 9) -> float:
    """Largest spectral radius of the sampled arm velocity loop (module docstring) over the joint range [-].

    `damping`: the drive's B on each servo [N m s/rad] (0: torque drive). Below 1: the loop is stable.
    """
    from scipy.linalg import expm  # noqa: PLC0415 - 0.2 s to import; every `mm` command imports this module

    from mm_description.arm_modes import arm_inertias  # noqa: PLC0415 - Pinocchio (module docstring)

    K = np.diag(np.asarray(K_dr, dtype=float))
    dt = 1.0 / float(control_rate_hz)
    worst = 0.0
    for M22 in arm_inertias(params, armature=armature, grid=grid):
        Minv = np.linalg.inv(M22)
        if damping > 0.0:
            F = Minv @ (damping * np.eye(3))
            A = expm(-F * dt)
            G = np.linalg.solve(F, np.eye(3) - A) @ Minv @ K
        else:
            A, G = np.eye(3), dt * Minv @ K
        companion = np.block([[A, -G], [np.eye(3), np.zeros((3, 3))]])
        worst = max(worst, float(np.abs(np.linalg.eigvals(companion)).max()))
    return worst


def lowest_control_rate(params: RobotParams, *, armature: bool, K_dr: Sequence[float] = K_DR_PAPER,
                        damping: float = 0.0, low: float = 1.0, high: float = 100_000.0) -> float:
    """The control rate [Hz] at which :func:`sampled_arm_radius` reaches 1 (bisection to 0.1 %)."""
    if sampled_arm_radius(high, params, armature=armature, K_dr=K_dr, damping=damping) >= 1.0:
        return math.inf
    if sampled_arm_radius(low, params, armature=armature, K_dr=K_dr, damping=damping) < 1.0:
        return low
    while high / low > 1.001:
        mid = math.sqrt(low * high)
        if sampled_arm_radius(mid, params, armature=armature, K_dr=K_dr, damping=damping) < 1.0:
            high = mid
        else:
            low = mid
    return high
