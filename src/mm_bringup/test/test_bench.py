"""mm bench: the table's structure on tiny runs (no timing is asserted: speeds are measured, not tested)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mm_control import registry
from mm_bringup.bench import Row, bench_inprocess, bench_laws, bench_physics, format_rows, machine
from mm_bringup.orchestration.inprocess import InProcessLoop


def test_physics_and_in_process_rows_are_positive_numbers() -> None:
    for us, rtf in (bench_physics(500.0, 5), bench_inprocess(1000.0, 5)):
        assert math.isfinite(us) and us > 0 and math.isfinite(rtf) and rtf > 0


def test_every_law_is_sampled_once_per_tick() -> None:
    laws = bench_laws(3)
    assert set(laws) == {"reference", "kinematic", "model", "platform", "arm", *registry.names()}
    assert all(len(v) == 3 and all(x > 0 for x in v) for v in laws.values())


def test_table_names_machine_and_commit_in_every_row() -> None:
    rows = [Row(name="physics", rate_hz=500.0, value=1.0, unit="RTF", detail="d", target="", machine=machine(),
                commit="abc1234"),
            Row(name="analysis", rate_hz=None, value=2.0, unit="msg/s", detail="d", target="t", machine=machine(),
                commit="abc1234")]
    lines = format_rows(rows).splitlines()
    assert len(lines) == 2 + len(rows)
    assert all(line.count("|") == 9 and "abc1234" in line and " x" in line for line in lines[2:])


def test_in_process_loop_is_repeatable() -> None:
    runs = []
    for _ in range(2):
        loop = InProcessLoop(record=True)
        try:
            loop.run(20)
        finally:
            loop.close()
        runs.append([(r.tau_wheels.tolist(), r.tau_arm.tolist()) for r in loop.records])
    assert runs[0] == runs[1] and len(runs[0]) == 20


def test_in_process_loop_takes_a_hardware_file_and_a_gains_file(tmp_path) -> None:  # noqa: ANN001
    from mm_control.gains import default_gains_path

    hardware = tmp_path / "hw.yaml"
    hardware.write_text("extends: ideal\nlink: {command_latency_s: 0.024}\n", encoding="utf-8")
    retuned = default_gains_path().with_name("gains_latency_30ms.yaml")
    loop = InProcessLoop(hardware=str(hardware), gains_file=str(retuned))
    try:
        loop.run(5)
        assert loop.sim.hardware.link.command_latency_s == 0.024
        assert list(np.diag(loop.gains["arm_controller"]["K"])) == [12.0, 12.0, 12.0]
    finally:
        loop.close()


def test_study_rows_time_the_same_samples_bare_and_on_ray() -> None:
    from mm_bringup.bench import bench_study

    t = bench_study(2, 0.1, workers=(1,))
    assert t.samples == 2 and t.bare_s > 0.0 and t.ray_s[1] > 0.0 and t.start_s[1] > 0.0


def test_batched_rows_name_each_paper_controller_and_hold_finite_figures() -> None:
    from mm_bringup.analysis.tracking import paper_law
    from mm_bringup.bench.table import target
    from mm_bringup.study.batch import batched_bench_rows

    proposed, baseline = paper_law("proposed"), paper_law("baseline")
    rows = batched_bench_rows((1, 2), duration=0.02, repeats=1)
    assert [r["name"] for r in rows] == [f"study.scalar_tick:{proposed}", f"study.batched_tick:{proposed}.N1",
                                         f"study.batched_tick:{proposed}.N2", f"study.scalar_tick:{baseline}",
                                         f"study.batched_tick:{baseline}.N2", "study.batched_model.N2"]
    assert all(math.isfinite(r["value"]) and r["value"] > 0 for r in rows)
    assert all(math.isfinite(r["ratio"]) for r in rows if "batched_tick" in r["name"])
    assert "16 calls a tick" in rows[-1]["detail"]  # RK4 at 500 Hz under the 125 Hz default: 4 steps of 4
    assert target(f"study.batched_tick:{baseline}.N256", None, 60.0) == ">= 50 x cheaper: met"
    assert target(f"study.batched_tick:{baseline}.N2", None, 60.0) == ""


def test_batched_ray_timing_runs_the_same_batches_bare_and_on_ray() -> None:
    from mm_bringup.analysis.tracking import paper_law
    from mm_bringup.bench.study import bench_batched_ray

    t = bench_batched_ray(2, 0.05, workers=(1,))
    assert t.controller == paper_law("proposed") and t.batches == 2 and t.size == 2
    assert t.bare_s > 0.0 and t.ray_s[1] > 0.0 and t.start_s[1] > 0.0
    assert sorted(t.loop_s) == [0, 1] and all(v > 0.0 for v in t.loop_s.values())


def test_batched_ray_rows_are_named_and_carry_their_targets(monkeypatch) -> None:  # noqa: ANN001
    import mm_bringup.bench.rows as bench_rows
    import mm_bringup.bench.study as bench_study
    from mm_bringup.bench import Bench, BenchOptions

    timing = bench_study.BatchedRayTiming(controller="c", batches=2, size=4, duration_s=0.5, bare_s=2.0,
                                          ray_s={1: 2.1, 2: 1.1}, start_s={1: 1.0, 2: 1.0},
                                          loop_s={0: 1.5, 1: 1.6, 2: 1.7})
    monkeypatch.setattr(bench_study, "bench_batched_ray", lambda *a, **k: timing)
    added = []
    bench_rows.batched_ray_rows(Bench(options=BenchOptions(quick=True), add=lambda *a, **k: added.append((a, k)),
                                      out=Path(".")))
    assert [a[0] for a, _ in added] == ["study:batched bare", "study:batched ray 1 worker",
                                        "study:batched ray 2 workers"]
    assert [round(k.get("target_value", math.nan), 6) for _, k in added[1:]] == [5.0, round(100 * 2.1 / 2.2, 6)]
    assert all(math.isfinite(a[2]) and a[2] > 0 for a, _ in added)


def test_the_scale_row_runs_the_shipped_study_end_to_end() -> None:
    from mm_bringup.bench.study import bench_study_scale

    wall, runs = bench_study_scale(2, workers=1, duration_s=0.1)
    assert runs == 4 and wall > 0.0  # 2 samples x the study's two controllers


def test_machine_rows_come_first_and_last_in_an_only_run() -> None:
    from mm_bringup.bench import MACHINE_WORKLOADS, BenchOptions, bench

    rows = bench(BenchOptions(only="study", study_samples=0))
    names = [name for name, _ in MACHINE_WORKLOADS]
    assert [r.name for r in rows] == [f"{n} first" for n in names] + [f"{n} last" for n in names]
    assert all(r.unit == "s" and r.value > 0 for r in rows)


def test_exact_model_plant_row_is_a_positive_number() -> None:
    from mm_sim.model_plant import PHYSICS_RATE_HZ

    us, rtf = bench_physics(500.0, 5, plant="model", physics_rate_hz=PHYSICS_RATE_HZ)
    assert math.isfinite(us) and us > 0 and math.isfinite(rtf) and rtf > 0


def test_floor_chain_runs_its_ticks_per_node_and_composed() -> None:
    from mm_bringup.bench.floor_node import run_floor

    for composed in (False, True):
        us = run_floor(20, 500.0, composed=composed, timeout_s=300.0)
        assert math.isfinite(us) and us > 0


def test_floor_nodes_use_the_graphs_topics() -> None:
    from mm_bringup.bench.floor_node import ROLES, inputs, outputs
    from mm_bringup.orchestration.graph import per_tick_topics

    published = {t for role in ROLES for t in outputs(role)}
    assert published == set(per_tick_topics("decentralized"))
    assert set(inputs("recorder")) == published  # the recorder takes every per-tick message
    assert all(set(inputs(role)) <= published for role in ROLES)


def test_every_only_choice_names_row_functions() -> None:
    from mm_bringup.bench.cli import ONLY_CHOICES
    from mm_bringup.bench.rows import ONLY, ROWS

    from mm_bringup.bench.rows import composed_rows, floor_rows

    assert set(ONLY_CHOICES) == set(ONLY)
    # floor_rows: graph_rows' floors; composed_rows: graph_rows' composed half
    assert all(f in ROWS or f in (floor_rows, composed_rows) for functions in ONLY.values() for f in functions)


SAMPLE = [{"name": "physics", "rate_hz": 500.0, "value": 13.759, "unit": "RTF", "detail": "145.4 us/tick",
           "target": "", "machine": "CPU x2", "commit": "abc1234"},
          {"name": "graph", "rate_hz": 500.0, "value": 0.627, "unit": "RTF", "detail": "3187.5 us/tick",
           "target": ">= 2 RTF: MISSED; 1.62x against floor <= 2x: met", "machine": "CPU x2", "commit": "abc1234"}]


def test_markdown_into_writes_the_json_rows_between_the_markers(tmp_path) -> None:  # noqa: ANN001
    import argparse
    import json

    from mm_bringup.bench import add_arguments, main_bench
    from mm_bringup.bench.cli import intro
    from mm_bringup.bench.table import BEGIN, END, rows_from_json

    sample = tmp_path / "bench.json"
    sample.write_text(json.dumps(SAMPLE), encoding="utf-8")
    doc = tmp_path / "performance.md"
    doc.write_text(f"# Performance\n\nabove\n\n{BEGIN}\nold table\n{END}\n\nbelow\n", encoding="utf-8")
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert main_bench(parser.parse_args(["--from-json", str(sample), "--markdown-into", str(doc)])) == 0
    rows = rows_from_json(sample.read_text(encoding="utf-8"))
    head = intro(rows, 'The rows of `bench.json` (written by `mm bench --json`)')
    expected = (f"# Performance\n\nabove\n\n{BEGIN}\n{head}\n\n"
                f"{format_rows(rows)}\n{END}\n\nbelow\n")
    assert doc.read_text(encoding="utf-8") == expected
    assert ("| graph | 500 | 0.627 | RTF | 3187.5 us/tick | >= 2 RTF: MISSED; 1.62x against floor <= 2x: met |"
            in expected)
    assert "old table" not in expected and "abc1234" in intro(rows, "x")
    doc.write_text("no markers\n", encoding="utf-8")
    assert main_bench(parser.parse_args(["--from-json", str(sample), "--markdown-into", str(doc)])) == 2
    assert doc.read_text(encoding="utf-8") == "no markers\n"


def test_bench_json_rows_round_trip_and_a_missing_field_is_named() -> None:
    import json

    import pytest

    from mm_bringup.bench.table import rows_from_json, rows_to_json

    rows = rows_from_json(json.dumps(SAMPLE))
    assert rows_from_json(rows_to_json(rows)) == rows
    with pytest.raises(ValueError, match="missing fields \\['commit'\\]"):
        rows_from_json(json.dumps([{k: v for k, v in SAMPLE[0].items() if k != "commit"}]))
