"""The microcontrollers of :mod:`mm_sim.hardware` (encoders, servo positions, velocity estimate, dead reckoning)
for N robots at once, each with its own robot and sensor settings; arrays with the sample on axis 0.

The same equations elementwise as :class:`mm_sim.hardware.Microcontrollers` (the scalar form the bridge's hot
path uses; src/mm_sim/test/test_batched_hardware.py holds the two equal).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mm_description.params import RobotParams
from mm_sim.config import OdometrySource, SensorConfig, VelocityEstimate

Array = NDArray[np.float64]


@dataclass
class BatchTruth:
    """The plants' state (N, .): q (6), V (2), q_r_dot (3), wheel angles and rates (2), motor torques (5)."""

    q: Array
    V: Array
    q_r_dot: Array
    wheel_angles: Array
    wheel_rates: Array
    tau_motor: Array


@dataclass
class BatchMeasurement:
    """:class:`mm_sim.hardware.Measurement` over a batch (N, .)."""

    wheel_angles: Array
    wheel_rates: Array
    q_r: Array
    q_r_dot: Array
    odom_pose: Array
    odom_twist: Array


class BatchMicrocontrollers:
    """Quantization, velocity estimation and dead reckoning of N runs (sample i: `params[i]`, `configs[i]`);
    `dt`: the control period [s], common to the batch. :meth:`reset` with the initial truth, then :meth:`sample`
    once per tick."""

    def __init__(self, params: Sequence[RobotParams], configs: Sequence[SensorConfig], *, dt: float) -> None:
        self.dt = float(dt)
        two_pi = 2.0 * math.pi
        self._wheel_count = np.array([two_pi / c.wheel_counts_per_rev if c.wheel_counts_per_rev else 0.0
                                      for c in configs])[:, None]
        self._servo_count = np.array([two_pi / c.servo_counts_per_rev if c.servo_counts_per_rev else 0.0
                                      for c in configs])[:, None]
        self._exact_velocity = np.array([c.velocity is VelocityEstimate.EXACT for c in configs])[:, None]
        self._encoder_odometry = np.array([c.odometry is OdometrySource.ENCODERS for c in configs])[:, None]
        self._a = np.array([self.dt / (c.velocity_filter_tau_s + self.dt) for c in configs])[:, None]
        self._r = np.array([p.r for p in params])
        self._L = np.array([p.L for p in params])
        self._d = np.array([p.d for p in params])
        n = len(params)
        self._joint_y = np.zeros((n, 5))
        self._twist_y = np.zeros((n, 2))
        self._prev_angles = np.zeros((n, 5))
        self._prev_wheels = np.zeros((n, 2))
        self._G = np.zeros((n, 2))
        self._phi = np.zeros(n)

    @staticmethod
    def _quantize(x: Array, count: Array, rounding: np.ufunc) -> Array:
        safe = np.where(count > 0.0, count, 1.0)
        return np.where(count > 0.0, rounding(x / safe) * safe, x)

    def _wheels(self, theta: Array) -> Array:
        """Reported wheel angles: floor(theta / count) counts [rad] (exact where the count is 0)."""
        return self._quantize(theta, self._wheel_count, np.floor)

    def _servos(self, q_r: Array) -> Array:
        """Reported arm angles: the nearest count, half to even as Python's round [rad]."""
        return self._quantize(q_r, self._servo_count, np.rint)

    def reset(self, truth: BatchTruth) -> None:
        wheels = self._wheels(truth.wheel_angles)
        self._prev_wheels = wheels
        self._prev_angles = np.concatenate((wheels, self._servos(truth.q[:, 3:])), axis=1)
        self._joint_y[:] = 0.0
        self._twist_y[:] = 0.0
        phi = truth.q[:, 2].copy()
        self._phi = phi
        self._G = np.column_stack((truth.q[:, 0] - self._d * np.cos(phi), truth.q[:, 1] - self._d * np.sin(phi)))

    def sample(self, truth: BatchTruth) -> BatchMeasurement:
        wheels = self._wheels(truth.wheel_angles)
        q_r = self._servos(truth.q[:, 3:])
        angles = np.concatenate((wheels, q_r), axis=1)
        dt = self.dt
        self._joint_y = self._joint_y + self._a * ((angles - self._prev_angles) / dt - self._joint_y)
        rates = np.where(self._exact_velocity, np.concatenate((truth.wheel_rates, truth.q_r_dot), axis=1),
                         self._joint_y)
        self._prev_angles = angles
        r, L, d = self._r, self._L, self._d
        d_R, d_L = wheels[:, 0] - self._prev_wheels[:, 0], wheels[:, 1] - self._prev_wheels[:, 1]
        ds = 0.5 * r * (d_R + d_L)
        dphi = r * (d_R - d_L) / (2.0 * L)
        mid = self._phi + 0.5 * dphi
        G = np.column_stack((self._G[:, 0] + ds * np.cos(mid), self._G[:, 1] + ds * np.sin(mid)))
        phi = self._phi + dphi
        encoders = self._encoder_odometry[:, 0]
        self._G = np.where(encoders[:, None], G, self._G)
        self._phi = np.where(encoders, phi, self._phi)
        c, s = np.cos(phi), np.sin(phi)
        pose = np.column_stack((G[:, 0] + d * c, G[:, 1] + d * s, phi))
        twist = np.column_stack((ds / dt, dphi / dt))
        self._twist_y = np.where(encoders[:, None] & ~self._exact_velocity,
                                 self._twist_y + self._a * (twist - self._twist_y), self._twist_y)
        twist = np.where(self._exact_velocity, twist, self._twist_y)
        self._prev_wheels = wheels
        return BatchMeasurement(wheel_angles=wheels, wheel_rates=rates[:, :2], q_r=q_r, q_r_dot=rates[:, 2:],
                                odom_pose=np.where(encoders[:, None], pose, truth.q[:, :3]),
                                odom_twist=np.where(encoders[:, None], twist, truth.V))
