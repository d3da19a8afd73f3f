"""The batched exact-model plant and actuators equal the scalar ones, sample by sample."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from mm_description.params import BAM_MX64, PAPER
from mm_sim.actuators import Actuators
from mm_sim.batched_hardware import BatchMeasurement, BatchTruth
from mm_sim.batched_plant import BatchActuators, BatchModelPlant
from mm_sim.config import ActuatorConfig, Drive
from mm_sim.hardware import Measurement
from mm_sim.model_plant import ModelPlant
from mm_sim.plant import Truth

RNG = np.random.default_rng(7)
ROBOTS = [PAPER.with_overrides(**BAM_MX64["m6"]), PAPER.with_overrides(payload_mass=0.3, servo_stribeck=0.08),
          PAPER.with_overrides(d=0.04, m3=0.4), PAPER]
CONFIGS = [ActuatorConfig(), ActuatorConfig(coulomb=False, servo_drive=Drive.VOLTAGE, wheel_command_scale=30.0),
           ActuatorConfig(armature=False, speed_saturation=False, servo_command_scale=0.4, rolling_resistance=0.02),
           ActuatorConfig(drive=Drive.VOLTAGE, viscous=False, coulomb=False, wheel_drive=Drive.TORQUE,
                          rolling_resistance=0.01),
           ActuatorConfig(servo_drive=Drive.CURRENT, servo_current_bandwidth_hz=40.0, wheel_drive=Drive.VOLTAGE),
           ActuatorConfig(drive=Drive.CURRENT, wheel_current_bandwidth_hz=300.0, speed_saturation=False)]
ROBOTS += ROBOTS[:2]
PHYSICS_DT = 1.0 / 2000.0


def test_batched_actuators_equal_the_scalar_model() -> None:
    batch = BatchActuators(ROBOTS, CONFIGS, physics_dt=PHYSICS_DT)
    scalar = [Actuators(p, c, physics_dt=PHYSICS_DT) for p, c in zip(ROBOTS, CONFIGS)]
    for _ in range(20):
        tau = RNG.normal(0.0, 8.0, (len(ROBOTS), 5))
        omega = RNG.normal(0.0, 6.0, (len(ROBOTS), 5))
        tau_e = RNG.normal(0.0, 2.0, (len(ROBOTS), 5))
        tau_m, tau_joint = batch.joint_torque(tau, omega, tau_e)
        for i, act in enumerate(scalar):
            m, j = act.joint_torque(tau[i].tolist(), omega[i].tolist(), tau_e[i].tolist())
            np.testing.assert_array_equal(tau_m[i], m)
            np.testing.assert_allclose(tau_joint[i], j, rtol=1e-15, atol=1e-15)
    assert batch.saturations.tolist() == [a.saturations for a in scalar]
    assert batch.saturations.min() > 0


def test_batched_plant_follows_each_scalar_plant() -> None:
    batch = BatchModelPlant(ROBOTS, CONFIGS, physics_dt=PHYSICS_DT)
    plants = [ModelPlant(p, c, physics_dt=PHYSICS_DT) for p, c in zip(ROBOTS, CONFIGS)]
    q0 = RNG.uniform(-1.0, 1.0, (len(ROBOTS), 6))
    nu0 = RNG.normal(0.0, 0.3, (len(ROBOTS), 5))
    batch.reset(q0, nu0)
    for i, plant in enumerate(plants):
        plant.reset(q0[i], nu0[i])
    for _ in range(10):
        tau = RNG.normal(0.0, 2.0, (len(ROBOTS), 5))
        batch.step(tau[:, :2], tau[:, 2:], 1.0 / 500.0)
        for i, plant in enumerate(plants):
            plant.step(tau[i, :2], tau[i, 2:], 1.0 / 500.0)
    for i, plant in enumerate(plants):
        s = plant.state()
        np.testing.assert_allclose(batch.q[i], s.q, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batch.nu[i], np.concatenate([s.V, s.q_r_dot]), rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(batch.theta[i], s.wheel_angles, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batch.tau_m[i], s.tau_motor, rtol=1e-11, atol=1e-12)
    assert batch.saturations.tolist() == [p.saturations for p in plants]
    assert batch.finite().all()


def test_the_batch_records_hold_the_fields_of_the_scalar_ones() -> None:
    """BatchTruth and BatchMeasurement are Truth and Measurement with a leading batch axis: the same fields in the
    same order, less the time (common to the batch), the contact slip (0 on the exact model) and the raw counts."""
    def names(cls: type) -> list[str]:
        return [f.name for f in fields(cls)]

    assert names(BatchTruth) == [n for n in names(Truth) if n not in ("t", "lateral_speed")]
    assert names(BatchMeasurement) == [n for n in names(Measurement) if n != "wheel_counts"]


def test_the_compiled_step_is_the_numpy_step_bit_for_bit() -> None:
    compiled = BatchModelPlant(ROBOTS, CONFIGS, physics_dt=PHYSICS_DT)
    if not compiled.compiled:
        pytest.skip("numba is not importable (or MM_NUMBA=0)")
    plain = BatchModelPlant(ROBOTS, CONFIGS, physics_dt=PHYSICS_DT, compiled=False)
    q0, nu0 = RNG.uniform(-1.0, 1.0, (len(ROBOTS), 6)), RNG.normal(0.0, 0.3, (len(ROBOTS), 5))
    for plant in (compiled, plain):
        plant.reset(q0, nu0)
    for _ in range(10):
        tau = RNG.normal(0.0, 2.0, (len(ROBOTS), 5))
        for plant in (compiled, plain):
            plant.step(tau[:, :2], tau[:, 2:], 1.0 / 500.0)
    for name in ("q", "nu", "theta", "tau_m", "saturations"):
        assert getattr(compiled, name).tobytes() == getattr(plain, name).tobytes(), name
    assert compiled.t == plain.t
