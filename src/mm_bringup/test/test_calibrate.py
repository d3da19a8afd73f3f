"""The calibration's search (mm_bringup.study.calibrate): CMA-ES finds a planted optimum over bounded ranges, a
log range and a choice; what it cannot search is refused by name; the spread and the 12-number table."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import pytest

from mm_bringup.analysis.tracking import PAPER_RMSE, paper_law
from mm_bringup.study.calibrate import REPRODUCED_WITHIN, axes, search, spread, twelve
from mm_bringup.study.spec import parse_study
from mm_description.errors import ConfigError

FAMILY = {"name": "planted", "seed": 1, "samples": 10, "sampler": "lhs",
          "base": {"trajectory": "paper", "hardware": "paper", "plant": "model"},
          "controllers": ["decentralized"],
          "vary": {"robot.servo_coulomb": {"uniform": [0.05, 0.25]},
                   "hardware.actuators.wheel_command_scale": {"loguniform": [0.1, 40.0]},
                   "hardware.actuators.servo_drive": {"choice": ["torque", "voltage"]}}}
PLANTED = {"robot.servo_coulomb": 0.2, "hardware.actuators.wheel_command_scale": 12.0,
           "hardware.actuators.servo_drive": "voltage"}


def planted_objective(points: Sequence[Mapping[str, Any]]) -> list[tuple[float, dict[str, Any]]]:
    """ln-distance to PLANTED (the calibration's kind of objective), a wrong choice costing 1."""
    out = []
    for p in points:
        value = (math.log(p["robot.servo_coulomb"] / 0.2) ** 2
                 + math.log(p["hardware.actuators.wheel_command_scale"] / 12.0) ** 2
                 + (p["hardware.actuators.servo_drive"] != "voltage"))
        out.append((value, {}))
    return out


def test_cma_es_finds_a_planted_point_over_ranges_a_log_range_and_a_choice() -> None:
    space = axes(parse_study(FAMILY))
    evaluated = search(space, planted_objective, evaluations=480, population=16, seed=3)
    assert len(evaluated) == 480 and [e["generation"] for e in evaluated[:17]] == [0] * 16 + [1]
    best = min(evaluated, key=lambda e: e["score"])
    assert best["values"]["hardware.actuators.servo_drive"] == "voltage"
    assert best["values"]["robot.servo_coulomb"] == pytest.approx(0.2, rel=0.02)
    assert best["values"]["hardware.actuators.wheel_command_scale"] == pytest.approx(12.0, rel=0.02)
    # every point lies in its range, in the type a study sample has
    for e in evaluated:
        assert 0.05 <= e["values"]["robot.servo_coulomb"] <= 0.25
        assert 0.1 <= e["values"]["hardware.actuators.wheel_command_scale"] <= 40.0
        assert e["values"]["hardware.actuators.servo_drive"] in ("torque", "voltage")
    top = spread(evaluated, space)
    assert top["top"] == 24
    s = top["values"]["hardware.actuators.wheel_command_scale"]
    assert s["low"] <= 12.0 <= s["high"] or abs(s["median"] - 12.0) < 0.5
    assert top["values"]["hardware.actuators.servo_drive"]["counts"]["voltage"] >= 20


def test_the_same_seed_gives_the_same_search_and_each_generation_is_kept_as_it_is_scored() -> None:
    import io
    import json

    space = axes(parse_study(FAMILY))
    kept = io.StringIO()
    calls = []

    def objective(points: Sequence[Mapping[str, Any]]) -> list[tuple[float, dict[str, Any]]]:
        calls.append(len(kept.getvalue().splitlines()))  # what the sink held when this generation began
        return planted_objective(points)

    a = search(space, objective, evaluations=64, population=16, seed=5, sink=kept)
    b = search(space, planted_objective, evaluations=64, population=16, seed=5)
    assert [e["values"] for e in a] == [e["values"] for e in b]
    assert calls == [0, 16, 32, 48]
    assert [json.loads(line) for line in kept.getvalue().splitlines()] == a


def test_what_a_calibration_cannot_search_is_refused_by_name() -> None:
    for kind, args in (("normal", [0.1, 0.01]), ("values", [0.1, 0.2])):
        doc = {**FAMILY, "samples": 2, "vary": {"robot.servo_coulomb": {kind: args}}}
        with pytest.raises(ConfigError) as err:
            axes(parse_study(doc))
        assert err.value.field == "vary.robot.servo_coulomb" and "bounded" in str(err.value)
    with pytest.raises(ConfigError, match=r"0 < low < high"):
        parse_study({**FAMILY, "vary": {"robot.servo_coulomb": {"loguniform": [0.0, 0.2]}}})


def test_the_twelve_numbers_say_which_are_within_a_quarter_of_the_paper() -> None:
    proposed, baseline = paper_law("proposed"), paper_law("baseline")
    row = {f"rmse_true.{k}": v * (1.0 + REPRODUCED_WITHIN * 0.99) for k, v in PAPER_RMSE[proposed].items()}
    far = {f"rmse_true.{k}": v * 2.0 for k, v in PAPER_RMSE[baseline].items()}
    table = twelve(row, far)
    assert len(table) == 12
    assert [t["reproduced"] for t in table] == [True] * 6 + [False] * 6
    assert {t["law"] for t in table[6:]} == {baseline}
    assert not any(t["reproduced"] for t in twelve({**row, "diverged": True}, far))


def test_every_shipped_family_is_a_valid_study_and_a_searchable_space() -> None:
    from pathlib import Path

    from mm_bringup.study.spec import load_study

    folder = Path(__file__).resolve().parents[1] / "mm_bringup" / "config" / "calibration"
    families = sorted(p for p in folder.glob("*.yaml") if p.stem != "corners")
    assert {p.stem for p in families} >= {"command_scale", "drive", "initial_state", "combined", "friction", "radio"}
    for path in families:
        spec = load_study(path)
        assert spec.controllers == ("decentralized", "computed_torque") and spec.base.plant == "model", path
        assert len(axes(spec)) == len(spec.vary), path
    corners = load_study(folder / "corners.yaml")
    assert corners.samples == 6 and all(d.kind == "values" for d in corners.vary)
