"""The exact-model plant's integration: the reduced dynamics it integrates, the step its fastest mode allows,
and its error at that step against a fine step (docs/performance.md, the exact-model plant)."""

from __future__ import annotations

import numpy as np
import pytest

from mm_description.dynamics import Model
from mm_sim.config import load_preset
from mm_sim.model_plant import PHYSICS_RATE_HZ, ModelPlant, fastest_mode

DT = 0.002  # control period [s], 500 Hz
Q0 = np.array([0.0, 0.0, 0.0, 0.664, 0.21, 1.504])  # the paper trajectory's start


def test_reduced_dynamics_are_the_constrained_forward_dynamics() -> None:
    hw = load_preset("paper")
    plant, model = ModelPlant(hw.robot, hw.actuators), Model(hw.robot, armature=True)
    r = hw.robot
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, nu, tau = rng.normal(size=6), rng.normal(size=5), rng.normal(size=5)
        tau_bar = np.array([(tau[0] + tau[1]) / r.r, r.L * (tau[0] - tau[1]) / r.r, *tau[2:]])
        x_dot = plant._f(np.concatenate([q, nu, np.zeros(2)]), tau_bar)
        assert np.allclose(x_dot[6:11], model.forward_dynamics(q, nu, tau[:2], tau[2:]), rtol=1e-10, atol=1e-10)
        assert np.allclose(x_dot[:6], model.q_dot(q, nu), rtol=0, atol=1e-14)


def test_the_chosen_step_resolves_the_fastest_mode_with_friction_held() -> None:
    hw = load_preset("paper")
    lam = fastest_mode(ModelPlant(hw.robot, hw.actuators), Q0)
    assert lam / PHYSICS_RATE_HZ < 2.0  # explicit hold of the friction: |lambda| h < 2
    no_coulomb = load_preset("paper_no_coulomb")
    assert fastest_mode(ModelPlant(no_coulomb.robot, no_coulomb.actuators), Q0) < lam / 10.0  # Coulomb's stiffness


@pytest.mark.parametrize("model", ["m4", "m5", "m6"])
def test_the_chosen_step_resolves_the_fastest_mode_with_bams_load_dependent_friction(model: str) -> None:
    """At rest under gravity a servo's gearbox carries 2 |G|: the friction's stiffness at rest grows with it, and the
    chosen step still holds it (the exact model's own step, |lambda| h < 2)."""
    from mm_description.params import BAM_MX64, LOAD_FRICTION_FIELDS

    hw = load_preset("paper")
    robot = hw.robot.with_overrides(**BAM_MX64[model])
    lam = fastest_mode(ModelPlant(robot, hw.actuators), Q0)
    unloaded = fastest_mode(ModelPlant(robot.with_overrides(**dict.fromkeys(LOAD_FRICTION_FIELDS, 0.0)), hw.actuators),
                            Q0)
    assert lam > 1.2 * unloaded
    assert lam / PHYSICS_RATE_HZ < 2.0


def _drive(plant: ModelPlant, seconds: float) -> np.ndarray:
    """Wheels driven by a torque that changes sign, the arm held by gravity compensation + PD: states per tick."""
    model = Model(plant.params, armature=True)
    plant.reset(Q0)
    out = []
    for k in range(round(seconds / DT)):
        s = plant.state()
        arm = model.terms(s.q, np.zeros(6)).G2 + 20.0 * (Q0[3:] - s.q[3:]) - 1.0 * s.q_r_dot
        wheels = 0.15 * np.array([np.sin(3.0 * k * DT), np.cos(2.0 * k * DT)])
        plant.step(wheels, arm, DT)
        s = plant.state()
        out.append(np.concatenate([s.q, s.V, s.q_r_dot]))
    return np.array(out)


@pytest.mark.parametrize(("preset", "q_tol", "rate_tol"), [("ideal", 1e-9, 1e-8), ("paper", 1e-3, 5e-2)])
def test_rk4_at_the_chosen_step_stays_near_a_20_khz_step(preset: str, q_tol: float, rate_tol: float) -> None:
    hw = load_preset(preset)
    fine = _drive(ModelPlant(hw.robot, hw.actuators, physics_dt=1.0 / 20000.0), 1.0)
    chosen = _drive(ModelPlant(hw.robot, hw.actuators, physics_dt=1.0 / PHYSICS_RATE_HZ), 1.0)
    err = np.abs(chosen - fine).max(axis=0)
    assert np.abs(fine[-1, :2] - Q0[:2]).max() > 0.01  # the robot moved
    assert err[:6].max() < q_tol and err[6:].max() < rate_tol


def test_integrator_and_step_are_checked() -> None:
    hw = load_preset("ideal")
    with pytest.raises(ValueError, match="integrator"):
        ModelPlant(hw.robot, hw.actuators, integrator="euler")
    with pytest.raises(ValueError, match="physics_dt"):
        ModelPlant(hw.robot, hw.actuators, physics_dt=0.0)
