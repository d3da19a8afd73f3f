"""A study's summary compares with the paper only the metrics whose paper window its samples cover."""

from __future__ import annotations

import math

import numpy as np

from mm_bringup.study.report import METRICS, summary_lines


def _rows(ticks: int) -> list[dict[str, object]]:
    rng = np.random.default_rng(5)
    rows = []
    for sample in range(8):
        for controller in ("decentralized", "computed_torque"):
            row: dict[str, object] = {"sample": sample, "controller": controller, "ticks": ticks, "diverged": False,
                                      "reason": "", "wall_s": 0.1, "model.mass_scale": 0.9 + 0.025 * sample}
            row |= {m: float(rng.uniform(0.001, 1.0)) for m in METRICS}
            rows.append(row)
    return rows


def _spec(duration: float) -> dict[str, object]:
    return {"name": "short", "samples": 8, "sampler": "random", "seed": 0,
            "base": {"duration": duration, "control_rate": 500.0},
            "vary": {"model.mass_scale": {"uniform": [0.9, 1.1]}}}


def _percentiles(lines: list[str], controller: str) -> dict[str, str]:
    """The paper's-percentile cell of each metric in `controller`'s table."""
    header = "| metric | 5 % | 50 % | 95 % | paper | paper's percentile | strongest varied value (Spearman ρ) |"
    start = lines.index(header, lines.index(f"## {controller}"))
    cells = {}
    for line in lines[start + 2:]:
        if not line:
            break
        parts = [p.strip() for p in line.strip("|").split("|")]
        cells[parts[0]] = parts[5]
    return cells


def test_a_2_s_study_has_no_table_iii_percentile_and_says_why() -> None:
    lines = summary_lines(_rows(ticks=1000), _spec(2.0))
    for controller in ("decentralized", "computed_torque"):
        cells = _percentiles(lines, controller)
        for q in ("q1_deg", "q2_deg", "q3_deg"):
            assert cells[f"rmse_true.{q}"] == "window not covered"
        for platform in ("x_m", "y_m", "phi_rad"):
            assert 0.0 <= float(cells[f"rmse_true.{platform}"]) <= 100.0
    why = [line for line in lines if "window not covered, no comparison with the paper" in line]
    assert len(why) == 2 and "20–40 s" in why[0] and "2.0 s" in why[0]


def test_a_40_s_study_has_every_percentile() -> None:
    lines = summary_lines(_rows(ticks=20_000), _spec(40.0))
    cells = _percentiles(lines, "decentralized")
    assert all(math.isfinite(float(cells[f"rmse_true.{q}"])) for q in ("q1_deg", "q2_deg", "q3_deg"))
    assert not any("window not covered" in line for line in lines)


def test_a_varied_control_rate_sets_each_samples_duration() -> None:
    rows = [r | {"control_rate": 50.0} for r in _rows(ticks=2000)]  # 40 s at 50 Hz
    lines = summary_lines(rows, _spec(40.0))
    assert not any("window not covered" in line for line in lines)


def test_a_study_of_three_laws_ranks_each_against_the_papers_laws_and_pairs_each_with_the_first() -> None:
    """The third law is better than decentralized on every metric of every sample, worse than computed torque on
    every one: its wins are 6 x 4 samples against the one, none against the other."""
    rows = []
    for sample in range(4):
        for controller, value in (("decentralized", 0.2), ("computed_torque", 0.05), ("mine", 0.1)):
            rows.append({"sample": sample, "controller": controller, "ticks": 20_000, "diverged": False, "reason": "",
                         "wall_s": 0.1, "model.mass_scale": 1.0 + 0.01 * sample, **{m: value for m in METRICS}})
    lines = summary_lines(rows, _spec(40.0))
    board = lines[lines.index("## Leaderboard"):lines.index("## decentralized")]
    mine = next(line for line in board if line.startswith("| mine |"))
    assert mine.endswith("| 24 of 24 | 0 of 24 |"), mine
    assert "| 0.1 (0.1–0.1) |" in mine
    assert any(line.startswith("| **decentralized, paper (Tables II–III)** | | 0.0096 |") for line in board)
    assert "## Paired comparison: decentralized and computed_torque" in lines
    assert "## Paired comparison: decentralized and mine" in lines
    assert not any(line.startswith("## Paired comparison: computed_torque") for line in lines)


def test_two_studies_of_the_same_samples_are_compared_pair_by_pair(tmp_path, capsys) -> None:  # noqa: ANN001
    import copy

    from mm_bringup.study.cli import main
    from mm_bringup.study.report import AGREE_SHARE, compare_studies, write_table

    first = _rows(5000)
    other = copy.deepcopy(first)
    metric = METRICS[0]
    moved = next(r for r in other if r["controller"] == "decentralized" and r["sample"] == 3)
    moved[metric] = float(moved[metric]) * 1.10  # one pair 10 % apart
    next(r for r in other if r["controller"] == "computed_torque" and r["sample"] == 5)["diverged"] = True
    c = compare_studies(first, other)
    d, ct = c["decentralized"], c["computed_torque"]
    assert (d["pairs"], d["held"], ct["pairs"], ct["held"]) == (8, 8, 8, 7)  # a pair with a divergence is left out
    assert d["metrics"][metric]["agree"] == 7 and math.isclose(d["metrics"][metric]["rel_max"], 0.10)
    assert 0.10 > AGREE_SHARE
    assert all(v["rel_max"] == 0.0 and v["agree"] == v["pairs"] == 7 for v in ct["metrics"].values())
    for name, rows in (("a", first), ("b", other)):
        (tmp_path / name).mkdir()
        write_table(rows, tmp_path / name)
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    text = capsys.readouterr().out
    assert "1 = a, 2 = b" in text and "7 of 8" in text
    assert max(map(len, text.splitlines())) <= 100


def test_studies_of_other_samples_are_refused_naming_the_first_difference() -> None:
    import pytest

    from mm_description.errors import ConfigError
    from mm_bringup.study.report import compare_studies

    first, other = _rows(5000), _rows(5000)
    other[6]["model.mass_scale"] = 1.5
    with pytest.raises(ConfigError, match=r"sample 3: model.mass_scale = 0.975\d* in the first, 1.5 in the other"):
        compare_studies(first, other)
    with pytest.raises(ConfigError, match=r"in one of them only"):
        compare_studies(first, other[:-2])
