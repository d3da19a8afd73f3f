"""The exact-model plant at its chosen step (mm_sim.model_plant.PHYSICS_RATE_HZ) against a 20 kHz step, over the
first seconds of the paper's experiment in closed loop (decentralized laws, the paper's hardware)."""

from __future__ import annotations

import numpy as np

from mm_bringup.orchestration.inprocess import InProcessLoop
from mm_sim.model_plant import PHYSICS_RATE_HZ

SECONDS = 2.0


def _run(physics_rate_hz: float) -> np.ndarray:
    loop = InProcessLoop(plant="model", hardware="paper", physics_rate_hz=physics_rate_hz)
    rows = []
    try:
        for _ in range(round(SECONDS * loop.control_rate_hz)):
            loop.step()
            s = loop.sim.plant.state()
            rows.append(np.concatenate([s.q, loop.controller_model.end_effector_pin(s.q)]))
    finally:
        loop.close()
    return np.array(rows)


def test_the_chosen_step_tracks_the_experiment_as_a_20_khz_step_does() -> None:
    fine, chosen = _run(20000.0), _run(PHYSICS_RATE_HZ)
    assert np.abs(fine[-1, 6:] - fine[0, 6:]).max() > 0.01  # the end effector moved
    assert np.abs(chosen[:, 6:] - fine[:, 6:]).max() < 1e-3  # end effector [m]
    assert np.abs(chosen[:, 3:6] - fine[:, 3:6]).max() < 5e-3  # arm angles [rad]
