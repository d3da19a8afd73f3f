"""Encoders, servo counts, velocity estimation and dead reckoning."""

from __future__ import annotations

import math

import numpy as np

from mm_description.params import PAPER
from mm_sim.config import OdometrySource, SensorConfig, VelocityEstimate
from mm_sim.hardware import Microcontrollers
from mm_sim.plant import Truth

DT = 0.002


def _truth(t: float, *, q: np.ndarray, V: np.ndarray, wheels: np.ndarray, rates: np.ndarray) -> Truth:
    return Truth(t=t, q=q, V=V, q_r_dot=np.zeros(3), wheel_angles=wheels, wheel_rates=rates, tau_motor=np.zeros(5))


def test_wheel_encoder_resolution_is_12000_counts_per_wheel_rev() -> None:
    micro = Microcontrollers(PAPER, SensorConfig(), dt=DT)
    count = 2 * math.pi / 12000
    t = _truth(0.0, q=np.zeros(6), V=np.zeros(2), wheels=np.array([2.5 * count, -0.5 * count]), rates=np.zeros(2))
    m = micro.sample(t)
    assert m.wheel_counts == (2, -1)  # the counter floors
    np.testing.assert_allclose(m.wheel_angles, [2 * count, -count])


def test_servo_positions_are_quantized_to_4096_counts() -> None:
    micro = Microcontrollers(PAPER, SensorConfig(), dt=DT)
    step = 2 * math.pi / 4096
    q = np.array([0, 0, 0, 10.4 * step, -3.6 * step, 0.2 * step])
    m = micro.sample(_truth(0.0, q=q, V=np.zeros(2), wheels=np.zeros(2), rates=np.zeros(2)))
    np.testing.assert_allclose(m.q_r, np.array([10, -4, 0]) * step)


def test_ideal_sensors_report_the_truth() -> None:
    cfg = SensorConfig(wheel_counts_per_rev=0, servo_counts_per_rev=0, velocity=VelocityEstimate.EXACT,
                       velocity_filter_tau_s=0.0, odometry=OdometrySource.TRUTH)
    micro = Microcontrollers(PAPER, cfg, dt=DT)
    q = np.array([1.0, 2.0, 0.3, 0.1, 0.2, 0.3])
    t = Truth(t=0.0, q=q, V=np.array([0.2, 0.1]), q_r_dot=np.array([1.0, 2.0, 3.0]),
              wheel_angles=np.array([0.1, 0.2]), wheel_rates=np.array([4.0, 5.0]), tau_motor=np.zeros(5))
    m = micro.sample(t)
    np.testing.assert_array_equal(m.odom_pose, q[:3])
    np.testing.assert_array_equal(m.q_r, q[3:])
    np.testing.assert_array_equal(m.q_r_dot, t.q_r_dot)
    np.testing.assert_array_equal(m.wheel_rates, t.wheel_rates)


def test_dead_reckoning_of_a_circle_from_encoder_counts() -> None:
    """Constant wheel rates: an arc of radius v / w; the counts-based pose stays within 2 mm."""
    p = PAPER
    v, w = 0.2, 0.5
    rates = np.array([(v + p.L * w) / p.r, (v - p.L * w) / p.r])
    micro = Microcontrollers(p, SensorConfig(), dt=DT)
    for k in range(2501):  # 5 s
        t = k * DT
        phi = w * t
        q = np.array([v / w * math.sin(phi), v / w * (1 - math.cos(phi)), phi, 0, 0, 0])
        m = micro.sample(_truth(t, q=q, V=np.array([v, w]), wheels=rates * t, rates=rates))
    assert np.hypot(*(m.odom_pose[:2] - q[:2])) < 2e-3
    assert abs(m.odom_pose[2] - q[2]) < 2e-3
    np.testing.assert_allclose(m.odom_twist, [v, w], atol=0.02)  # filtered difference quotients
    np.testing.assert_allclose(m.wheel_rates, rates, rtol=0.03)


def test_velocity_filter_smooths_the_count_steps() -> None:
    """At 1.3 counts per tick the raw difference jumps between 1 and 2 counts; the filter does not."""
    count = 2 * math.pi / 12000
    rate = 1.3 * count / DT
    raw = Microcontrollers(PAPER, SensorConfig(velocity_filter_tau_s=0.0), dt=DT)
    filt = Microcontrollers(PAPER, SensorConfig(velocity_filter_tau_s=0.01), dt=DT)
    spread = []
    for micro in (raw, filt):
        out = []
        for k in range(400):
            th = np.array([rate * k * DT, 0.0])
            out.append(micro.sample(_truth(k * DT, q=np.zeros(6), V=np.zeros(2), wheels=th, rates=np.zeros(2)))
                       .wheel_rates[0])
        spread.append(np.ptp(out[200:]))
        assert abs(np.mean(out[200:]) - rate) < 0.05 * rate
    assert spread[1] < 0.5 * spread[0]
