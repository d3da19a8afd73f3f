"""`mm compare`: short column names, a legend of the folders and of the settings that differ, text, Markdown
and CSV that fit a terminal, a figure beside the paper's values, and clear errors for a bad `--label`."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from mm_bringup.analysis import tracking
from mm_bringup.cli import main
from mm_bringup.analysis.compare import (WIDTH, column_names, differences, format_csv, format_markdown, format_text,
                                         load_runs, parse_labels, write_figure)


def _info(**kw: object) -> dict[str, object]:
    base: dict[str, object] = {"controller": "decentralized", "hardware": "paper", "plant": "pybullet",
                               "trajectory": "paper", "gains": None, "seed": 0, "control_rate_hz": 500.0,
                               "duration_s": 40.0, "realtime": False, "without": [],
                               "robot": {"m_v": 2.0, "d": 0.0}, "model": {"m_v": 2.0, "d": 0.0}}
    return base | kw


def _write_run(folder: Path, info: dict[str, object], rmse: float, duration_s: float = 39.998) -> Path:
    """A run directory as `mm run` leaves it: metrics.json (RMSE `rmse` in every metric) and run.json."""
    folder.mkdir(parents=True)
    metrics = {k: info[k] for k in ("controller", "trajectory", "hardware", "plant")}
    metrics |= {"duration_s": duration_s, "rmse_true": {k: rmse for k in tracking.METRIC_KEYS},
                "rmse_measured": {k: rmse for k in tracking.METRIC_KEYS}}
    (folder / "metrics.json").write_text(json.dumps(metrics), encoding="utf-8")
    (folder / "run.json").write_text(json.dumps({**info, "domain_id": 42}), encoding="utf-8")
    return folder


@pytest.fixture
def three_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Three runs that differ in controller, hardware file, gains file, seed, rate, model and duration, given
    as a user would: relative to the working directory."""
    monkeypatch.chdir(tmp_path)
    hw = str(tmp_path / "config" / "hardware" / "paper_no_coulomb_with_a_long_name.yaml")
    _write_run(Path("runs/decentralized_paper"), _info(), 0.1)
    _write_run(Path("runs/decentralized_no_coulomb_seed3"),
               _info(hardware=hw, seed=3, gains=str(tmp_path / "gains" / "soft_gains.yaml"),
                     model={"m_v": 2.2, "d": 0.01}), 0.02)
    _write_run(Path("runs/computed_torque_short"),
               _info(controller="computed_torque", control_rate_hz=250.0, duration_s=10.0,
                     robot={"m_v": 2.0, "d": 0.005}), 3.0, duration_s=9.998)
    return ["runs/decentralized_paper", "runs/decentralized_no_coulomb_seed3", "runs/computed_torque_short"]


def test_columns_are_the_controller_and_the_place_or_the_label() -> None:
    infos = [_info(), _info(), _info(controller="computed_torque")]
    assert column_names(infos) == ["decentralized-1", "decentralized-2", "computed_torque-3"]
    labels = parse_labels(["soft=2", "ct=runs/c/"], ["runs/a", "runs/b", "runs/c"])
    assert labels == {1: "soft", 2: "ct"}
    assert column_names(infos, labels) == ["decentralized-1", "soft", "ct"]


def test_the_legend_has_only_the_settings_that_differ_and_files_by_their_names() -> None:
    diffs = differences([_info(gains="/home/u/gains/soft.yaml"),
                         _info(gains="/home/u/gains/stiff.yaml", model={"m_v": 2.2, "d": 0.0}),
                         _info(gains=None, without=["arm_controller"])])
    assert diffs == [{"without": "-", "gains": "soft.yaml", "model.m_v": "2"},
                     {"without": "-", "gains": "stiff.yaml", "model.m_v": "2.2"},
                     {"without": "arm_controller", "gains": "default", "model.m_v": "2"}]
    assert differences([_info(), {"controller": "decentralized"}])[1]["seed"] == "?"  # not recorded
    # two files of one name: their paths tell them apart
    assert differences([_info(gains="/a/g.yaml"), _info(gains="/b/g.yaml")]) == [{"gains": "/a/g.yaml"},
                                                                                 {"gains": "/b/g.yaml"}]
    assert differences([_info(), _info()]) == [{}, {}]


def test_three_runs_with_differing_settings_fit_in_the_width(three_runs: list[str]) -> None:
    text = format_text(load_runs(three_runs))
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= WIDTH == 120, text
    header = lines[0].split()
    assert header == ["RMSE", "decentralized-1", "decentralized-2", "computed_torque-3",
                      "paper:decentralized", "paper:computed_torque"]
    q3 = next(line.split() for line in lines if line.startswith("q3_deg"))
    assert q3[1:4] == ["0.1000", "0.0200", "3.0000*"]  # the 10 s run does not reach the 20-40 s window
    assert q3[4:] == [f"{tracking.PAPER_RMSE[c]['q3_deg']:.4f}" for c in ("decentralized", "computed_torque")]
    legend = text[text.index("Runs (folder"):]
    for folder in three_runs:
        assert folder in legend
    for shown in ("paper_no_coulomb_with_a_long_name.yaml", "soft_gains.yaml", "seed=3", "model.m_v=2.2",
                  "control_rate_hz=250", "robot.d=0.005"):
        assert shown in legend
    assert str(Path.cwd()) not in text  # file settings by their names
    assert "plant" not in legend and "trajectory" not in legend  # the same in every run
    assert "* q1_deg, q2_deg, q3_deg" in text


def test_markdown_and_csv_hold_the_same_table(three_runs: list[str]) -> None:
    runs = load_runs(three_runs, ["ct=3"])
    md = format_markdown(runs).splitlines()
    assert md[0] == ("| RMSE | decentralized-1 | decentralized-2 | ct | paper:decentralized | "
                     "paper:computed_torque |")
    assert md[1] == "|---|---:|---:|---:|---:|---:|"
    assert "| q3_deg | 0.1000 | 0.0200 | 3.0000\\* |" in next(line for line in md if line.startswith("| q3_deg"))
    assert "| run | folder | settings that differ |" in md
    assert any(line.startswith("| ct | `runs/computed_torque_short` |") for line in md)
    records = list(csv.DictReader(io.StringIO(format_csv(runs))))
    assert [r["name"] for r in records] == ["decentralized-1", "decentralized-2", "ct", "paper:decentralized",
                                            "paper:computed_torque"]
    assert float(records[2]["q3_deg"]) == 3.0 and records[2]["control_rate_hz"] == "250"
    assert float(records[3]["q1_deg"]) == tracking.PAPER_RMSE["decentralized"]["q1_deg"]
    assert records[1]["seed"] == "3" and records[3]["seed"] == ""
    assert float(records[2]["recorded_s"]) == 9.998 and records[2]["duration_s"] == "10"


def test_the_figure_is_written(three_runs: list[str], tmp_path: Path) -> None:
    path = write_figure(load_runs(three_runs), tmp_path / "fig" / "compare.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_the_cli_prints_markdown_and_writes_the_figure(three_runs: list[str], tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    figure = tmp_path / "compare.png"
    assert main(["compare", *three_runs, "--markdown", "--label", "ct=3", "--figure", str(figure)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("| RMSE | decentralized-1 |") and f"wrote {figure}" in err and figure.is_file()


@pytest.mark.parametrize(("label", "why"), [
    ("ct", "NAME=RUN"),  # no "="
    ("a b=1", "NAME of 1-24 letters"),
    ("ct=runs/nowhere", "RUN one of the runs given as written (runs/decentralized_paper, "
                        "runs/decentralized_no_coulomb_seed3, runs/computed_torque_short) or its place 1..3"),
    ("ct=4", "its place 1..3"),
    ("decentralized-1=3", "other than the other runs' column names decentralized-1, decentralized-2"),
])
def test_a_bad_label_is_an_error_naming_the_option_and_what_it_allows(
        three_runs: list[str], capsys: pytest.CaptureFixture[str], label: str, why: str) -> None:
    assert main(["compare", *three_runs, "--label", label]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mm: error: --label = ") and why in err and "allowed" in err


def test_a_run_labelled_twice_is_an_error(three_runs: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", *three_runs, "--label", "a=1", "--label", "b=runs/decentralized_paper"]) == 2
    assert "each run and each NAME at most once" in capsys.readouterr().err
