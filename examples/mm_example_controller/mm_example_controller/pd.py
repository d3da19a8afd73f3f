"""The PD joint law, without ROS: tau = Kp (q_des - q) + Kd (q_des_dot - q_dot), per joint.

Angles [rad], rates [rad/s], gains Kp [N m/rad] and Kd [N m s/rad], torques [N m]; plain floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def check_gains(name: str, gains: Sequence[float], joints: int) -> list[float]:
    """`gains` as floats; ValueError naming `name` unless there are `joints` of them, each finite and >= 0."""
    values = [float(g) for g in gains]
    if len(values) != joints or not all(math.isfinite(g) and g >= 0.0 for g in values):
        raise ValueError(f"parameter {name} = {values} is invalid; allowed: {joints} finite values >= 0")
    return values


def pd_torque(q: Sequence[float], q_dot: Sequence[float], q_des: Sequence[float], q_des_dot: Sequence[float],
              kp: Sequence[float], kd: Sequence[float]) -> list[float]:
    """The joint torques [N m] of the PD law for angles `q`, rates `q_dot` and their desired values."""
    return [p * (qd - x) + d * (vd - v) for x, v, qd, vd, p, d in zip(q, q_dot, q_des, q_des_dot, kp, kd, strict=True)]
