"""Presets load, validate, and name the offending field."""

from __future__ import annotations

import pytest

from mm_description.errors import ConfigError
from mm_description.params import PAPER
from mm_sim.config import (PRESET_NAMES, LinkConfig, OdometrySource, SensorConfig, VelocityEstimate, load_preset,
                           parse_hardware)


def test_paper_preset_is_the_section_5_hardware() -> None:
    hw = load_preset("paper")
    assert hw.robot == PAPER
    assert hw.sensors.wheel_counts_per_rev == 100 * 4 * 30
    assert hw.sensors.servo_counts_per_rev == 4096
    assert hw.sensors.velocity is VelocityEstimate.DIFFERENCING
    assert hw.sensors.odometry is OdometrySource.ENCODERS
    assert hw.link.command_latency_s == pytest.approx(0.002)  # 1.3 ms on air plus CSMA-CA backoff
    assert hw.actuators.coulomb and hw.actuators.armature and hw.actuators.speed_saturation
    assert PAPER.servo_armature == pytest.approx(4e-3)


def test_ideal_preset_is_exact_and_instantaneous() -> None:
    hw = load_preset("ideal")
    assert hw.sensors.wheel_counts_per_rev == 0 and hw.sensors.servo_counts_per_rev == 0
    assert hw.sensors.velocity is VelocityEstimate.EXACT and hw.sensors.odometry is OdometrySource.TRUTH
    link = hw.link
    assert (link.command_latency_s, link.sensor_latency_s, link.command_loss, link.sensor_loss) == (0, 0, 0, 0)
    assert not (hw.actuators.coulomb or hw.actuators.viscous or hw.actuators.torque_saturation)


def test_the_radio_in_seconds_is_rounded_up_to_whole_control_ticks() -> None:
    """A board acts on a tick boundary: a delay covers the ticks it reaches into, a send period at least one."""
    link = LinkConfig(command_latency_s=0.002, command_jitter_s=0.0035, command_period_s=0.0, sensor_latency_s=0.02,
                      sensor_period_s=0.016)
    at_125, at_500 = link.in_ticks(1 / 125), link.in_ticks(1 / 500)
    assert (at_125.command_latency_ticks, at_125.command_jitter_ticks, at_125.command_period_ticks) == (1, 1, 1)
    assert (at_125.sensor_latency_ticks, at_125.sensor_period_ticks) == (3, 2)
    assert (at_500.command_latency_ticks, at_500.command_jitter_ticks, at_500.command_period_ticks) == (1, 2, 1)
    assert (at_500.sensor_latency_ticks, at_500.sensor_period_ticks) == (10, 8)
    assert load_preset("paper").link.in_ticks(1 / 125).command_latency_ticks == 1


def test_unknown_preset_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="hardware"):
        load_preset("lab")


@pytest.mark.parametrize(("data", "field"), [
    ({"link": {"command_loss": 1.0}}, "link.command_loss"),
    ({"link": {"sensor_latency_s": -1}}, "link.sensor_latency_s"),
    ({"link": {"command_period_s": "fast"}}, "link.command_period_s"),
    ({"link": {"command_latency_ticks": 1}}, "link.command_latency_ticks"),
    ({"sensors": {"velocity": "guess"}}, "sensors.velocity"),
    ({"sensors": {"wheel_counts": 12}}, "sensors.wheel_counts"),
    ({"actuators": {"coulomb": "yes"}}, "actuators.coulomb"),
    ({"robot": {"servo_armature": -1.0}}, "robot.servo_armature"),
    ({"radio": {}}, "radio"),
])
def test_invalid_fields_name_field_value_and_range(data: dict, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_hardware(data, name="x", source="test.yaml")
    assert err.value.field == field
    assert "test.yaml" in str(err.value)


def test_overrides_reach_the_robot_parameters() -> None:
    hw = parse_hardware({"robot": {"servo_coulomb": 0.0}}, name="x")
    assert hw.robot.servo_coulomb == 0.0


def test_dataclasses_are_frozen_and_validate_directly() -> None:
    with pytest.raises(ConfigError):
        SensorConfig(velocity_filter_tau_s=float("nan"))
    link = LinkConfig()
    with pytest.raises(AttributeError):
        link.command_loss = 0.5  # type: ignore[misc]


def test_a_preset_can_extend_another_section_by_section() -> None:
    from mm_sim.config import load_preset

    base, derived = load_preset("paper"), load_preset("paper_no_coulomb")
    assert base.actuators.coulomb and not derived.actuators.coulomb
    assert derived.actuators.viscous == base.actuators.viscous
    assert derived.sensors == base.sensors and derived.link == base.link


def test_extending_an_unknown_preset_is_refused() -> None:
    from mm_sim.config import parse_hardware

    with pytest.raises(ConfigError, match="extends"):
        parse_hardware({"extends": "nope"}, name="x")


def test_the_paper_preset_gives_every_uncertain_value_a_sourced_range_holding_todays_value() -> None:
    hw = load_preset("paper")
    keys = {r.key for r in hw.ranges}
    assert {"robot.servo_armature", "robot.servo_coulomb", "robot.wheel_coulomb", "robot.wheel_viscous",
            "hardware.link.command_latency_s", "hardware.actuators.drive"} <= keys
    for name in ("paper", "paper_no_coulomb", "paper_fitted"):  # every shipped value lies inside its range
        preset = load_preset(name)
        for r in hw.ranges:
            assert len(r.source) > 20, r.key
            today = preset.value_of(r.key)
            assert (r.low <= today <= r.high) if not r.choices else today in r.choices, (name, r.key)


@pytest.mark.parametrize(("ranges", "field", "allowed"), [
    ({"robot.wheel_colomb": {"range": [0, 1], "source": "x"}}, "ranges.robot.wheel_colomb", "RobotParams field"),
    ({"robot.wheel_coulomb": {"range": [0.05, 0.0], "source": "x"}}, "ranges.robot.wheel_coulomb.range", "low < high"),
    ({"robot.wheel_coulomb": {"range": [0.0, 0.05]}}, "ranges.robot.wheel_coulomb", "source"),
    ({"hardware.actuators.drive": {"choice": ["voltage"], "source": "x"}}, "ranges.hardware.actuators.drive.choice",
     "two or more"),
])
def test_a_bad_range_names_its_key_and_what_is_allowed(ranges: dict, field: str, allowed: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_hardware({"extends": "paper", "ranges": ranges}, name="x", source="bad.yaml")
    assert err.value.field == field and allowed in err.value.allowed and err.value.source == "bad.yaml"


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_every_preset_loads_with_its_chassis_below_the_arm_mount(name: str) -> None:
    robot = load_preset(name).robot
    assert 0.0 < robot.chassis_height < robot.mount_height
