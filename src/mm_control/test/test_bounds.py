"""mm_control.bounds: the largest friction an error allows is the friction that leaves that error."""

from __future__ import annotations

import math

import pytest

from mm_control.bounds import arm_lag, largest_friction, platform_lag, rolling_force, wheel_force
from mm_control.gains import load_gains


def test_the_largest_friction_of_a_lag_is_the_friction_that_leaves_it() -> None:
    g = load_gains()
    F = wheel_force(0.02, 0.002, 0.075, 0.05)
    assert F == pytest.approx(40.0 * (0.02 + 0.002 * 1.5))  # 2 / r (tau_c + b v_r / r)
    tau = (0.09, 0.05, 0.03)
    lags = arm_lag(tau, g.arm)
    out = largest_friction(platform_lag(F, g.platform, g.kinematic), g.platform, g.kinematic, arm_errors=lags,
                           arm=g.arm)
    assert out["F_v"] == pytest.approx(F)
    assert [out[f"tau_{i}"] for i in (1, 2, 3)] == pytest.approx(tau)
    # a stiffer loop lags less: the lag falls as K_dv,11 k_x grows
    assert platform_lag(F, g.platform, g.kinematic) == pytest.approx(F / 5.85)


@pytest.mark.parametrize("bad", [-0.01, math.nan, math.inf])
def test_an_error_that_is_not_a_finite_non_negative_length_is_named(bad: float) -> None:
    g = load_gains()
    with pytest.raises(ValueError, match=r"error_x = .*; allowed: a finite error >= 0 \[m\]"):
        largest_friction(bad, g.platform, g.kinematic)
    with pytest.raises(ValueError, match="arm_errors need the arm's gains"):
        largest_friction(0.01, g.platform, g.kinematic, arm_errors=[0.01])


def test_a_command_scale_divides_each_lag_and_rolling_resistance_adds_its_weight() -> None:
    g = load_gains()
    F = wheel_force(0.02, 0.002, 0.075, 0.05) + rolling_force(0.01, 3.5)
    assert rolling_force(0.01, 3.5) == pytest.approx(0.01 * 3.5 * 9.81)
    assert platform_lag(F, g.platform, g.kinematic, 16.0) == pytest.approx(platform_lag(F, g.platform, g.kinematic)
                                                                            / 16.0)
    assert arm_lag((0.09,) * 3, g.arm, 4.0) == pytest.approx([e / 4.0 for e in arm_lag((0.09,) * 3, g.arm)])
