"""Is the control rate fast enough for the arm law? (issue 4, the sampled-loop finding)

The arm law of eq. 28-32 contains the damping term -K_dr r on the sliding variable r; with the
inertia M22 the closed velocity loop has the modes M22^-1 K_dr (rates [1/s]). A sampled loop with
one tick of delay is only stable when every mode rate lambda times the control period is below 1,
i.e. control_rate_hz > max lambda. M22 depends on q2, q3 (not on q1), so the rate is maximised
over a grid of the arm's joint range. With Table I inertias and no armature the fastest mode is
about 1600-1900 1/s (link 1 spinning with links 2, 3 folded up); the servos' reflected rotor
inertia (4e-3 kg m^2) brings it to about 120 1/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mm_description.dynamics import Model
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
    K = np.asarray(K_dr, dtype=float)
    if K.shape != (3,) or not np.isfinite(K).all() or (K <= 0.0).any():
        raise ConfigError("K_dr", list(K_dr), "three finite values > 0")
    model = Model(params, armature=armature)
    worst = 0.0
    for q2 in np.linspace(-math.pi / 2.0, 0.8 * math.pi, grid):
        for q3 in np.linspace(-0.8 * math.pi, 0.8 * math.pi, grid):
            M22 = model.terms(np.array([0.0, 0.0, 0.0, 0.0, q2, q3]), np.zeros(6)).M22
            worst = max(worst, float(np.linalg.eigvals(np.linalg.solve(M22, np.diag(K))).real.max()))
    return worst


def control_rate_warning(control_rate_hz: float, params: RobotParams, *, armature: bool,
                         K_dr: Sequence[float] = K_DR_PAPER) -> str | None:
    """A warning text when `control_rate_hz` [Hz] is below the arm's fastest mode rate, else None."""
    rate = arm_mode_rate(params, armature=armature, K_dr=K_dr)
    if rate / control_rate_hz < 1.0:
        return None
    return (f"control rate {control_rate_hz:g} Hz is too slow for the arm law: the fastest mode of "
            f"M22^-1 K_dr is {rate:.0f} 1/s (armature {'on' if armature else 'off'}), and a sampled loop "
            f"with one tick of delay needs rate x period < 1, i.e. more than {rate:.0f} Hz")
