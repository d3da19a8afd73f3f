"""The simulator core: encoder odometry drift on a straight run, radio latency and the watchdog."""

from __future__ import annotations

import numpy as np
import pytest

from mm_description.dynamics import Model
from mm_sim.config import load_preset
from mm_sim.plant import PlantKind
from mm_sim.sim import Simulator, make_plant

DT = 0.002
Q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.8])


def _sim(preset: str, kind: PlantKind = PlantKind.PYBULLET, **kw) -> Simulator:
    hw = load_preset(preset)
    sim = Simulator(make_plant(kind, hw, physics_dt=0.0005), hw, control_dt=DT, seed=3, **kw)
    sim.reset(Q0)
    return sim


def test_encoder_odometry_drifts_less_than_1_mm_over_a_10_s_straight_run() -> None:
    """Paper hardware; measured drift 3.2e-5 m over 1.7 m (speed loop on the /odom twist)."""
    sim = _sim("paper")
    G = Model(sim.hardware.robot).terms(Q0, np.zeros(6)).G2
    drift = 0.0
    for _ in range(5000):
        ob = sim.observe()
        m = ob.measurement
        drift = max(drift, float(np.hypot(*(m.odom_pose[:2] - ob.truth.q[:2]))))
        sim.advance(0.3 * (0.2 - m.odom_twist[0]) * np.ones(2) + 0.02, G + 20 * (Q0[3:] - m.q_r) - m.q_r_dot)
    assert ob.truth.q[0] > 1.0
    assert drift < 1e-3
    sim.close()


def test_paper_radio_applies_a_command_one_tick_late() -> None:
    sim = _sim("paper", PlantKind.MODEL)
    sim.observe()
    sim.advance(np.array([0.1, 0.1]), np.zeros(3))
    assert np.array_equal(sim.observe().tau_applied[:2], [0.0, 0.0])  # step 0 ran with the initial zero
    sim.advance(np.array([0.2, 0.2]), np.zeros(3))
    assert sim.observe().tau_applied[0] == pytest.approx(0.1)  # step 1 ran with the command of tick 0


def test_missing_command_zeroes_torque_and_counts_a_watchdog_trip() -> None:
    sim = _sim("ideal", PlantKind.MODEL)
    sim.observe()
    sim.advance(np.array([0.1, 0.1]), np.zeros(3))
    assert sim.observe().tau_applied[0] == pytest.approx(0.1)
    sim.advance(None, np.zeros(3))
    assert sim.observe().tau_applied[0] == 0.0
    assert sim.counters()["watchdog_trips"] == 1


def test_lost_radio_packets_are_held_until_the_watchdog_timeout() -> None:
    sim = _sim("ideal", PlantKind.MODEL, watchdog_timeout_s=0.01)  # 5 ticks
    sim.observe()
    sim.advance(np.array([0.1, 0.1]), np.zeros(3))
    sim.wheel_link.loss = 0.999999  # from now on every packet is lost
    applied = []
    for _ in range(8):
        sim.observe()
        sim.advance(np.array([0.3, 0.3]), np.zeros(3))
        applied.append(sim.observe().tau_applied[0])
    assert applied[:4] == pytest.approx([0.1] * 4)
    assert applied[-1] == 0.0
    assert sim.counters()["watchdog_trips"] >= 1
