"""Gains: the paper's Section 5 values are the shipped defaults; invalid gains are refused by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mm_description.errors import ConfigError

from mm_control.gains import (
    ArmGains,
    ComputedTorqueGains,
    KinematicGains,
    PlatformGains,
    default_gains_path,
    load_gains,
    node_parameters,
)


def test_shipped_gains_are_the_papers_section_5_values() -> None:
    g = load_gains()
    assert (g.kinematic.kx, g.kinematic.k1, g.kinematic.k2) == (1.5, 6.5, 1.2)
    np.testing.assert_array_equal(g.platform.K_dv, np.diag([3.9, 0.09]))
    np.testing.assert_array_equal(g.arm.K, np.diag([17.5, 25.0, 15.2]))
    np.testing.assert_array_equal(g.arm.K_dr, np.diag([0.5, 0.1, 0.1]))
    np.testing.assert_array_equal(g.computed_torque.Kp, np.diag([15, 15, 3, 50, 105, 85]))
    np.testing.assert_array_equal(g.computed_torque.Kd, np.diag([0.01, 0.01, 0.03, 15, 0.06, 0.105]))


def test_paper_computed_torque_gains_are_nearly_undamped_except_q1() -> None:
    zeta = load_gains().computed_torque.damping_ratios
    np.testing.assert_allclose(zeta, [0.00129, 0.00129, 0.00866, 1.0607, 0.00293, 0.00569], rtol=2e-3)


def test_K_is_shared_by_the_platform_and_arm_sections_through_the_wildcard() -> None:
    assert node_parameters("platform_controller")["K"] == [17.5, 25.0, 15.2]
    assert node_parameters("arm_controller")["K"] == [17.5, 25.0, 15.2]
    assert "kx" not in node_parameters("arm_controller")


def test_gain_matrices_are_read_only() -> None:
    g = load_gains()
    with pytest.raises(ValueError):
        g.arm.K[0, 0] = 1.0


@pytest.mark.parametrize("value", [0.0, -1.5, float("nan"), float("inf"), "1.5", True])
def test_kinematic_gain_must_be_a_positive_finite_number(value: object) -> None:
    with pytest.raises(ConfigError) as info:
        KinematicGains(kx=1.5, k1=value, k2=1.2)  # type: ignore[arg-type]
    assert info.value.field == "k1"
    assert "> 0" in str(info.value) and "k1" in str(info.value)


@pytest.mark.parametrize(
    ("value", "hint"),
    [
        ([3.9], "2 finite numbers"),  # wrong length
        ([3.9, 0.0], "eigenvalue"),  # not positive definite
        ([[3.9, 1.0], [0.0, 0.09]], "not symmetric"),
        ([[1.0, 2.0], [2.0, 1.0]], "eigenvalue"),  # symmetric, indefinite
        ([3.9, float("nan")], "finite"),
        ("diag", "finite"),
    ],
)
def test_K_dv_must_be_symmetric_positive_definite(value: object, hint: str) -> None:
    with pytest.raises(ConfigError) as info:
        PlatformGains(K_dv=value)  # type: ignore[arg-type]
    assert info.value.field == "K_dv"
    assert hint in str(info.value)


def test_matrix_gains_accept_diagonal_full_and_flat_forms() -> None:
    full = [[2.0, 0.5], [0.5, 1.0]]
    np.testing.assert_array_equal(PlatformGains(K_dv=full).K_dv, full)
    np.testing.assert_array_equal(PlatformGains(K_dv=[2.0, 0.5, 0.5, 1.0]).K_dv, full)
    np.testing.assert_array_equal(PlatformGains(K_dv=[2.0, 1.0]).K_dv, np.diag([2.0, 1.0]))


def test_arm_and_computed_torque_gains_name_the_offending_field() -> None:
    with pytest.raises(ConfigError, match="K_dr"):
        ArmGains(K=[17.5, 25.0, 15.2], K_dr=[0.5, -0.1, 0.1])
    with pytest.raises(ConfigError, match="K = "):
        ArmGains(K=[17.5, 25.0], K_dr=[0.5, 0.1, 0.1])
    with pytest.raises(ConfigError, match="Kd"):
        ComputedTorqueGains(Kp=[15, 15, 3, 50, 105, 85], Kd=[0.01, 0.01, 0.03, 15, 0.06])


def test_load_gains_names_file_and_parameter_of_a_bad_value(tmp_path: Path) -> None:
    text = default_gains_path().read_text(encoding="utf-8").replace("k2: 1.2", "k2: -1.2")
    bad = tmp_path / "gains.yaml"
    bad.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_gains(bad)
    assert info.value.field == "k2" and info.value.value == -1.2 and str(bad) in str(info.value)


def test_load_gains_reports_a_missing_parameter(tmp_path: Path) -> None:
    text = default_gains_path().read_text(encoding="utf-8").replace("    K_dr: [0.5, 0.1, 0.1]\n", "    other: 1.0\n")
    bad = tmp_path / "gains.yaml"
    bad.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match="arm_controller.K_dr"):
        load_gains(bad)


def test_load_gains_refuses_unreadable_or_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="readable"):
        load_gains(tmp_path / "missing.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("platform_controller: [unclosed\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="valid YAML"):
        load_gains(broken)
