"""The control-rate finding: the arm's fastest mode with and without the servo armature."""

from __future__ import annotations

import pytest

from mm_description.errors import ConfigError
from mm_description.params import PAPER
from mm_sim.rate import arm_mode_rate, control_rate_warning


def test_bare_arm_modes_reach_about_1600_per_second() -> None:
    assert 1400.0 < arm_mode_rate(PAPER, armature=False) < 2000.0


def test_servo_armature_brings_them_to_about_120_per_second() -> None:
    assert 100.0 < arm_mode_rate(PAPER, armature=True) < 140.0


def test_warning_at_500_hz_only_without_armature() -> None:
    assert control_rate_warning(500.0, PAPER, armature=True) is None
    text = control_rate_warning(500.0, PAPER, armature=False)
    assert text is not None and "500 Hz" in text
    assert control_rate_warning(100.0, PAPER, armature=True) is not None


def test_K_dr_is_validated() -> None:
    with pytest.raises(ConfigError, match="K_dr"):
        arm_mode_rate(PAPER, armature=True, K_dr=(0.5, -0.1, 0.1))
