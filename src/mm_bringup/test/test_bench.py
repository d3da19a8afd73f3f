"""mm bench: the table's structure on tiny runs (no timing is asserted: speeds are measured, not tested)."""

from __future__ import annotations

import math

import numpy as np

from mm_bringup.bench import Row, bench_inprocess, bench_laws, bench_physics, format_rows, machine
from mm_bringup.inprocess import InProcessLoop


def test_physics_and_in_process_rows_are_positive_numbers() -> None:
    for us, rtf in (bench_physics(500.0, 5), bench_inprocess(1000.0, 5)):
        assert math.isfinite(us) and us > 0 and math.isfinite(rtf) and rtf > 0


def test_every_law_is_sampled_once_per_tick() -> None:
    laws = bench_laws(3)
    assert set(laws) == {"reference", "kinematic", "model", "platform", "arm", "decentralized+model",
                         "computed_torque"}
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
    hardware.write_text("extends: ideal\nlink: {command_latency_ticks: 3}\n", encoding="utf-8")
    retuned = default_gains_path().with_name("gains_latency_30ms.yaml")
    loop = InProcessLoop(hardware=str(hardware), gains_file=str(retuned))
    try:
        loop.run(5)
        assert loop.sim.hardware.link.command_latency_ticks == 3
        assert list(np.diag(loop.gains.arm.K)) == [12.0, 12.0, 12.0]
    finally:
        loop.close()


def test_study_rows_time_the_same_samples_bare_and_on_ray() -> None:
    from mm_bringup.bench import bench_study

    t = bench_study(2, 0.1, workers=(1,))
    assert t.samples == 2 and t.bare_s > 0.0 and t.ray_s[1] > 0.0 and t.start_s[1] > 0.0


def test_machine_rows_come_first_and_last_in_an_only_run() -> None:
    from mm_bringup.bench import MACHINE_WORKLOADS, BenchOptions, bench

    rows = bench(BenchOptions(only="study", study_samples=0))
    names = [name for name, _ in MACHINE_WORKLOADS]
    assert [r.name for r in rows] == [f"{n} first" for n in names] + [f"{n} last" for n in names]
    assert all(r.unit == "s" and r.value > 0 for r in rows)
