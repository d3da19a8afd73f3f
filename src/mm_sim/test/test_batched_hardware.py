"""The batched microcontrollers (mm_sim.batched_hardware) report what the scalar ones (mm_sim.hardware) report for
each robot alone, value for value, over every sensor setting: encoder and servo resolution or exact, differencing or
exact velocity, with and without the low-pass, dead reckoning or truth."""

from __future__ import annotations

import numpy as np
import pytest

from mm_description.params import PAPER
from mm_sim.batched_hardware import BatchMicrocontrollers, BatchTruth
from mm_sim.config import OdometrySource, SensorConfig, VelocityEstimate
from mm_sim.hardware import Microcontrollers
from mm_sim.plant import Truth

DT = 0.008
TICKS = 300
ROBOTS = [PAPER, PAPER.with_overrides(d=0.05), PAPER.with_overrides(r=0.09, L=0.21), PAPER,
          PAPER.with_overrides(d=0.02), PAPER]
SENSORS = [SensorConfig(), SensorConfig(wheel_counts_per_rev=0, servo_counts_per_rev=0),
           SensorConfig(velocity=VelocityEstimate.EXACT), SensorConfig(velocity_filter_tau_s=0.0),
           SensorConfig(odometry=OdometrySource.TRUTH, velocity_filter_tau_s=0.03),
           SensorConfig(wheel_counts_per_rev=400, servo_counts_per_rev=1024, velocity_filter_tau_s=0.002)]


def _truths(rng: np.random.Generator) -> list[list[Truth]]:
    """Per robot, a smooth random motion: TICKS states of every field the microcontrollers read."""
    out = []
    for _ in ROBOTS:
        t = np.arange(TICKS) * DT
        f = rng.uniform(0.2, 2.0, size=13)
        a = rng.uniform(-1.0, 1.0, size=13)
        x = a[None, :] * np.sin(f[None, :] * t[:, None] + rng.uniform(0, 6.3, size=13)) + a * t[:, None]
        out.append([Truth(t=float(t[k]), q=x[k, 0:6].copy(), V=x[k, 6:8].copy(), q_r_dot=x[k, 8:11].copy(),
                          wheel_angles=x[k, 11:13].copy(), wheel_rates=np.cos(x[k, 11:13]),
                          tau_motor=np.zeros(5)) for k in range(TICKS)])
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_the_batched_microcontrollers_are_the_scalar_ones_on_every_robot(seed: int) -> None:
    truths = _truths(np.random.default_rng(seed))
    scalar = [Microcontrollers(p, c, dt=DT) for p, c in zip(ROBOTS, SENSORS)]
    batch = BatchMicrocontrollers(ROBOTS, SENSORS, dt=DT)
    for k in range(TICKS):
        states = [tr[k] for tr in truths]
        bt = BatchTruth(q=np.stack([s.q for s in states]), V=np.stack([s.V for s in states]),
                        q_r_dot=np.stack([s.q_r_dot for s in states]),
                        wheel_angles=np.stack([s.wheel_angles for s in states]),
                        wheel_rates=np.stack([s.wheel_rates for s in states]), tau_motor=np.zeros((len(states), 5)))
        if k == 0:
            batch.reset(bt)
            for micro, s in zip(scalar, states):
                micro.reset(s)
        got = batch.sample(bt)
        for i, (micro, s) in enumerate(zip(scalar, states)):
            want = micro.sample(s)
            for field in ("wheel_angles", "wheel_rates", "q_r", "q_r_dot", "odom_pose", "odom_twist"):
                # equal values, bit for bit but for the sign of a zero (Python's round returns an int: a servo
                # angle that rounds to count 0 from below is 0.0 there and -0.0 in numpy)
                assert np.array_equal(getattr(got, field)[i], getattr(want, field)), (k, i, field)
