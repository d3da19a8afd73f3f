"""The study file's validation and the three samplers (no Ray, no simulation)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import stats

from mm_bringup.study.runner import prepare, sample_config, typed_values
from mm_bringup.study.sampling import draw
from mm_bringup.study.spec import parse_study
from mm_description.errors import ConfigError

TINY = {"name": "tiny", "seed": 3, "samples": 3, "sampler": "random",
        "base": {"trajectory": "paper", "hardware": "paper_no_coulomb", "plant": "model", "duration": 1.0},
        "controllers": ["decentralized", "computed_torque"],
        "vary": {"model.mass_scale": {"uniform": [0.9, 1.1]}}}


def study(**changes: object) -> dict:
    doc = yaml.safe_load(yaml.safe_dump(TINY))
    doc.update(changes)
    return doc


def test_the_issue_file_parses_as_written() -> None:
    spec = parse_study(TINY, source="tiny.yaml")
    assert spec.samples == 3 and spec.controllers == ("decentralized", "computed_torque")
    assert [d.key for d in spec.vary] == ["model.mass_scale"]


@pytest.mark.parametrize(("changes", "field", "allowed"), [
    ({"sampels": 3}, "sampels", "did you mean 'samples'"),
    ({"sampler": "sobol"}, "sampler", "random"),
    ({"samples": 0}, "samples", "[1, 1e+06]"),
    ({"controllers": ["decentralised"]}, "controllers", "computed_torque"),
    ({"vary": {"model.mass_scael": {"uniform": [0.9, 1.1]}}}, "vary.model.mass_scael", "did you mean 'mass_scale'"),
    ({"vary": {"model.mass_scale": {"uniform": [1.1, 0.9]}}}, "vary.model.mass_scale.uniform", "low < high"),
    ({"vary": {"model.mass_scale": {"gauss": [1, 0.1]}}}, "vary.model.mass_scale.gauss", "normal"),
    ({"vary": {"model.mass_scale": {"normal": [1.0, -0.1]}}}, "vary.model.mass_scale.normal", "std > 0"),
    ({"vary": {"hardware.link.latency": {"uniform": [0, 3]}}}, "vary.hardware.link.latency", "command_latency_s"),
    ({"vary": {"gains.platform_controller.kz": {"uniform": [1, 2]}}}, "vary.gains.platform_controller.kz", "kx"),
    ({"vary": {"gains.arm_controller.K[0]": {"uniform": [1, 2]}}}, "vary.gains.arm_controller.K[0]", "gains.all.K"),
    ({"vary": {"gains.smc_arm_controller.eta": {"uniform": [0.1, 0.3]}}}, "vary.gains.smc_arm_controller.eta",
     "node one of ['platform_controller', 'arm_controller', 'computed_torque_controller', 'all']"),
    ({"vary": {"model.d": {"values": [0.0, 0.01]}}}, "vary.model.d.values", "3 values"),
    ({"base": {"plant": "mujoco"}}, "base.plant", "pybullet or model"),
    ({"base": {"duraton": 1.0}}, "base.duraton", "did you mean 'duration'"),
    ({"vary": {"trajectory.initial_state.arm_error[3]": {"uniform": [-0.1, 0.1]}}},
     "vary.trajectory.initial_state.arm_error[3]", "arm_error[i], i in 0..2"),
    ({"vary": {"trajectory.duration": {"uniform": [10, 20]}}}, "vary.trajectory.duration",
     "trajectory.initial_state.platform_error[i]"),
])
def test_a_bad_study_file_names_file_field_value_and_what_is_allowed(changes: dict, field: str, allowed: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_study(study(**changes), source="bad.yaml")
    assert err.value.field == field
    assert err.value.source == "bad.yaml"
    assert allowed in err.value.allowed


def test_controllers_all_is_every_registered_controller_the_default_first() -> None:
    from mm_control import registry

    spec = parse_study(study(controllers="all"), source="all.yaml")
    assert spec.controllers[0] == registry.DEFAULT and sorted(spec.controllers) == sorted(registry.names())


def test_a_gain_of_one_controller_is_varied_for_it_alone(tmp_path: Path) -> None:
    spec = parse_study(study(controllers=["decentralized", "smc"],
                             vary={"gains.smc_arm_controller.eta[1]": {"uniform": [0.1, 0.3]}}), source="g.yaml")
    values = {"gains.smc_arm_controller.eta[1]": 0.2}
    assert sample_config(spec, values, "decentralized").gain_overrides == {}
    assert sample_config(spec, values, "smc").gain_overrides == {"smc_arm_controller": {"eta": [0.25, 0.2, 0.25]}}


def test_an_out_of_range_sampled_value_is_refused_before_any_sample_runs(tmp_path: Path) -> None:
    """A mass scale whose range reaches 0 fails at the first sample that draws it, naming the sample and field."""
    spec = parse_study(study(vary={"model.m1": {"uniform": [-0.5, 0.5]}}, samples=8), source="bad.yaml")
    with pytest.raises(ConfigError) as err:
        prepare(spec, tmp_path / "s")
    assert "model.m1" in err.value.field and err.value.field.startswith("sample ")
    assert not (tmp_path / "s").exists()


def test_random_draws_have_the_moments_of_their_distributions() -> None:
    n = 4000
    spec = parse_study(study(samples=n, vary={
        "model.m1": {"uniform": [0.4, 0.6]}, "model.m2": {"normal": [0.5, 0.02]},
        "model.m3": {"lognormal": [0.2, 0.1]}, "model.d": {"truncnormal": [0.0, 0.02, 0.0, 0.05]},
        "seed": {"choice": [1, 2, 3, 4]}}), source="s")
    rows = draw(spec)
    col = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
    se = 4.0 / math.sqrt(n)  # four standard errors, in units of the standard deviation
    for key, dist in (("model.m1", stats.uniform(0.4, 0.2)), ("model.m2", stats.norm(0.5, 0.02)),
                      ("model.m3", stats.lognorm(s=0.1, scale=0.2)),
                      ("model.d", stats.truncnorm(0.0, 2.5, loc=0.0, scale=0.02))):
        assert abs(col[key].mean() - dist.mean()) < se * dist.std(), key
        assert abs(col[key].std() / dist.std() - 1.0) < 0.1, key
    assert col["model.d"].min() >= 0.0 and col["model.d"].max() <= 0.05
    assert set(col["seed"]) == {1, 2, 3, 4}
    assert draw(spec) == rows  # same seed, same values


def test_latin_hypercube_puts_one_sample_in_each_stratum_of_each_dimension() -> None:
    n = 50
    spec = parse_study(study(samples=n, sampler="lhs", vary={"model.m1": {"uniform": [0.4, 0.6]},
                                                               "model.d": {"uniform": [0.0, 0.05]}}), source="s")
    rows = draw(spec)
    for key, (low, high) in (("model.m1", (0.4, 0.6)), ("model.d", (0.0, 0.05))):
        strata = np.floor((np.array([r[key] for r in rows]) - low) / (high - low) * n).astype(int)
        assert sorted(strata) == list(range(n)), key


def test_a_grid_has_the_product_of_its_axes_and_its_end_points() -> None:
    spec = parse_study(study(sampler="grid", samples=None, vary={
        "model.m1": {"uniform": [0.4, 0.6], "points": 3}, "robot.d": {"values": [0.0, 0.05]},
        "seed": {"choice": [1, 2]}}) | {"samples": 12}, source="s")
    rows = draw(spec)
    assert len(rows) == 12 == spec.samples
    assert sorted({r["model.m1"] for r in rows}) == [0.4, 0.5, 0.6]
    assert len({tuple(r.values()) for r in rows}) == 12
    with pytest.raises(ConfigError, match="size of the grid"):
        parse_study(study(sampler="grid", samples=5, vary={"model.m1": {"uniform": [0.4, 0.6]}}), source="s")


def test_sampled_values_take_the_type_of_what_they_set() -> None:
    values = typed_values({"hardware.sensors.wheel_counts_per_rev": 11999.7, "hardware.actuators.coulomb": 0,
                           "seed": 5.9, "model.d": 0.01, "hardware.link.command_latency_s": 0.003})
    assert values == {"hardware.sensors.wheel_counts_per_rev": 11999, "hardware.actuators.coulomb": False, "seed": 5,
                      "model.d": 0.01, "hardware.link.command_latency_s": 0.003}
    spec = parse_study(study(vary={"gains.platform_controller.K_dv[1]": {"uniform": [0.05, 0.1]}}), source="s")
    cfg = sample_config(spec, {"gains.platform_controller.K_dv[1]": 0.07}, "decentralized")
    assert cfg.gain_overrides == {"platform_controller": {"K_dv": [3.9, 0.07]}}


def test_ranges_of_a_preset_become_the_study_space_and_an_explicit_entry_replaces_one() -> None:
    from mm_sim.config import load_preset

    spec = parse_study(study(vary={"robot.wheel_coulomb": {"values": [0.0, 0.01, 0.02]}}) | {"ranges": "paper"},
                       source="s")
    ranges = load_preset("paper").ranges
    assert [d.key for d in spec.vary] == [r.key for r in ranges]
    by = {d.key: d for d in spec.vary}
    assert by["robot.wheel_coulomb"].kind == "values"
    assert by["robot.servo_armature"].kind == "uniform" and by["robot.servo_armature"].args == (4e-3, 1.2e-2)
    assert by["hardware.actuators.drive"].kind == "choice"
    with pytest.raises(ConfigError, match="ranges"):
        parse_study(study() | {"ranges": "ideal"}, source="s")  # a preset without ranges


def test_the_fit_objective_is_zero_at_the_paper_and_symmetric_in_log_ratio() -> None:
    from mm_bringup.study.fit import DIVERGED_SCORE, score, targets

    at_paper = {k: v for k, v in targets().items()}
    assert score(at_paper) == 0.0
    twice = {k: 2 * v for k, v in at_paper.items()}
    half = {k: 0.5 * v for k, v in at_paper.items()}
    assert score(twice) == pytest.approx(score(half)) == pytest.approx(len(at_paper) * math.log(2) ** 2)
    assert score({**at_paper, "diverged": True}) == DIVERGED_SCORE


@pytest.mark.parametrize(("text", "needle"), [("results: []\n", "study = None is invalid; allowed: a mapping"),
                                              ("study: [1\n", "yaml = "), (b"\xff", "encoding = 'byte 0xff")])
def test_mm_study_report_on_a_folder_with_a_bad_study_file_exits_2_naming_it(
        text: str | bytes, needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mm_bringup.study.cli import main

    (tmp_path / "results.parquet").write_bytes(b"")
    study = tmp_path / "study.yaml"
    study.write_bytes(text if isinstance(text, bytes) else text.encode())
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(study) in err and needle in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.parquet", "study.yaml"]  # nothing written


def test_a_study_varies_the_trajectorys_initial_arm_error_and_writes_the_samples_trajectory(tmp_path: Path) -> None:
    from mm_bringup.study.engine import SampleConfig, run_sample

    spec = parse_study(study(samples=2, vary={"trajectory.initial_state.arm_error[2]": {"uniform": [-0.3, 0.0]},
                                              "trajectory.initial_state.platform_error[1]": {"uniform": [0.0, 0.02]}}),
                       source="init.yaml")
    samples = prepare(spec, tmp_path / "s")
    cfg = samples[0]["configs"]["decentralized"]
    assert set(cfg.initial_state) == {"arm_error[2]", "platform_error[1]"}
    written = yaml.safe_load((tmp_path / "s" / "samples" / "0000" / "trajectory.yaml").read_text())
    want = [-0.14, -0.14, cfg.initial_state["arm_error[2]"]]  # the paper's other two components stay
    assert written["initial_state"]["arm_error"] == want
    assert written["initial_state"]["platform_error"][1] == cfg.initial_state["platform_error[1]"]
    command = (tmp_path / "s" / "samples" / "0000" / "decentralized" / "command.txt").read_text()
    assert "--trajectory samples/0000/trajectory.yaml" in command
    # the sample's run is the run of its written trajectory file, bit for bit
    ours = run_sample(cfg, root=tmp_path / "s")
    theirs = run_sample(SampleConfig(**{**cfg.as_dict(), "initial_state": {},
                                        "trajectory": str(tmp_path / "s" / "samples" / "0000" / "trajectory.yaml")}))
    assert ours["rmse_true"] == theirs["rmse_true"]


def test_an_initial_error_on_a_csv_trajectory_is_refused_before_any_sample_runs(tmp_path: Path) -> None:
    csv = tmp_path / "path.csv"
    t = np.arange(0.0, 2.01, 0.01)
    rows = ["t,x,y,ee_x,ee_y,ee_z"] + [f"{v},{0.1 * v},0.0,{0.1 * v + 0.15},0.0,0.42" for v in t]
    csv.write_text("\n".join(rows) + "\n")
    spec = parse_study(study(base={**TINY["base"], "trajectory": str(csv)},
                             vary={"trajectory.initial_state.arm_error[0]": {"uniform": [-0.1, 0.1]}}),
                       source="csv.yaml")
    with pytest.raises(ConfigError) as err:
        prepare(spec, tmp_path / "s")
    assert err.value.field == "sample 0: trajectory" and "a YAML trajectory" in err.value.allowed


def test_every_shipped_study_loads_and_bam_mx64_samples_bams_six_identifications() -> None:
    """Each file of config/studies is a valid study; bam_mx64.yaml's sample i is BAM's model m(i+1) as
    mm_description.params.BAM_MX64 holds it (every servo friction field set: the paper's values cannot leak in)."""
    from mm_bringup.study.spec import load_study
    from mm_description.params import BAM_MX64, LOAD_FRICTION_FIELDS, PAPER

    folder = Path(__file__).resolve().parents[1] / "mm_bringup" / "config" / "studies"
    specs = {p.stem: load_study(p) for p in sorted(folder.glob("*.yaml"))}
    assert {"paper_box", "radio", "bam_mx64"} <= set(specs)
    bam = specs["bam_mx64"]
    fields = {"servo_armature", "servo_coulomb", "servo_viscous", "servo_stribeck", "servo_stribeck_velocity",
              "servo_stribeck_exponent", *LOAD_FRICTION_FIELDS}
    assert {d.key for d in bam.vary} == {f"robot.{f}" for f in fields} and bam.samples == len(BAM_MX64)
    defaults = {"servo_stribeck_velocity": PAPER.servo_stribeck_velocity,
                "servo_stribeck_exponent": PAPER.servo_stribeck_exponent}
    for i, model in enumerate(sorted(BAM_MX64)):
        for d in bam.vary:
            field = d.key.removeprefix("robot.")
            assert d.args[i] == BAM_MX64[model].get(field, defaults.get(field, 0.0)), (model, field)
