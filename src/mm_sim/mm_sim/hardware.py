"""The sensors as the ATmega32 microcontrollers see them (paper Section 5).

- Wheel encoders (E4P-100 at the motor shaft, 100 CPR x 4 quadrature, 30:1 gear: 12000 counts per
  wheel revolution): the counter holds floor(theta / count) for the true wheel angle theta; the
  reported angle is counts x (2 pi / 12000) [rad].
- Servo positions (MX-64T, 4096 counts per revolution): round(q / count) x count [rad]. The
  servo's 0..4095 wrap is not modelled (the arm joints stay within +-pi).
- Velocities: the difference of the reported angles over one control tick divided by the tick
  period, low-passed by a first-order filter y_k = y_{k-1} + a (raw_k - y_{k-1}),
  a = dt / (tau + dt) (backward Euler of 1 / (tau s + 1)); the first sample reports 0.
- Odometry: dead reckoning from the encoder increments (second-order Runge-Kutta, as
  ros2_controllers' diff_drive_controller): ds = r (dR + dL) / 2, dphi = r (dR - dL) / (2 L),
  G += ds [cos, sin](phi + dphi / 2), phi += dphi; C = G + d [cos phi, sin phi] (pose of C in
  `odom`, starting at the true initial pose); the twist (v, w) in `base_link` is ds / dt, dphi / dt
  through the same filter.

With the ``ideal`` settings (0 counts, exact velocity, truth odometry) the measurement is the truth.
Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mm_description.params import RobotParams
from mm_sim.config import OdometrySource, SensorConfig, VelocityEstimate
from mm_sim.plant import Truth

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Measurement:
    """What the microcontrollers report at one tick.

    `wheel_angles`, `wheel_rates`: right, left [rad, rad/s] (encoders). `q_r`, `q_r_dot`: arm joints
    [rad, rad/s] (servos). `odom_pose`: [x, y, phi] of C in `odom` [m, m, rad]. `odom_twist`:
    [v, w] in `base_link` [m/s, rad/s]. `wheel_counts`: raw encoder counts (right, left) or None
    when the encoders are exact.
    """

    wheel_angles: Array
    wheel_rates: Array
    q_r: Array
    q_r_dot: Array
    odom_pose: Array
    odom_twist: Array
    wheel_counts: tuple[int, int] | None = None


class LowPass:
    """First-order low-pass y += a (x - y), a = dt / (tau + dt), on a vector; starts at 0."""

    def __init__(self, size: int, *, tau_s: float, dt: float) -> None:
        self.a = dt / (tau_s + dt)
        self.y = np.zeros(size)

    def __call__(self, x: Array) -> Array:
        self.y = self.y + self.a * (x - self.y)
        return self.y


class Microcontrollers:
    """Quantization, velocity estimation and dead reckoning for one run.

    `config`: see :class:`~mm_sim.config.SensorConfig`. `dt`: control (sampling) period [s].
    Call :meth:`reset` with the initial truth, then :meth:`sample` once per tick.
    """

    def __init__(self, params: RobotParams, config: SensorConfig, *, dt: float) -> None:
        self.params = params
        self.config = config
        self.dt = float(dt)
        self._wheel_count = TWO_PI / config.wheel_counts_per_rev if config.wheel_counts_per_rev else 0.0
        self._servo_count = TWO_PI / config.servo_counts_per_rev if config.servo_counts_per_rev else 0.0
        self._exact_velocity = config.velocity is VelocityEstimate.EXACT
        self._encoder_odometry = config.odometry is OdometrySource.ENCODERS
        self._started = False
        self._prev_angles = np.zeros(5)
        self._prev_wheels = np.zeros(2)
        self._joint_filter = LowPass(5, tau_s=config.velocity_filter_tau_s, dt=self.dt)
        self._twist_filter = LowPass(2, tau_s=config.velocity_filter_tau_s, dt=self.dt)
        self._G = np.zeros(2)
        self._phi = 0.0

    def _wheels(self, theta: Array) -> tuple[Array, tuple[int, int] | None]:
        if not self._wheel_count:
            return theta.copy(), None
        counts = (math.floor(theta[0] / self._wheel_count), math.floor(theta[1] / self._wheel_count))
        return np.array(counts, dtype=float) * self._wheel_count, counts

    def _servos(self, q_r: Array) -> Array:
        if not self._servo_count:
            return q_r.copy()
        return np.round(q_r / self._servo_count) * self._servo_count

    def reset(self, truth: Truth) -> None:
        """Start the counters and the dead reckoning at the true initial state."""
        wheels, _ = self._wheels(truth.wheel_angles)
        self._started = True
        self._prev_wheels = wheels
        self._prev_angles = np.concatenate([wheels, self._servos(truth.q[3:])])
        self._joint_filter.y[:] = 0.0
        self._twist_filter.y[:] = 0.0
        d, phi = self.params.d, float(truth.q[2])
        self._phi = phi
        self._G = np.array([truth.q[0] - d * math.cos(phi), truth.q[1] - d * math.sin(phi)])

    def sample(self, truth: Truth) -> Measurement:
        """The measurement at the truth's tick."""
        if not self._started:
            self.reset(truth)
        wheels, counts = self._wheels(truth.wheel_angles)
        q_r = self._servos(truth.q[3:])
        angles = np.concatenate([wheels, q_r])
        if self._exact_velocity:
            rates = np.concatenate([truth.wheel_rates, truth.q_r_dot])
        else:
            rates = self._joint_filter((angles - self._prev_angles) / self.dt)
        self._prev_angles = angles
        if self._encoder_odometry:
            p = self.params
            d_R, d_L = wheels - self._prev_wheels
            ds = 0.5 * p.r * (d_R + d_L)
            dphi = p.r * (d_R - d_L) / (2.0 * p.L)
            mid = self._phi + 0.5 * dphi
            self._G = self._G + ds * np.array([math.cos(mid), math.sin(mid)])
            self._phi += dphi
            c, s = math.cos(self._phi), math.sin(self._phi)
            pose = np.array([self._G[0] + p.d * c, self._G[1] + p.d * s, self._phi])
            twist = np.array([ds, dphi]) / self.dt
            if not self._exact_velocity:
                twist = self._twist_filter(twist).copy()
        else:
            pose, twist = truth.q[:3].copy(), truth.V.copy()
        self._prev_wheels = wheels
        return Measurement(wheel_angles=wheels, wheel_rates=rates[:2].copy(), q_r=q_r, q_r_dot=rates[2:].copy(),
                           odom_pose=pose, odom_twist=twist, wheel_counts=counts)
