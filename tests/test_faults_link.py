"""Fault matrix 3: the Zigbee link at 20 % loss and 30 ms latency, in lockstep.

A hardware file extends the paper preset: 20 % loss on both directions (commands and sensor frames)
and 30 ms (15 ticks at 500 Hz) of command latency; the paper trajectory for 4 s. Measured here
(true RMSE, PyBullet, seed 0; arm over the second half of the run):

- 20 % loss alone changes nothing measurable: x 0.109 m, y 0.0001 m, phi 0.023 rad, q1..q3 0.02,
  0.22, 0.50 deg, the same as the nominal paper preset (x 0.109, phi 0.022, q3 0.50) — the motor
  driver holds the last command, the controllers the last sensor frame.
- 20 % loss + 30 ms latency, the paper's gains: the run completes, every value stays finite and the arm stays
  within a few degrees (q1 5.3, q2 0.76, q3 0.60 deg RMSE), but the arm law goes into a limit cycle at the servo
  torque limit (|tau_1| up to 5.6 of 6 N m), and its reaction on the platform makes the wheels slip: the
  platform falls behind (x 0.82-0.84 m, y 0.44-0.45 m, phi 0.54-0.55 rad RMSE; x error -1.5 m at 4 s and
  growing; over the 40 s trajectory x 3.5 m, phi 1.9 rad: the platform is lost). This is the delay margin of eq.
  32 at the paper's gains: the sampled linear loop (2 ms ticks, differenced and 10 ms low-passed servo velocity,
  the platform free to yaw) tolerates 14 ms of command latency at the start of the paper trajectory; measured,
  14 ms with 20 % loss is harmless (x 0.106 m) and 16 ms is not (x 0.72 m). The platform bound is therefore a
  strict xfail: a known limit of the paper's gains, not a bug of the link emulation; if a change makes it pass,
  the xfail fails and the bound becomes a plain assertion.
- 20 % loss + 30 ms latency, the labelled retuned gains ``config/gains_latency_30ms.yaml`` (NOT the paper's; K =
  12 1/s, K_dr = 0.05 / 0.2 / 0.05 N m s/rad, every mode <= ~12 1/s; linear margin 40 ms): x 0.108 m, y 0.0006
  m, phi 0.021 rad, q1..q3 2.98, 0.09, 3.36 deg, no saturation (the arm torques swing by at most 0.13 N m in the
  second half, against 10.6 N m on q1 with the paper's gains). The price, without latency: q1 and q3 are 3.0 and
  3.6 deg against the paper gains' 0.02 and 0.50 (the arm is softer against the servos' Coulomb friction).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from mm_bringup.analysis import tracking
from mm_bringup.orchestration.run import RunResult, execute
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_control.gains import default_gains_path, load_gains

DURATION_S = 4.0
LOSS_AND_LATENCY = {"command_loss": 0.2, "sensor_loss": 0.2, "command_latency_s": 0.03}
RETUNED_GAINS = default_gains_path().with_name("gains_latency_30ms.yaml")
SERVO_TORQUE_LIMIT_NM = 6.0  # MX-64T stall torque (paper preset)


def _run(tmp: Path, name: str, link: dict[str, Any], *, gains: Path | None = None) -> RunResult:
    preset = tmp / f"{name}.yaml"
    preset.write_text(yaml.safe_dump({"extends": "paper", "link": link}), encoding="utf-8")
    return execute(prepare(RunOptions(hardware=str(preset), gains=gains, duration_s=DURATION_S, out=tmp / name,
                                      progress=False)))


def _arm_effort_swing(result: RunResult) -> np.ndarray:
    """Peak-to-peak arm torque q1..q3 commanded over the arm's RMSE window (second half of the run) [N m].

    The swing, not the magnitude: q2 and q3 carry their gravity torque (q2 ~0.9 N m here).
    """
    run = tracking.load_run(result.out / "bag")
    return np.ptp(run.arm_effort[run.t - run.t[0] >= 0.5 * DURATION_S], axis=0)


@pytest.fixture(scope="module")
def lossy(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    return _run(tmp_path_factory.mktemp("link"), "loss20_latency30ms", LOSS_AND_LATENCY)


@pytest.fixture(scope="module")
def lossy_retuned(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    return _run(tmp_path_factory.mktemp("link"), "loss20_latency30ms_retuned", LOSS_AND_LATENCY, gains=RETUNED_GAINS)


def test_twenty_percent_loss_alone_keeps_the_nominal_errors(tmp_path: Path) -> None:
    result = _run(tmp_path, "loss20", {"command_loss": 0.2, "sensor_loss": 0.2})
    assert result.failures == []
    m = result.metrics
    assert m["rmse_true"]["x_m"] < 0.15  # nominal paper preset over 4 s: 0.109 m (the initial arm error)
    assert m["rmse_true"]["phi_rad"] < 0.05
    for q in ("q1_deg", "q2_deg", "q3_deg"):
        assert m["rmse_true"][q] < 1.0, q


def test_loss_and_latency_the_run_completes_finite_with_the_arm_bounded(lossy: RunResult) -> None:
    # every node ends cleanly and the bag is whole; the run fails for one reason only: the platform is lost
    # (the study engine's divergence rule, the xfail below)
    assert len(lossy.failures) == 1 and lossy.failures[0].startswith("the run diverged: platform error above"), \
        lossy.failures
    assert set(lossy.exit_codes.values()) == {0}
    m = lossy.metrics
    for table in ("rmse_true", "rmse_measured", "max_abs_true"):
        assert all(math.isfinite(v) for v in m[table].values()), table
    for q in ("q1_deg", "q2_deg", "q3_deg"):
        assert m["rmse_true"][q] < 10.0, q  # measured 5.3, 0.76, 0.60 deg
    run = tracking.load_run(lossy.out / "bag")
    assert np.isfinite(run.arm_effort).all() and np.isfinite(run.wheel_effort).all()


@pytest.mark.xfail(strict=True, reason="30 ms of command latency is twice the delay margin of the arm law at the "
                   "paper's gains (14 ms): a limit cycle at the servo torque limit whose reaction makes the wheels "
                   "slip (module docstring)")
def test_loss_and_latency_the_platform_error_stays_bounded_with_the_paper_gains(lossy: RunResult) -> None:
    m = lossy.metrics
    assert m["rmse_true"]["x_m"] < 0.2  # measured 0.84 m (nominal 0.109)
    assert m["rmse_true"]["phi_rad"] < 0.1  # measured 0.54 rad (nominal 0.022)


def test_the_retuned_gains_are_labelled_and_change_only_the_arm_gains() -> None:
    text = RETUNED_GAINS.read_text(encoding="utf-8")
    assert text.startswith("# NOT THE PAPER'S GAINS.")
    paper, retuned = load_gains(), load_gains(RETUNED_GAINS)
    for a, b in ((paper.kinematic.kx, retuned.kinematic.kx), (paper.kinematic.k1, retuned.kinematic.k1),
                 (paper.kinematic.k2, retuned.kinematic.k2)):
        assert a == b
    np.testing.assert_array_equal(paper.platform.K_dv, retuned.platform.K_dv)
    np.testing.assert_array_equal(paper.computed_torque.Kp, retuned.computed_torque.Kp)
    np.testing.assert_array_equal(paper.computed_torque.Kd, retuned.computed_torque.Kd)
    assert not np.array_equal(paper.arm.K_dr, retuned.arm.K_dr)


def test_loss_and_latency_the_retuned_gains_keep_every_error_bounded(lossy_retuned: RunResult) -> None:
    r = lossy_retuned
    assert r.failures == []
    assert set(r.exit_codes.values()) == {0}
    params = yaml.safe_load((r.out / "params.yaml").read_text(encoding="utf-8"))
    assert params["arm_controller"]["ros__parameters"]["K_dr"] == [0.05, 0.2, 0.05]  # the run used the file
    m = r.metrics["rmse_true"]
    # Bounds: about 1.5x the measured values, and each one far below what the paper gains give here.
    assert m["x_m"] < 0.15  # measured 0.108 m (= nominal: the initial arm error); paper gains 0.84
    assert m["y_m"] < 0.01  # 0.0006 m; paper gains 0.44
    assert m["phi_rad"] < 0.04  # 0.021 rad; paper gains 0.54
    assert m["q1_deg"] < 4.5  # 2.98 deg; paper gains 5.3 (limit cycle)
    assert m["q2_deg"] < 0.5  # 0.09 deg
    assert m["q3_deg"] < 5.0  # 3.36 deg
    # No limit cycle: the torque swings by 0.06 / 0.13 / 0.04 N m (paper gains: 10.6 / 1.0 / 0.14 N m, q1
    # between the servo limits of +-6 N m).
    assert (_arm_effort_swing(r) < 0.05 * SERVO_TORQUE_LIMIT_NM).all()
