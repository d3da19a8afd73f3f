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
Pure Python on floats (the measurement carries numpy arrays).

Its batched twin, for studies: :class:`mm_sim.batched_hardware.BatchMicrocontrollers`
(src/mm_sim/test/test_batched_hardware.py holds them equal).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mm_description.params import RobotParams
from mm_sim.config import OdometrySource, SensorConfig, VelocityEstimate
from mm_sim.plant import Truth

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


@dataclass
class Measurement:
    """What the microcontrollers report at one tick. Plain (not frozen), built at every tick: treat it as read-only.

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
    """First-order low-pass y += a (x - y), a = dt / (tau + dt), on a few floats; starts at 0."""

    def __init__(self, size: int, *, tau_s: float, dt: float) -> None:
        self.a = dt / (tau_s + dt)
        self.y = [0.0] * size

    def __call__(self, x: Sequence[float]) -> list[float]:
        a = self.a
        self.y = [y + a * (v - y) for v, y in zip(x, self.y)]
        return self.y

    def reset(self) -> None:
        """Back to 0."""
        self.y = [0.0] * len(self.y)


class Microcontrollers:
    """Quantization, velocity estimation and dead reckoning for one run.

    `config`: see :class:`~mm_sim.config.SensorConfig`. `dt`: control (sampling) period [s].
    Call :meth:`reset` with the initial truth, then :meth:`sample` once per tick. The arithmetic is on
    plain floats (a handful of numbers per tick); the :class:`Measurement` carries arrays.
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
        self._prev_angles = [0.0] * 5
        self._prev_wheels = [0.0] * 2
        self._joint_filter = LowPass(5, tau_s=config.velocity_filter_tau_s, dt=self.dt)
        self._twist_filter = LowPass(2, tau_s=config.velocity_filter_tau_s, dt=self.dt)
        self._G = (0.0, 0.0)
        self._phi = 0.0

    def _wheels(self, theta: Sequence[float]) -> tuple[list[float], tuple[int, int] | None]:
        """Reported wheel angles [rad] and raw counts (None when exact) for the true angles `theta` [rad]."""
        count = self._wheel_count
        if not count:
            return [float(v) for v in theta], None
        counts = (math.floor(theta[0] / count), math.floor(theta[1] / count))
        return [counts[0] * count, counts[1] * count], counts

    def _servos(self, q_r: Sequence[float]) -> list[float]:
        """Reported arm angles [rad] for the true `q_r` [rad]: the nearest count (round half to even)."""
        count = self._servo_count
        if not count:
            return [float(v) for v in q_r]
        return [round(q / count) * count for q in q_r]

    def reset(self, truth: Truth) -> None:
        """Start the counters and the dead reckoning at the true initial state."""
        wheels, _ = self._wheels(truth.wheel_angles.tolist())
        self._started = True
        self._prev_wheels = wheels
        self._prev_angles = wheels + self._servos(truth.q[3:].tolist())
        self._joint_filter.reset()
        self._twist_filter.reset()
        d, phi = self.params.d, float(truth.q[2])
        self._phi = phi
        self._G = (float(truth.q[0]) - d * math.cos(phi), float(truth.q[1]) - d * math.sin(phi))

    def sample(self, truth: Truth) -> Measurement:
        """The measurement at the truth's tick."""
        if not self._started:
            self.reset(truth)
        wheels, counts = self._wheels(truth.wheel_angles.tolist())
        q_r = self._servos(truth.q[3:].tolist())
        angles = wheels + q_r
        if self._exact_velocity:
            rates = truth.wheel_rates.tolist() + truth.q_r_dot.tolist()
        else:  # the difference quotient through the joint filter
            dt = self.dt
            rates = self._joint_filter([(a - a_prev) / dt for a, a_prev in zip(angles, self._prev_angles)])
        self._prev_angles = angles
        if self._encoder_odometry:
            p, dt = self.params, self.dt
            (w_R, w_L), (G_x, G_y) = self._prev_wheels, self._G
            d_R, d_L = wheels[0] - w_R, wheels[1] - w_L
            ds = 0.5 * p.r * (d_R + d_L)
            dphi = p.r * (d_R - d_L) / (2.0 * p.L)
            phi = self._phi
            mid = phi + 0.5 * dphi
            G_x, G_y = G_x + ds * math.cos(mid), G_y + ds * math.sin(mid)
            self._G = (G_x, G_y)
            self._phi = phi = phi + dphi
            d = p.d
            v, w = ds / dt, dphi / dt
            if not self._exact_velocity:
                v, w = self._twist_filter((v, w))
            odom = [G_x + d * math.cos(phi), G_y + d * math.sin(phi), phi, v, w]
        else:
            odom = truth.q[:3].tolist() + truth.V.tolist()
        self._prev_wheels = wheels
        # one array, the fields views of it: wheel angles, rates (wheels, arm), arm angles, pose, twist
        a = np.array([*wheels, *rates, *q_r, *odom])
        return Measurement(wheel_angles=a[0:2], wheel_rates=a[2:4], q_r=a[7:10], q_r_dot=a[4:7],
                           odom_pose=a[10:13], odom_twist=a[13:15], wheel_counts=counts)
