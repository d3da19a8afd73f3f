"""The steady errors of mm_control.bounds against runs of the exact-model plant: a straight line at constant
speed with the arm's base joint turning at a constant rate, wheel and servo friction on, everything else ideal
(exact sensors, no delay). The formulas are what the paper's laws leave against friction they do not model; the
runs are the laws and the plant as the graph runs them (the in-process engine)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mm_bringup.orchestration.inprocess import InProcessLoop
from mm_control.bounds import arm_lag, largest_friction, platform_lag, wheel_force
from mm_control.gains import load_gains
from mm_control.platform import kanayama_errors
from mm_description.params import PAPER
from mm_sim.config import load_preset

V_R = 0.1  #: forward speed of the line [m/s]
Q1_RATE = 0.08  #: rate of the arm's base joint [rad/s]
DURATION_S = 30.0
STEADY_FROM_S = 22.0  #: the platform's slowest mode (M11 / K_dv,11, about 4 s) has decayed by then


def _trajectory(tmp_path: Path) -> Path:
    doc = {"name": "friction_line", "description": "line at 0.1 m/s; q1 turning at 0.08 rad/s",
           "duration": DURATION_S, "elbow": "down",
           "platform": {"x": [{"poly": [0.0, V_R]}], "y": 0.0},
           "end_effector": {"frame": "cylindrical", "azimuth": [{"poly": [-1.2, Q1_RATE]}],
                            "radius": [{"poly": [0.2]}], "z": [{"poly": [0.42]}]},
           "initial_state": {"platform_error": [0.0, 0.0, 0.0], "platform_velocity": [0.0, 0.0],
                             "arm_error": [0.0, 0.0, 0.0], "arm_velocity": [0.0, 0.0, 0.0]}}
    path = tmp_path / "friction_line.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("friction", [
    {"wheel_coulomb": 0.02, "wheel_viscous": 0.002, "servo_coulomb": 0.09, "servo_viscous": 0.012},
    {"wheel_coulomb": 0.005, "wheel_viscous": 0.0, "servo_coulomb": 0.05, "servo_viscous": 0.0},
], ids=["paper", "low"])
def test_the_steady_errors_are_the_bounds_on_the_exact_model(tmp_path: Path, friction: dict[str, float]) -> None:
    ideal = load_preset("ideal")
    hw = dataclasses.replace(ideal, actuators=dataclasses.replace(ideal.actuators, viscous=True, coulomb=True))
    robot = PAPER.with_overrides(**friction)
    loop = InProcessLoop(plant="model", hardware=hw, robot=robot, trajectory=str(_trajectory(tmp_path)))
    dt = 1.0 / loop.control_rate_hz
    e_x, e_1 = [], []
    for k in range(round(DURATION_S * loop.control_rate_hz)):
        loop.step()
        t = (k + 1) * dt
        if t < STEADY_FROM_S:
            continue
        truth = loop.sim.plant.state()
        ref = loop.traj.reference(t)
        e_x.append(float(kanayama_errors(truth.q[:3], ref.platform)[0]))
        e_1.append(float(ref.arm.q_r_des[0] - truth.q[3]))
    gains = load_gains()
    smooth = math.tanh(Q1_RATE / hw.actuators.coulomb_velocity_scale)  # the plant's Coulomb at this speed
    want_x = platform_lag(wheel_force(friction["wheel_coulomb"], friction["wheel_viscous"], V_R, robot.r),
                          gains.platform, gains.kinematic)
    want_1 = arm_lag([friction["servo_coulomb"] * smooth + friction["servo_viscous"] * Q1_RATE], gains.arm)[0]
    assert np.mean(e_x) == pytest.approx(want_x, rel=0.01), (np.mean(e_x), np.ptp(e_x), want_x)
    assert np.mean(e_1) == pytest.approx(want_1, rel=0.01), (np.mean(e_1), np.ptp(e_1), want_1)
    # the inverse: the friction that allows the measured error is the one the run had
    allowed = largest_friction(float(np.mean(e_x)), gains.platform, gains.kinematic)
    assert allowed["F_v"] == pytest.approx(wheel_force(friction["wheel_coulomb"], friction["wheel_viscous"], V_R,
                                                       robot.r), rel=0.01)
