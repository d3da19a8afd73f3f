"""The actuator model: the DC-motor torque-speed envelope, friction, and their vectorized definition."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mm_description.params import BAM_MX64, PAPER
from mm_sim.actuators import Actuators
from mm_sim.config import ActuatorConfig

STALL = np.array([PAPER.wheel_torque_limit] * 2 + [PAPER.servo_torque_limit] * 3)
OMEGA_0 = np.array([PAPER.wheel_speed_limit] * 2 + [PAPER.servo_speed_limit] * 3)
VISCOUS = np.array([PAPER.wheel_viscous] * 2 + [PAPER.servo_viscous] * 3)
COULOMB = np.array([PAPER.wheel_coulomb] * 2 + [PAPER.servo_coulomb] * 3)


def _vectorized(tau_cmd: np.ndarray, omega: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The model as numpy on 5-vectors (the definition the per-float code must reproduce bit for bit)."""
    ratio = omega / OMEGA_0
    hi = np.minimum(STALL * (1.0 - ratio), STALL)
    lo = np.maximum(-STALL * (1.0 + ratio), -STALL)
    tau_m = np.minimum(np.maximum(tau_cmd, lo), hi)
    return tau_m, tau_m + (-VISCOUS * omega - COULOMB * np.tanh(omega * (1.0 / scale)))


def test_float_model_equals_the_vectorized_model_bit_for_bit() -> None:
    cfg = ActuatorConfig()
    act = Actuators(PAPER, cfg)
    rng = np.random.default_rng(3)
    clipped = 0
    for k in range(3000):
        tau_cmd = rng.normal(0.0, 1.0, 5) * STALL
        omega = rng.normal(0.0, 1.5, 5) * OMEGA_0  # beyond the no-load speed too (lo > hi for ratio < -2)
        if k % 10 == 0:
            omega[:] = 0.0
        tau_m, tau_joint = act.joint_torque(tau_cmd.tolist(), omega.tolist())
        ref_m, ref_joint = _vectorized(tau_cmd, omega, cfg.coulomb_velocity_scale)
        np.testing.assert_array_equal(tau_m, ref_m)
        np.testing.assert_array_equal(tau_joint, ref_joint)
        clipped += int(np.count_nonzero(ref_m != tau_cmd))
    assert act.saturations == clipped > 0


def test_speed_envelope_limits_torque_in_the_direction_of_motion() -> None:
    act = Actuators(PAPER, ActuatorConfig(viscous=False, coulomb=False))
    half = 0.5 * OMEGA_0
    tau_m, _ = act.joint_torque((10.0,) * 5, half.tolist())
    np.testing.assert_allclose(tau_m, 0.5 * STALL)  # T_s (1 - omega / omega_0)
    tau_m, _ = act.joint_torque((-10.0,) * 5, half.tolist())
    np.testing.assert_allclose(tau_m, -STALL)  # braking: the full stall torque
    tau_m, _ = act.joint_torque((0.1,) * 5, (0.0,) * 5)
    assert tau_m == [0.1] * 5 and act.saturations == 10


def test_friction_opposes_motion_and_vanishes_at_rest() -> None:
    act = Actuators(PAPER, ActuatorConfig(torque_saturation=False, speed_saturation=False))
    assert act.friction((0.0,) * 5) == [0.0] * 5
    f = np.array(act.friction((1.0, -1.0, 2.0, -2.0, 0.5)))
    assert np.all(f * np.array([1.0, -1.0, 2.0, -2.0, 0.5]) < 0.0)
    tau_m, tau_joint = act.joint_torque((0.3,) * 5, (1.0,) * 5)
    assert tau_m == [0.3] * 5
    np.testing.assert_allclose(tau_joint, 0.3 - VISCOUS - COULOMB * np.tanh(1.0 / 0.05), rtol=1e-15)


def test_no_effects_pass_the_command_through() -> None:
    act = Actuators(PAPER, ActuatorConfig(viscous=False, coulomb=False, torque_saturation=False,
                                          speed_saturation=False))
    tau_m, tau_joint = act.joint_torque((100.0, -1.0, 0.0, 2.0, 3.0), (50.0,) * 5)
    assert tau_m == tau_joint == [100.0, -1.0, 0.0, 2.0, 3.0]
    assert act.saturations == 0


def test_a_voltage_drive_delivers_stall_torque_at_rest_and_none_at_no_load_speed() -> None:
    """tau = T_s (u - omega / omega_0), u = tau_cmd / T_s in [-1, 1]: the DC motor on PWM (Section 5's ATmega32)."""
    from mm_sim.config import Drive

    act = Actuators(PAPER, ActuatorConfig(drive=Drive.VOLTAGE, viscous=False, coulomb=False))
    full = STALL.tolist()
    np.testing.assert_allclose(act.motor_torque(full, [0.0] * 5), STALL, rtol=1e-15)       # stall
    np.testing.assert_allclose(act.motor_torque(full, OMEGA_0.tolist()), 0.0, atol=1e-15)   # no-load speed
    np.testing.assert_allclose(act.motor_torque((2.0 * STALL).tolist(), [0.0] * 5), STALL)  # full duty at most
    assert act.saturations == 5
    half, omega = (0.5 * STALL).tolist(), (0.2 * OMEGA_0).tolist()
    np.testing.assert_allclose(act.motor_torque(half, omega), STALL * (0.5 - 0.2), rtol=1e-14)
    # The back-EMF damping T_s / omega_0: 0.9 N m s/rad at a servo, 0.024 at a wheel.
    damping = (np.array(act.motor_torque([0.0] * 5, [0.0] * 5)) - act.motor_torque([0.0] * 5, [1.0] * 5))
    np.testing.assert_allclose(damping, STALL / OMEGA_0, rtol=1e-12)
    assert abs(damping[2] - 0.909) < 1e-3 and abs(damping[0] - 0.0239) < 1e-4


def test_a_hardware_file_selects_the_voltage_drive() -> None:
    from mm_sim.config import Drive, parse_hardware

    hw = parse_hardware({"extends": "paper", "actuators": {"drive": "voltage"}}, name="x")
    assert hw.actuators.drive is Drive.VOLTAGE and hw.actuators.coulomb
    import pytest
    from mm_description.errors import ConfigError

    with pytest.raises(ConfigError, match="actuators.drive"):
        parse_hardware({"extends": "paper", "actuators": {"drive": "pwm"}}, name="x")


def test_each_group_takes_its_own_drive() -> None:
    """Wheels on PWM, servos on a current loop (and the other way round): each group's torque is that of its drive
    alone, the same as a robot with that drive on every actuator."""
    from mm_sim.config import Drive

    tau, omega = (0.5 * STALL).tolist(), (0.2 * OMEGA_0).tolist()
    base = {"viscous": False, "coulomb": False}
    on_torque = Actuators(PAPER, ActuatorConfig(**base)).motor_torque(tau, omega)
    on_voltage = Actuators(PAPER, ActuatorConfig(drive=Drive.VOLTAGE, **base)).motor_torque(tau, omega)
    wheels_pwm = Actuators(PAPER, ActuatorConfig(wheel_drive=Drive.VOLTAGE, **base))
    servos_pwm = Actuators(PAPER, ActuatorConfig(drive=Drive.VOLTAGE, wheel_drive=Drive.TORQUE, **base))
    assert wheels_pwm.motor_torque(tau, omega) == on_voltage[:2] + on_torque[2:]
    assert servos_pwm.motor_torque(tau, omega) == on_torque[:2] + on_voltage[2:]
    assert on_voltage[:2] != on_torque[:2] and on_voltage[2:] != on_torque[2:]  # the drives differ here
    wheels_pwm.motor_torque((3.0 * STALL).tolist(), [0.0] * 5)
    assert wheels_pwm.saturations == 5  # each clipped actuator once, whatever its drive


def test_a_command_scale_multiplies_its_group_s_command_only() -> None:
    act = Actuators(PAPER, ActuatorConfig(wheel_command_scale=30.0, servo_command_scale=0.5, viscous=False,
                                          coulomb=False))
    tau = [0.01, -0.01, 1.0, -2.0, 0.5]
    np.testing.assert_allclose(act.motor_torque(tau, [0.0] * 5), [0.3, -0.3, 0.5, -1.0, 0.25], rtol=1e-15)
    np.testing.assert_allclose(act.motor_torque([1.0] * 5, [0.0] * 5), [STALL[0]] * 2 + [0.5] * 3)  # then saturates


def test_a_hardware_file_sets_each_group_and_refuses_what_it_cannot_be() -> None:
    import pytest

    from mm_description.errors import ConfigError
    from mm_sim.config import Drive, parse_hardware

    hw = parse_hardware({"extends": "paper", "actuators": {"drive": "voltage", "servo_drive": "torque",
                                                           "wheel_command_scale": 30}}, name="x")
    assert (hw.actuators.wheel, hw.actuators.servo) == (Drive.VOLTAGE, Drive.TORQUE)
    assert hw.actuators.wheel_command_scale == 30
    assert hw.actuators.servo is parse_hardware({"actuators": {"servo_drive": None}}, name="y").actuators.drive
    for actuators, field, allowed in (
            ({"wheels": {"drive": "voltage"}}, "actuators.wheels", "wheel_drive"),
            ({"servo_drive": "position"}, "actuators.servo_drive", "or null"),
            ({"wheel_command_scale": 0.0}, "actuators.wheel_command_scale", "(0, 1000]"),
            ({"servo_command_scale": -2}, "actuators.servo_command_scale", "(0, 1000]"),
            ({"servo_command_scale": "big"}, "actuators.servo_command_scale", "a finite number")):
        with pytest.raises(ConfigError) as err:
            parse_hardware({"extends": "paper", "actuators": actuators}, name="x")
        assert err.value.field == field and allowed in str(err.value), str(err.value)


def test_rolling_resistance_resists_the_wheels_with_the_robot_s_weight_whatever_the_coulomb_switch() -> None:
    """c_rr m g at the floor is c_rr m g r / 2 at each driven wheel: the robot of Table I, 3.2 kg, c_rr = 0.01."""
    from mm_sim.actuators import rolling_torque

    assert rolling_torque(PAPER, 0.01) == pytest.approx(0.01 * 3.2 * 9.81 * 0.05 / 2.0)
    act = Actuators(PAPER, ActuatorConfig(coulomb=False, viscous=False, rolling_resistance=0.01))
    f = act.friction([5.0, -5.0, 5.0, 5.0, 5.0])  # far past the tanh's 0.05 rad/s: the full torque
    assert f[0] == pytest.approx(-rolling_torque(PAPER, 0.01)) and f[1] == pytest.approx(rolling_torque(PAPER, 0.01))
    assert f[2:] == [0.0, 0.0, 0.0]
    plain = Actuators(PAPER, ActuatorConfig())
    assert plain.joint_torque([0.1] * 5, [1.0] * 5) == Actuators(
        PAPER, ActuatorConfig(rolling_resistance=0.0)).joint_torque([0.1] * 5, [1.0] * 5)


def test_a_rolling_resistance_outside_its_range_is_named() -> None:
    from mm_description.errors import ConfigError
    from mm_sim.config import parse_hardware

    with pytest.raises(ConfigError) as err:
        parse_hardware({"extends": "paper", "actuators": {"rolling_resistance": 0.5}}, name="x")
    assert err.value.field == "actuators.rolling_resistance" and "[0, 0.1]" in str(err.value)


def test_a_current_loop_delivers_its_demand_through_a_first_order_lag_of_its_bandwidth() -> None:
    """A step of demanded torque reaches 1 - 1/e of its value after one time constant 1 / (2 pi f_c), and all of it
    in the end; the other group, on the torque drive, delivers the demand at once."""
    from mm_sim.actuators import current_lag
    from mm_sim.config import Drive

    h, f_c = 1.0 / 2000.0, 40.0
    act = Actuators(PAPER, ActuatorConfig(servo_drive=Drive.CURRENT, servo_current_bandwidth_hz=f_c, viscous=False,
                                          coulomb=False), physics_dt=h)
    assert act.lag == (0.0, 0.0, current_lag(f_c, h), current_lag(f_c, h), current_lag(f_c, h))
    demand = [0.1, -0.1, 1.0, -2.0, 0.5]
    steps = round(1.0 / (2.0 * math.pi * f_c) / h)  # one time constant: 4 ms, 8 steps
    for _ in range(steps):
        tau = act.motor_torque(demand, [0.0] * 5)
    assert tau[:2] == demand[:2]
    np.testing.assert_allclose(np.array(tau[2:]) / demand[2:], 1.0 - (1.0 - current_lag(f_c, h)) ** steps,
                               rtol=1e-12)
    assert abs(tau[2] / demand[2] - (1.0 - math.exp(-1.0))) < 0.01  # steps * h is the time constant to 1.3 %
    for _ in range(400):
        tau = act.motor_torque(demand, [0.0] * 5)
    np.testing.assert_allclose(tau, demand, rtol=1e-12)
    act.reset()
    assert act.motor_torque(demand, [0.0] * 5)[2] == pytest.approx(current_lag(f_c, h) * demand[2], rel=1e-15)


def test_a_current_loop_lags_the_saturated_torque_and_needs_the_physics_step() -> None:
    from mm_sim.config import Drive

    on_torque = Actuators(PAPER, ActuatorConfig(viscous=False, coulomb=False))
    on_current = Actuators(PAPER, ActuatorConfig(drive=Drive.CURRENT, wheel_current_bandwidth_hz=1e5,
                                                 servo_current_bandwidth_hz=1e5, viscous=False, coulomb=False),
                           physics_dt=1.0 / 2000.0)
    tau = (3.0 * STALL).tolist()  # clipped to the stall torque, then the loop (at 100 kHz: there in one step)
    np.testing.assert_allclose(on_current.motor_torque(tau, [0.0] * 5), on_torque.motor_torque(tau, [0.0] * 5),
                               rtol=1e-12)
    assert on_current.saturations == on_torque.saturations == 5
    with pytest.raises(ValueError, match="physics_dt"):
        Actuators(PAPER, ActuatorConfig(drive=Drive.CURRENT))


def test_a_current_bandwidth_outside_its_range_is_named() -> None:
    from mm_description.errors import ConfigError
    from mm_sim.config import Drive, parse_hardware

    hw = parse_hardware({"extends": "paper", "actuators": {"servo_drive": "current",
                                                           "servo_current_bandwidth_hz": 250}}, name="x")
    assert hw.actuators.servo is Drive.CURRENT and hw.actuators.servo_current_bandwidth_hz == 250
    for value in (0.0, -5.0, 2e5):
        with pytest.raises(ConfigError) as err:
            parse_hardware({"extends": "paper", "actuators": {"wheel_current_bandwidth_hz": value}}, name="x")
        assert err.value.field == "actuators.wheel_current_bandwidth_hz" and "(0, 100000]" in str(err.value), err


def test_stribeck_friction_raises_the_servos_coulomb_level_near_rest_only() -> None:
    """Rhoban BAM's MX-64 "m2" identification: 0.056 N m Coulomb, 0.082 N m Stribeck at 1.12 rad/s, exponent 3."""
    robot = PAPER.with_overrides(servo_coulomb=0.056, servo_stribeck=0.082, servo_viscous=0.0, wheel_viscous=0.0)
    act = Actuators(robot, ActuatorConfig())
    plain = Actuators(robot.with_overrides(servo_stribeck=0.0), ActuatorConfig())
    slow, fast = [0.5] * 5, [5.0] * 5  # both far past the tanh's 0.05 rad/s
    level = 0.056 + 0.082 * math.exp(-((0.5 / 1.12) ** 3))
    np.testing.assert_allclose(act.friction(slow)[2:], [-level * math.tanh(0.5 / 0.05)] * 3, rtol=1e-12)
    np.testing.assert_allclose(act.friction(fast)[2:], plain.friction(fast)[2:], rtol=1e-9)  # exp(-89): gone
    assert act.friction(slow)[:2] == plain.friction(slow)[:2]  # the wheels have none
    assert all(f == 0.0 for f in Actuators(robot, ActuatorConfig(coulomb=False)).friction(slow))  # off with Coulomb


def test_a_negative_stribeck_friction_is_named() -> None:
    from mm_description.errors import ConfigError

    for field, value, allowed in (("servo_stribeck", -0.1, ">= 0"), ("servo_stribeck_velocity", 0.0, "> 0"),
                                  ("servo_stribeck_exponent", -1.0, "> 0")):
        with pytest.raises(ConfigError) as err:
            PAPER.with_overrides(**{field: value})
        assert err.value.field == field and allowed in str(err.value)


def _bam_frictionloss(model: str, p: dict[str, float], tau_m: float, tau_e: float, dtheta: float) -> float:
    """Rhoban BAM's ``Model.compute_frictions`` (repository Rhoban/bam, ``bam/model.py``), its friction level for the
    model `model` with the parameters `p` in this project's names, written as BAM writes it."""
    load = model in ("m3", "m4", "m5", "m6")
    directional, stribeck, quadratic = model in ("m5", "m6"), model in ("m2", "m4", "m5", "m6"), model == "m6"
    get = lambda name: p.get(name, 0.0)  # noqa: E731
    if directional:
        gearbox = abs(tau_e * get("servo_load_friction_external") - tau_m * get("servo_load_friction_motor"))
        gearbox_s = abs(tau_e * get("servo_load_friction_external_stribeck")
                        - tau_m * get("servo_load_friction_motor_stribeck"))
    else:
        gearbox = abs(tau_e - tau_m)
    coeff = math.exp(-(abs(dtheta / get("servo_stribeck_velocity")) ** get("servo_stribeck_exponent"))) \
        if stribeck else 0.0
    loss = get("servo_coulomb")
    if load:
        loss += gearbox if directional else get("servo_load_friction_motor") * gearbox
    if stribeck:
        loss += coeff * get("servo_stribeck")
        if load:
            loss += gearbox_s * coeff if directional else get("servo_load_friction_motor_stribeck") * gearbox * coeff
        if quadratic:
            enable = np.sign(tau_e) != np.sign(tau_m)
            motor_side, external_side = abs(tau_e) < abs(tau_m), abs(tau_e) > abs(tau_m)
            loss += coeff * (motor_side * get("servo_load_friction_external_quad") * abs(tau_e) ** 2
                             + external_side * get("servo_load_friction_motor_quad") * abs(tau_m) ** 2) * enable
    return loss


@pytest.mark.parametrize("model", sorted(BAM_MX64))
def test_the_servos_friction_level_is_rhoban_bams_for_each_of_its_mx64_models(model: str) -> None:
    """m1 Coulomb, m2 Stribeck, m3-m6 load-dependent: the Coulomb level of the servos equals BAM's friction budget
    for the same motor torque, external torque and rate (its m3/m4 coefficient on |tau_e - tau_m| is our k_e = k_m)."""
    p = BAM_MX64[model]
    if model in ("m3", "m4"):
        assert p.get("servo_load_friction_motor", 0.0) == p.get("servo_load_friction_external", 0.0)
        assert p.get("servo_load_friction_motor_stribeck", 0.0) == p.get("servo_load_friction_external_stribeck", 0.0)
    robot = PAPER.with_overrides(**p)
    act = Actuators(robot, ActuatorConfig())
    assert act.load_dependent == (model in ("m3", "m4", "m5", "m6"))
    rng = np.random.default_rng(3)
    for _ in range(200):
        omega = [0.0, 0.0, *rng.choice([-1.0, 1.0], 3) * rng.uniform(0.05, 4.0, 3)]
        tau_m = [0.0, 0.0, *rng.normal(0.0, 1.0, 3)]
        tau_e = [0.0, 0.0, *rng.normal(0.0, 1.0, 3)]
        if rng.random() < 0.2:  # the quadratic term's tie |tau_e| = |tau_m|
            tau_e[3] = -tau_m[3]
        f = act.friction(omega, tau_m, tau_e)
        for i in range(2, 5):
            level = -(f[i] + robot.servo_viscous * omega[i]) / math.tanh(omega[i] / 0.05)
            assert level == pytest.approx(_bam_frictionloss(model, p, tau_m[i], tau_e[i], omega[i]), rel=1e-12)


def test_a_servo_holding_a_load_feels_its_load_dependent_friction() -> None:
    """BAM's m3: a servo that holds a weight (tau_m = -tau_e) carries 2 |tau_e| through its gearbox, so its
    Coulomb level grows by 2 k |tau_e| with the load; the wheels and a servo off its Coulomb switch have none."""
    robot = PAPER.with_overrides(**BAM_MX64["m3"])
    act, k = Actuators(robot, ActuatorConfig()), robot.servo_load_friction_motor
    omega = [1.0] * 5
    levels = []
    for held in (0.0, 0.5, 1.0, 2.0):
        f = act.friction(omega, [held] * 5, [-held] * 5)
        levels.append(-(f[4] + robot.servo_viscous) / math.tanh(1.0 / 0.05))
        assert f[:2] == act.friction(omega, [0.0] * 5, [0.0] * 5)[:2]
    np.testing.assert_allclose(np.diff(levels), 2.0 * k * np.diff([0.0, 0.5, 1.0, 2.0]), rtol=1e-12)
    assert levels[0] == pytest.approx(robot.servo_coulomb, rel=1e-12)
    assert not Actuators(robot, ActuatorConfig(coulomb=False)).load_dependent
    with pytest.raises(ValueError, match="tau_e"):
        act.joint_torque([0.0] * 5, omega)


def test_a_negative_load_friction_coefficient_is_named() -> None:
    from mm_description.errors import ConfigError
    from mm_description.params import LOAD_FRICTION_FIELDS

    for field in LOAD_FRICTION_FIELDS:
        with pytest.raises(ConfigError) as err:
            PAPER.with_overrides(**{field: -0.01})
        assert err.value.field == field and ">= 0" in str(err.value)


def test_the_external_torque_at_rest_is_minus_gravity_on_each_arm_joint() -> None:
    """The arm stretched forward (q2 = q3 = 0), at rest: joint 3 carries link 3's weight at half its length, joint 2
    both links' (the links' centres of mass at their middles, the URDF's), joint 1 nothing; the wheels 0."""
    from mm_description.dynamics import Model
    from mm_sim.actuators import external_torques

    p, g = PAPER, 9.81
    nu = np.zeros(5)
    tau_e = external_torques(Model(p).terms_nu(np.array([0.3, -0.2, 0.7, 0.4, 0.0, 0.0]), nu), nu)
    expected = [0.0, 0.0, 0.0, -g * (p.m2 * p.L2 / 2 + p.m3 * (p.L2 + p.L3 / 2)), -g * p.m3 * p.L3 / 2]
    np.testing.assert_allclose(tau_e, expected, rtol=1e-9, atol=1e-12)
