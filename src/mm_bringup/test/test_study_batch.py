"""The batched study engine gives every sample the metrics the scalar engine gives it (1e-9 relative)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mm_bringup.study.batch import BatchLoop, Unsupported, run_samples, unsupported
from mm_bringup.study.engine import SampleConfig, run_sample

#: One control tick at the default rate [s]: the radio's times below are whole ticks of it.
DT = 1.0 / SampleConfig().control_rate

SAMPLES = [
    SampleConfig(plant="model", duration=0.1, robot={"payload_mass": 0.2, "d": 0.03}, model={"mass_scale": 1.1}),
    SampleConfig(plant="model", duration=0.06, model={"m2": 0.6},
                 gain_overrides={"platform_controller": {"kx": 3.0}}),
    SampleConfig(plant="model", duration=0.1, hardware="ideal", robot={"mass_scale": 0.9}),
    SampleConfig(plant="model", duration=0.1, hardware_overrides={"link": {"sensor_latency_s": 2 * DT,
                                                                           "command_latency_s": 3 * DT}}),
    SampleConfig(plant="model", duration=0.1, initial_state={"arm_error[0]": 0.0, "platform_error[2]": 0.05}),
]


def _numbers(metrics: dict, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out.update(_numbers(value, f"{prefix}{key}."))
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and key != "wall_s":
            out[prefix + key] = float(value)
    return out


#: The computed-torque baseline (Section 5) on mixed robots, models, gains and latencies.
COMPUTED_TORQUE = [
    SampleConfig(plant="model", controller="computed_torque", duration=0.1, robot={"payload_mass": 0.2, "d": 0.03},
                 model={"mass_scale": 1.1}),
    SampleConfig(plant="model", controller="computed_torque", duration=0.06, model={"m2": 0.6},
                 gain_overrides={"computed_torque_controller": {"Kp": [20.0, 15.0, 3.0, 50.0, 105.0, 85.0]}}),
    SampleConfig(plant="model", controller="computed_torque", duration=0.1, hardware="ideal"),
    SampleConfig(plant="model", controller="computed_torque", duration=0.1,
                 hardware_overrides={"link": {"sensor_latency_s": 2 * DT, "command_latency_s": 3 * DT}}),
]


def assert_batched_equals_scalar(samples: list[SampleConfig]) -> None:
    """Every sample's metrics on the batched engine are the scalar engine's (run_sample) to 1e-9 relative."""
    for cfg, batched in zip(samples, run_samples(samples)):
        scalar = run_sample(cfg)
        assert batched["reason"] == scalar["reason"]
        a, b = _numbers(scalar), _numbers(batched)
        assert a.keys() == b.keys()
        assert a["ticks"] == round(cfg.duration * cfg.control_rate)
        for key, value in a.items():
            if math.isnan(value):
                assert math.isnan(b[key]), key
            else:
                assert abs(b[key] - value) <= 1e-9 * abs(value), (key, value, b[key])


def test_batched_metrics_equal_the_scalar_engine_on_every_sample() -> None:
    assert_batched_equals_scalar(SAMPLES)


def test_batched_computed_torque_metrics_equal_the_scalar_engine_on_every_sample() -> None:
    assert_batched_equals_scalar(COMPUTED_TORQUE)


def test_a_rerun_is_held_to_the_tolerance_of_the_engine_that_produced_the_row() -> None:
    from mm_bringup.study.engine import BATCHED, IN_PROCESS, flatten, rerun_differences

    batched, = run_samples([SampleConfig(plant="model", duration=0.04)])
    scalar = run_sample(SampleConfig(plant="model", duration=0.04))
    assert (batched["engine"], scalar["engine"]) == (BATCHED, IN_PROCESS)
    ours = flatten(scalar)  # the graph's metrics are the in-process engine's, bit for bit
    assert rerun_differences(ours, batched) == ({}, BATCHED, 1e-9)
    assert rerun_differences(ours, scalar) == ({}, IN_PROCESS, 0.0)
    off = {**ours, "rmse_true.x_m": ours["rmse_true.x_m"] * (1.0 + 1e-12)}
    assert rerun_differences(off, batched)[0] == {}
    assert set(rerun_differences(off, scalar)[0]) == {"rmse_true.x_m"}  # the in-process row: bit for bit
    far = {**ours, "rmse_true.x_m": ours["rmse_true.x_m"] * (1.0 + 1e-7)}
    assert set(rerun_differences(far, batched)[0]) == {"rmse_true.x_m"}
    untagged = {k: v for k, v in batched.items() if k != "engine"}
    assert rerun_differences(ours, untagged)[1:] == (IN_PROCESS, 0.0)


def test_what_the_batch_does_not_run_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    from dataclasses import replace

    from mm_bringup.study import batch
    from mm_control import registry

    assert unsupported(SAMPLES[0]) == "" and unsupported(COMPUTED_TORQUE[0]) == ""
    assert "plant 'pybullet'" in unsupported(SampleConfig(plant="pybullet"))
    unbatched = replace(registry.get("computed_torque"), batch=None)
    monkeypatch.setattr(batch, "get_controller", lambda name, option: unbatched)
    assert "no batched step" in unsupported(COMPUTED_TORQUE[0])
    monkeypatch.undo()
    with pytest.raises(Unsupported, match=r"sample 1: plant 'pybullet'"):
        BatchLoop([SAMPLES[0], SampleConfig(plant="pybullet")])


def _random_radio(rng: np.random.Generator) -> dict[str, Any]:
    """A radio of the supported dimensions [s]: latency (the command's up to past the 0.1 s watchdog), jitter, loss,
    send period (the command's up to past the watchdog) on both links, off and on whole ticks."""
    return {"command_latency_s": float(rng.choice([0.0, DT, 0.7 * DT, 3 * DT, 0.1, 0.114])),
            "command_jitter_s": float(rng.integers(0, 4) * DT), "command_loss": float(rng.choice([0.0, 0.1, 0.4])),
            "command_period_s": float(rng.choice([0.0, 2 * DT, 3 * DT, 0.12])),
            "sensor_latency_s": float(rng.integers(0, 4) * DT), "sensor_jitter_s": float(rng.integers(0, 4) * DT),
            "sensor_loss": float(rng.choice([0.0, 0.2, 0.5])), "sensor_period_s": float(rng.integers(0, 4) * DT)}


def _random_actuators(rng: np.random.Generator) -> dict[str, Any]:
    """Drives per group (or the shared one), command scales, rolling resistance, current-loop bandwidths."""
    drives = ["torque", "voltage", "current"]
    return {"drive": str(rng.choice(drives)), "wheel_drive": rng.choice([None, *drives]),
            "servo_drive": rng.choice([None, *drives]), "wheel_command_scale": float(rng.choice([1.0, 0.5, 30.0])),
            "servo_command_scale": float(rng.choice([1.0, 0.3, 4.0])),
            "rolling_resistance": float(rng.choice([0.0, 0.01])),
            "wheel_current_bandwidth_hz": float(rng.choice([20.0, 1000.0])),
            "servo_current_bandwidth_hz": float(rng.choice([20.0, 1000.0]))}


@pytest.mark.parametrize("controller", ["decentralized", "computed_torque"])
def test_batched_metrics_equal_the_scalar_engine_on_random_radios(controller: str) -> None:
    """Random radios, drives and command scales, seeds, presets and robots with and without the servos' Stribeck and
    load-dependent friction (0.2 s each, seeded): every sample's
    metrics, its losses and its watchdog trips are the scalar engine's."""
    rng = np.random.default_rng({"decentralized": 23, "computed_torque": 29}[controller])
    samples = [SampleConfig(plant="model", controller=controller, duration=0.2, seed=int(rng.integers(0, 1000)),
                            hardware=str(rng.choice(["paper", "ideal"])),
                            hardware_overrides={"link": _random_radio(rng), "actuators": _random_actuators(rng)},
                            robot={"mass_scale": float(rng.uniform(0.9, 1.1)),
                                   "servo_stribeck": float(rng.choice([0.0, 0.08])),
                                   "servo_load_friction_motor": float(rng.choice([0.0, 0.3])),
                                   "servo_load_friction_external_stribeck": float(rng.choice([0.0, 0.2]))})
               for _ in range(4)]
    stale = [{"command_period_s": 0.12, "command_loss": 0.3, "sensor_jitter_s": 2 * DT, "sensor_loss": 0.3},
             {"command_latency_s": 0.114, "command_jitter_s": 2 * DT, "command_loss": 0.1, "sensor_latency_s": DT}]
    samples += [SampleConfig(plant="model", controller=controller, duration=0.2, seed=5 + i,
                             hardware_overrides={"link": link}) for i, link in enumerate(stale)]
    assert_batched_equals_scalar(samples)
    # the last two samples' commands go stale (a send period, a latency past the watchdog's 0.1 s): their
    # drivers apply zero, as the scalar ones do
    assert all(m["watchdog_trips"] > 0 for m in run_samples(samples[-2:]))


def test_the_runner_batches_the_exact_model_samples_and_runs_the_others_alone() -> None:
    from mm_bringup.study.runner import batch_groups

    todo = [(i, "decentralized", SampleConfig(plant="model", duration=0.1)) for i in range(5)]
    todo += [(5, "decentralized", SampleConfig(plant="pybullet")),
             (6, "computed_torque", SampleConfig(plant="pybullet", controller="computed_torque")),
             (7, "decentralized", SampleConfig(plant="model", control_rate=250.0)),
             (8, "computed_torque", SampleConfig(plant="model", controller="computed_torque"))]
    batches, single = batch_groups(todo, workers=2)
    assert [[i for i, _, _ in b] for b in batches] == [[0, 1, 2], [3, 4], [7], [8]]
    assert [i for i, _, _ in single] == [5, 6]


def test_a_batch_that_cannot_run_falls_back_to_each_sample_alone() -> None:
    from mm_bringup.study.runner import run_batch_task

    rows = run_batch_task([SampleConfig(plant="model", trajectory="no_such_trajectory", duration=0.02).as_dict()])
    assert rows[0]["diverged"] and rows[0]["reason"].startswith("error:")
    assert "no_such_trajectory" in rows[0]["batch_fallback"]


def test_the_divergence_rules_name_the_first_broken_one_per_sample() -> None:
    from mm_bringup.study.batch import ROW_WIDTH
    from mm_bringup.study.engine import DivergenceMonitor

    rows = [[0.0] * ROW_WIDTH for _ in range(5)]
    for row in rows:
        row[0] = 2e9  # t = 2 s
        row[20] = row[49] = 0.5  # q2 and its reference (inside its limits)
    rows[1][41] = 1.5  # platform reference 1.5 m ahead
    rows[2][43] = 2.0  # heading reference 2 rad off
    rows[3][23] = rows[3][50] = 3.0  # q3 beyond its limit, on its reference
    rows[4][1] = math.nan
    monitor = DivergenceMonitor(0.002, [0] * 5)
    reasons = monitor.update(rows, [0, 0, 0, 0, 0])
    assert reasons[0] == ""
    assert reasons[1].startswith("platform error above 1.0 m at t = 2.000 s")
    assert reasons[2].startswith("heading error above 90 deg")
    assert reasons[3].startswith("q3 = 3.000 rad outside its limits")
    assert reasons[4].startswith("non-finite state")
    saturated = DivergenceMonitor(1.0, [0])
    assert saturated.update(rows[:1], [1]) == [""]
    assert saturated.update(rows[:1], [2])[0].startswith("actuators saturated at every tick for 2.0 s")


def test_the_engines_rows_agree_over_a_short_run_and_the_gap_is_reported_per_second() -> None:
    from mm_bringup.study.batch import engine_gap

    cfg = SampleConfig(plant="model", duration=30 * DT, hardware="paper", robot={"servo_coulomb": 0.2})
    gap = engine_gap(cfg, period_s=10 * DT)
    assert [t for t, _ in gap] == pytest.approx([10 * DT, 20 * DT, 30 * DT])
    assert all(0.0 <= g < 1e-9 for _, g in gap), gap


@pytest.mark.parametrize("samples", [SAMPLES, COMPUTED_TORQUE], ids=["decentralized", "computed_torque"])
def test_a_samples_batched_metrics_do_not_depend_on_the_batch_it_ran_in(samples: list[SampleConfig]) -> None:
    """The study's table is the same bit for bit with any batch size (and so with any number of workers, which
    only changes how the samples are split into batches): together, alone, or two by two."""
    together = [_numbers(m) for m in run_samples(samples)]
    alone = [_numbers(run_samples([cfg])[0]) for cfg in samples]
    pairs = [_numbers(m) for k in range(0, len(samples), 2) for m in run_samples(samples[k:k + 2])]
    for i, cfg in enumerate(samples):
        for split in (alone, pairs):
            assert split[i].keys() == together[i].keys()
            differ = {k: (v, split[i][k]) for k, v in together[i].items()
                      if not (v == split[i][k] or (math.isnan(v) and math.isnan(split[i][k])))}
            assert differ == {}, (i, cfg, differ)
