"""Fault matrix 3 (issue 6): the Zigbee link at 20 % loss and 30 ms latency, in lockstep.

A hardware file extends the paper preset: 20 % loss on both directions (commands and sensor frames)
and 30 ms (15 ticks at 500 Hz) of command latency; the paper trajectory for 4 s. Measured here
(true RMSE, PyBullet, seed 0):

- 20 % loss alone changes nothing measurable: x 0.109 m, y 0.0001 m, phi 0.023 rad, q1..q3 0.02,
  0.22, 0.50 deg, the same as the nominal paper preset (x 0.109, phi 0.022, q3 0.50) — the motor
  driver holds the last command, the controllers the last sensor frame.
- 20 % loss + 30 ms latency: the run completes, every value stays finite and the arm stays within
  a few degrees (q1 5.4, q2 0.65, q3 0.58 deg RMSE), but the arm law at the paper's gains goes into a
  limit cycle at the servo torque limit (|tau| ~5.3 of 6 N m), and its reaction on the platform makes
  the wheels slip: the platform falls behind (x 0.98 m, y 0.54 m, phi 0.51 rad RMSE; its error grows
  about 0.4 m/s). 10 ms of latency is still harmless (x 0.12 m). The platform bound is therefore a
  strict xfail: a known limit of the paper's gains, not a bug of the link emulation; if a change makes
  it pass, the xfail fails and the bound becomes a plain assertion.
"""

from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from mm_bringup import analysis
from mm_bringup.run import RunOptions, RunResult, execute, prepare

DURATION_S = 4.0


def _domain() -> int:
    return random.SystemRandom().randint(120, 232)


def _run(tmp: Path, name: str, link: dict[str, Any]) -> RunResult:
    preset = tmp / f"{name}.yaml"
    preset.write_text(yaml.safe_dump({"extends": "paper", "link": link}), encoding="utf-8")
    return execute(prepare(RunOptions(hardware=str(preset), duration_s=DURATION_S, out=tmp / name,
                                      domain_id=_domain(), progress=False)))


@pytest.fixture(scope="module")
def lossy(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    return _run(tmp_path_factory.mktemp("link"), "loss20_latency30ms",
                {"command_loss": 0.2, "sensor_loss": 0.2, "command_latency_ticks": 15})


def test_twenty_percent_loss_alone_keeps_the_nominal_errors(tmp_path: Path) -> None:
    result = _run(tmp_path, "loss20", {"command_loss": 0.2, "sensor_loss": 0.2})
    assert result.failures == []
    m = result.metrics
    assert m["rmse_true"]["x_m"] < 0.15  # nominal paper preset over 4 s: 0.109 m (the initial arm error)
    assert m["rmse_true"]["phi_rad"] < 0.05
    for q in ("q1_deg", "q2_deg", "q3_deg"):
        assert m["rmse_true"][q] < 1.0, q


def test_loss_and_latency_the_run_completes_finite_with_the_arm_bounded(lossy: RunResult) -> None:
    assert lossy.failures == []
    assert set(lossy.exit_codes.values()) == {0}
    m = lossy.metrics
    for table in ("rmse_true", "rmse_measured", "max_abs_true"):
        assert all(math.isfinite(v) for v in m[table].values()), table
    for q in ("q1_deg", "q2_deg", "q3_deg"):
        assert m["rmse_true"][q] < 10.0, q  # measured 5.4, 0.65, 0.58 deg
    run = analysis.load_run(lossy.out / "bag")
    assert np.isfinite(run.arm_effort).all() and np.isfinite(run.wheel_effort).all()


@pytest.mark.xfail(strict=True, reason="30 ms of command latency drives the arm law at the paper's gains into a "
                   "limit cycle whose reaction makes the wheels slip (module docstring)")
def test_loss_and_latency_the_platform_error_stays_bounded(lossy: RunResult) -> None:
    m = lossy.metrics
    assert m["rmse_true"]["x_m"] < 0.2
    assert m["rmse_true"]["phi_rad"] < 0.1
