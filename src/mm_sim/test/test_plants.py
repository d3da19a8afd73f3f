"""Both plants: driving straight and turning in place, and the PyBullet plant (with its armature
model) against the exact-model plant."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from mm_description.dynamics import Model
from mm_sim.config import load_preset
from mm_sim.model_plant import ModelPlant
from mm_sim.plant import Plant, substeps
from mm_sim.pybullet_plant import PyBulletPlant, point_contact_wheels
from mm_description.urdf import generate_urdf

DT = 0.002
Q0 = np.array([0.3, -0.2, 0.4, 0.0, 0.6, 0.8])
HW = load_preset("ideal")
MODEL = Model(HW.robot)


def _hold_arm(plant: Plant, q_r_des: np.ndarray) -> np.ndarray:
    """Gravity compensation + PD: keeps the arm near q_r_des so the platform tests are about the platform."""
    s = plant.state()
    return MODEL.terms(s.q, np.zeros(6)).G2 + 20.0 * (q_r_des - s.q[3:]) - 1.0 * s.q_r_dot


def _run(plant: Plant, wheel_torque: float, ticks: int) -> np.ndarray:
    plant.reset(Q0)
    states = []
    for k in range(ticks):
        plant.step(np.asarray(wheel_torque(k * DT)), _hold_arm(plant, Q0[3:]), DT)
        s = plant.state()
        states.append(np.concatenate([s.q, s.V]))
    return np.array(states)


@pytest.fixture(scope="module")
def pybullet_plant() -> Iterator[Plant]:
    plant = PyBulletPlant(HW.robot, HW.actuators)
    yield plant
    plant.close()


@pytest.mark.parametrize("kind", ["pybullet", "model"])
def test_equal_wheel_torques_drive_straight(kind: str, pybullet_plant: PyBulletPlant) -> None:
    plant = pybullet_plant if kind == "pybullet" else ModelPlant(HW.robot, HW.actuators)
    x = _run(plant, lambda t: (0.04, 0.04), 250)
    travelled = np.hypot(x[-1, 0] - Q0[0], x[-1, 1] - Q0[1])
    assert travelled > 0.02
    assert abs(x[-1, 2] - Q0[2]) < 1e-3  # heading kept
    heading = np.arctan2(x[-1, 1] - Q0[1], x[-1, 0] - Q0[0])
    assert abs(heading - Q0[2]) < 1e-2  # moved along it
    assert x[-1, 6] > 0.05


@pytest.mark.parametrize("kind", ["pybullet", "model"])
def test_opposite_wheel_torques_turn_in_place(kind: str, pybullet_plant: PyBulletPlant) -> None:
    plant = pybullet_plant if kind == "pybullet" else ModelPlant(HW.robot, HW.actuators)
    x = _run(plant, lambda t: (0.03, -0.03), 250)
    assert x[-1, 2] - Q0[2] > 0.3  # right wheel forward: counter-clockwise
    # C moves only by the arm's reaction (q1 held by PD): a few mm, against 0.3 rad of turn
    assert np.hypot(x[-1, 0] - Q0[0], x[-1, 1] - Q0[1]) < 5e-3


def test_pybullet_plant_with_armature_model_agrees_with_exact_model(pybullet_plant: PyBulletPlant) -> None:
    """1 s, differential wheel torques, arm held by PD: the measured agreement is 8e-5 m, 7e-4 rad."""
    torque = lambda t: (0.05 + 0.03 * np.sin(4 * t), 0.05 - 0.03 * np.sin(4 * t))  # noqa: E731
    pb = _run(pybullet_plant, torque, 500)
    ex = _run(ModelPlant(HW.robot, HW.actuators), torque, 500)
    assert abs(ex[-1, 2] - Q0[2]) > 0.5  # it did turn
    err = np.abs(pb - ex).max(axis=0)
    assert err[:2].max() < 5e-4, err  # x, y [m]
    assert err[2] < 3e-3, err  # phi [rad]
    assert err[3:6].max() < 3e-4, err  # arm [rad]
    assert err[6:].max() < 3e-3, err  # v [m/s], w [rad/s]


def test_arm_armature_via_gear_rotors_matches_open_loop_exact_model(pybullet_plant: PyBulletPlant) -> None:
    """Open loop, same torque sequence (gravity of q0 + sines) for 0.3 s, platform at rest."""
    G0 = MODEL.terms(Q0, np.zeros(6)).G2
    torque = lambda t: G0 + 0.2 * np.array([0.02 * np.sin(3 * t), 0.05 * np.sin(5 * t), 0.02 * np.cos(4 * t)])  # noqa: E731
    runs = []
    for plant in (pybullet_plant, ModelPlant(HW.robot, HW.actuators)):
        plant.reset(Q0)
        for k in range(150):
            plant.step(np.zeros(2), torque(k * DT), DT)
        runs.append(plant.state())
    assert np.abs(runs[0].q[3:] - Q0[3:]).max() > 0.01  # the arm moved
    np.testing.assert_allclose(runs[0].q[3:], runs[1].q[3:], atol=2e-4)
    np.testing.assert_allclose(runs[0].q_r_dot, runs[1].q_r_dot, atol=2e-3)


def test_without_armature_the_plants_differ_in_the_arm() -> None:
    """Proves the armature switch matters: the same open-loop torques move a bare arm much more."""
    hw = load_preset("ideal")
    from dataclasses import replace
    bare = replace(hw.actuators, armature=False)
    tau = np.array([0.01, 0.0, 0.0])
    moved = []
    for act in (hw.actuators, bare):
        plant = ModelPlant(hw.robot, act)
        plant.reset(np.array([0, 0, 0, 0.0, 1.2, 0.3]))
        G = Model(hw.robot, armature=act.armature).terms(np.array([0, 0, 0, 0.0, 1.2, 0.3]), np.zeros(6)).G2
        for _ in range(10):
            plant.step(np.zeros(2), G + tau, DT)
        moved.append(abs(plant.state().q[3]))
    assert moved[1] > 3.0 * moved[0]


def test_wheel_collision_becomes_a_sphere_and_nothing_else_changes() -> None:
    urdf = generate_urdf(HW.robot)
    out = point_contact_wheels(urdf)
    assert out.count("<sphere") == urdf.count("<sphere") + 2
    assert out.count("<cylinder") == urdf.count("<cylinder") - 2


def test_substeps_rejects_fractional_periods() -> None:
    assert substeps(0.002, 0.0005) == 4
    with pytest.raises(ValueError):
        substeps(0.0021, 0.0005)


def test_plants_are_deterministic(pybullet_plant: PyBulletPlant) -> None:
    a = _run(pybullet_plant, lambda t: (0.03, 0.01), 50)
    b = _run(pybullet_plant, lambda t: (0.03, 0.01), 50)
    assert np.array_equal(a, b)


def test_pybullet_steps_the_same_whether_or_not_its_state_was_read() -> None:
    """The first physics step of a tick takes the joint rates state() read: stepping without reading the state
    gives the same bits (paper preset: friction and the torque-speed envelope depend on the rates)."""
    hw = load_preset("paper")
    tau_arm = np.array([0.5, -2.0, 1.0])
    truths = []
    for read in (True, False):
        plant = PyBulletPlant(hw.robot, hw.actuators)
        try:
            plant.reset(Q0)
            for k in range(40):
                if read or k % 7 == 0:
                    plant.state()
                plant.step(np.array([0.3, -0.1]), tau_arm, DT)
            s = plant.state()
            truths.append(np.concatenate([s.q, s.V, s.q_r_dot, s.wheel_angles, s.wheel_rates, s.tau_motor]))
        finally:
            plant.close()
    assert truths[0].tobytes() == truths[1].tobytes()


def test_load_dependent_friction_acts_alike_on_both_plants() -> None:
    """Open loop, BAM's MX-64 m3 friction (Coulomb level 0.102 + 0.0758 |tau_e - tau_m| N m), the arm pushed off
    gravity's balance for 0.3 s: the PyBullet plant (external torques from the reduced model at its joint state)
    follows the exact-model plant, and both lag the arm without the load term."""
    from dataclasses import replace

    from mm_description.params import BAM_MX64

    robot = HW.robot.with_overrides(**BAM_MX64["m3"])
    actuators = replace(HW.actuators, coulomb=True, viscous=True)
    G0 = Model(robot).terms(Q0, np.zeros(6)).G2
    torque = lambda t: G0 + np.array([0.3, 0.4 * np.sin(5 * t), 0.3])  # noqa: E731
    runs = []
    for plant in (PyBulletPlant(robot, actuators), ModelPlant(robot, actuators),
                  ModelPlant(robot.with_overrides(servo_load_friction_motor=0.0, servo_load_friction_external=0.0),
                             actuators)):
        plant.reset(Q0)
        for k in range(150):
            plant.step(np.zeros(2), torque(k * DT), DT)
        runs.append(plant.state())
        plant.close()
    pb, ex, plain = (r.q[3:] - Q0[3:] for r in runs)
    assert np.abs(ex).min() > 0.01  # every joint moved
    np.testing.assert_allclose(pb, ex, rtol=5e-3)  # 0.2 % measured, as without the load term (the contacts)
    assert np.all(np.abs(plain) > np.abs(ex) + 2e-3), (plain, ex)  # the load term holds the arm back
