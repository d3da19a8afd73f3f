"""The rows of `mm bench`, one function per group, in :data:`ROWS` order, between the machine rows."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mm_bringup.bench.analysis import analysis_rows as _analysis_rows
from mm_bringup.bench.analysis import bench_analysis
from mm_bringup.bench.graph import GRAPH_MODES, realtime_row, run_graph
from mm_bringup.bench.measure import bench_inprocess, bench_laws, bench_physics, percentiles
from mm_bringup.bench.study import bench_study
from mm_bringup.bench.table import (DEFAULT_RATE, MACHINE_WORKLOADS, RATES, Row, git_commit, machine, ratio_target,
                                    target)
from mm_control.registry import DEFAULT

#: Ratio targets (issue of the bench, docs/performance.md): row name -> (what it is divided by, bound).
RATIO_BOUNDS = {"graph": 2.0, "graph composed": 1.5, "in-process": 1.3, "in-process model": 1.3,
                "physics model": 1.0}


@dataclass(frozen=True, kw_only=True)
class BenchOptions:
    """`quick`: a smoke test (short runs, few samples). `rates`: control rates [Hz]. `graph_s`: sim seconds
    of the lockstep graph at each rate (default 40 s at :data:`DEFAULT_RATE`, the paper's experiment; 10 s otherwise).
    `realtime_s`: sim seconds of each real-time run (0 skips them). `study_samples` samples of `study_s` sim
    seconds for the study rows (0 skips them); `scale_samples`: samples of the scale row's study (0 skips it).
    `only`: a key of :data:`ONLY` (``analysis``: one graph run at the first rate, `graph_s` long, default 10 s,
    then the analysis rows; `bag`: that bag instead). `out`: where the runs are written."""

    quick: bool = False
    rates: tuple[float, ...] = RATES
    graph_s: float | None = None
    realtime_s: float = 20.0
    study_samples: int = 8
    study_s: float = 2.0
    scale_samples: int = 100
    only: str | None = None
    bag: Path | None = None
    out: Path | None = None


@dataclass
class Bench:
    """What the row functions share: the options, `add` (one row), the output directory, and the figures
    later rows divide by: tick times [us] by (row name, rate), law medians [us] by law."""

    options: BenchOptions
    add: Callable[..., None]
    out: Path
    us: dict[tuple[str, float], float] = field(default_factory=dict)
    law_us: dict[str, float] = field(default_factory=dict)
    analysed_bag: Path | None = None


def plant_physics_hz(plant: str, rate_hz: float) -> float:
    """The physics rate [Hz] of `plant` at control rate `rate_hz`, as the bridge runs it by default
    (:func:`mm_sim.plant.physics_rate_hz`: the plant's own, raised to a whole multiple of the control rate)."""
    from mm_sim.plant import PlantKind, physics_rate_hz  # keeps `mm --help` light

    return physics_rate_hz(PlantKind(plant), rate_hz)


def _sim_s(b: Bench) -> float:
    return 0.4 if b.options.quick else 4.0


def physics_rows(b: Bench) -> None:
    """The bare plants at each rate, one right after the other: PyBullet at 2 kHz, the exact model at its own step
    (:func:`plant_physics_hz`)."""
    for rate in b.options.rates:
        ticks = round(_sim_s(b) * rate)
        us, rtf = bench_physics(rate, ticks)
        b.us[("physics", rate)] = us
        b.add("physics", rate, rtf, "RTF", f"{us:.1f} us/tick (PyBullet, 2 kHz physics, constant torques, arm held)")
        physics_hz = plant_physics_hz("model", rate)
        us, rtf = bench_physics(rate, ticks, plant="model", physics_rate_hz=physics_hz)
        b.us[("physics model", rate)] = us
        b.add("physics model", rate, rtf, "RTF", f"{us:.1f} us/tick (exact model, RK4 at {physics_hz:g} Hz, same "
              "torques)", ratio=(us / b.us[("physics", rate)], "against PyBullet"))


def law_rows(b: Bench) -> None:
    """Each law's cost per tick on the states of an in-process run."""
    for name, samples in bench_laws(100 if b.options.quick else 2000).items():
        med, p99 = percentiles(samples)
        b.law_us[name] = med
        b.add(f"law:{name}", None, med, "us median", f"p99 {p99:.1f} us ({len(samples)} ticks)")


def inprocess_rows(b: Bench) -> None:
    """The in-process loop on both plants, against the sum of its parts' floors (bare plant + laws + reference)."""
    for plant, suffix in (("pybullet", ""), ("model", " model")):
        for rate in b.options.rates:
            physics_hz = plant_physics_hz(plant, rate)
            us, rtf = bench_inprocess(rate, round(_sim_s(b) * rate), plant=plant, physics_rate_hz=physics_hz)
            b.us[(f"in-process{suffix}", rate)] = us
            parts = (b.us.get((f"physics{suffix}", rate), float("nan")) + b.law_us.get(DEFAULT, 0.0)
                     + b.law_us.get("reference", 0.0))
            b.add(f"in-process{suffix}", rate, rtf, "RTF",
                  f"{us:.1f} us/tick ({'PyBullet' if plant == 'pybullet' else 'exact model'} at {physics_hz:g} Hz "
                  f"+ hardware + references + laws, no DDS); parts {parts:.1f} us (physics{suffix} + "
                  f"law:{DEFAULT} + law:reference)", ratio=(us / parts, "against its parts"))


def _floor_ticks(b: Bench) -> int:
    return 500 if b.options.quick else 5000


def floor_row(b: Bench, mode: str, composed: bool, rate: float) -> None:
    """One floor row (:mod:`mm_bringup.bench.floor_node`): the chain of `mode` at `rate` doing no work."""
    from mm_bringup.bench.floor_node import run_floor

    ticks = _floor_ticks(b)
    us = run_floor(ticks, rate, composed=composed)
    b.us[(f"floor{mode}", rate)] = us
    b.add(f"floor{mode}", rate, 1e6 / (rate * us), "RTF",
          f"{us:.1f} us/tick: the same chain, topics, types and QoS doing no work "
          f"({'one process' if composed else 'a process per node'}, {ticks} ticks)")


def floor_rows(b: Bench) -> None:
    """The graph's floor, per node and composed (``--only floor``; a full run measures each floor just before
    its graph run, :func:`graph_rows`)."""
    for mode, composed in GRAPH_MODES:
        for rate in b.options.rates:
            floor_row(b, mode, composed, rate)


def graph_rows(b: Bench, modes: tuple[tuple[str, bool], ...] = GRAPH_MODES) -> None:
    """The `mm run` graph in lockstep in each of `modes` (per node and composed), each run right after its floor
    (the ratio of two measurements minutes apart on a shared machine says little), against the floor and the
    in-process tick."""
    o = b.options
    for mode, compose in modes:
        for rate in o.rates:
            floor_row(b, mode, compose, rate)
            default_s = 0.5 if o.quick else (40.0 if rate == DEFAULT_RATE else 10.0)
            duration = o.graph_s if o.graph_s is not None else default_s
            g = run_graph(rate, duration, b.out / f"graph{mode.replace(' ', '-')}-{rate:g}", compose=compose)
            us = g.loop.get("loop.us_per_tick", float("nan"))
            rtf = 1e6 / (rate * us) if us > 0 else float("nan")
            status = "" if not g.failures else f"; FAILED: {g.failures[0].splitlines()[0]}"
            floor = b.us.get((f"floor{mode}", rate))
            b.add(f"graph{mode}", rate, rtf, "RTF", f"{us:.1f} us/tick in the loop; whole `mm run"
                  f"{' --compose' if compose else ''}` {g.wall_s:.1f} s wall for {duration:g} s "
                  f"(RTF {duration / g.wall_s:.2f} with start-up){status}",
                  ratio=None if floor is None else (us / floor, f"against floor{mode}"))
            per_tick = g.messages / g.ticks if g.ticks else float("nan")
            inproc = b.us.get(("in-process", rate))
            if inproc is not None:  # not measured in this run (--only composed)
                b.add(f"dds{mode}", rate, us - inproc, "us/tick", f"graph{mode} minus in-process; "
                      f"{per_tick:.2f} messages recorded per tick")
            if rate == DEFAULT_RATE and b.analysed_bag is None:
                b.analysed_bag = g.out / "bag"


def composed_rows(b: Bench) -> None:
    """The composed graph in lockstep, each rate right after its floor (``--only composed``)."""
    graph_rows(b, tuple(m for m in GRAPH_MODES if m[1]))


def analysis_rows(b: Bench) -> None:
    """`mm analyze` on the graph's bag at :data:`DEFAULT_RATE` (``--only analysis``: a fresh run, or `--bag`)."""
    bag, source = b.analysed_bag, f"the bench's {DEFAULT_RATE:g} Hz graph bag"
    if b.options.only == "analysis":
        o = b.options
        bag, source = o.bag, str(o.bag)
        if bag is None:
            duration = o.graph_s if o.graph_s is not None else (0.5 if o.quick else 10.0)
            bag = run_graph(o.rates[0], duration, b.out / f"graph-{o.rates[0]:g}").out / "bag"
            source = f"the bench's {o.rates[0]:g} Hz graph bag"
    if bag is not None:
        _analysis_rows(bench_analysis(bag, b.out / "analysis"), source, b.add)


def batched_tick_rows(b: Bench) -> None:
    """The batched engine's cost per robot-tick against the scalar engine's, each paper controller on the paper
    hardware with radio loss (:func:`mm_bringup.study.batch.batched_bench_rows`); the target: the ratio at N = 256."""
    from mm_bringup.study.batch import batched_bench_rows

    quick = b.options.quick
    for r in batched_bench_rows((1, 4) if quick else (1, 16, 256), duration=0.1 if quick else 0.4,
                                repeats=1 if quick else 2):
        b.add(r["name"], None, r["value"], r["unit"], r["detail"], target_value=r.get("ratio"))


def batched_ray_rows(b: Bench) -> None:
    """The same batches of the batched engine bare and on Ray with 1 and 2 workers, one batch a task
    (:func:`mm_bringup.bench.study.bench_batched_ray`), in wall time."""
    from mm_bringup.bench.study import bench_batched_ray
    from mm_bringup.study.batch import BENCH_LOSS

    o = b.options
    t = bench_batched_ray(4 if o.quick else 128, 0.5 if o.quick else o.study_s)
    samples = t.batches * t.size
    per = t.bare_s / t.batches
    b.add("study:batched bare", None, samples / t.bare_s, "samples/s",
          f"{t.batches} batches of {t.size} samples of {t.duration_s:g} s ({t.controller}, exact model, paper "
          f"hardware, {100 * BENCH_LOSS:g} % loss on both links) one after the other in one process, each the "
          f"runner's batch task (BatchLoop and metrics): {per:.2f} s wall each (the BatchLoop "
          f"{t.loop_s[0] / t.batches:.2f} s), {samples * t.duration_s / t.bare_s:.1f} robot-s per wall s")
    for n, wall in t.ray_s.items():
        overhead = 100.0 * (wall * n / t.batches - per) / per
        rate = samples / wall
        detail = (f"wall clock; {rate * t.duration_s:.1f} robot-s per wall s; {wall * n / t.batches:.2f} worker-s "
                  f"per batch (the BatchLoop {t.loop_s[n] / t.batches:.2f} s), {overhead:+.1f} % against bare; "
                  f"ray.init {t.start_s[n]:.1f} s (not counted)")
        if n == 1:
            b.add("study:batched ray 1 worker", None, rate, "samples/s", detail, target_value=overhead)
        else:
            scaling = 100.0 * rate / (n * samples / t.ray_s[1]) if 1 in t.ray_s else float("nan")
            b.add(f"study:batched ray {n} workers", None, rate, "samples/s",
                  f"scaling from 1 worker {scaling:.0f} %; " + detail, target_value=scaling)


def study_rows(b: Bench) -> None:
    """The same study samples bare and on Ray with 1 and 2 workers (PyBullet, one sample a task); the batched
    engine's tick against the scalar one (:func:`batched_tick_rows`) and its batches bare and on Ray
    (:func:`batched_ray_rows`); the shipped study end to end."""
    o = b.options
    if o.study_samples <= 0:
        return
    st = bench_study(o.study_samples, 0.5 if o.quick else o.study_s)
    per = st.bare_s / st.samples
    b.add("study:bare", None, st.samples / st.bare_s, "samples/s",
          f"{st.samples} samples of {st.duration_s:g} s (decentralized, PyBullet) one after the other in one "
          f"process: {per:.2f} s each, {st.samples * st.duration_s / st.bare_s:.1f} robot-s per wall s")
    for n, wall in st.ray_s.items():
        overhead = 100.0 * (wall * n / st.samples - per) / per
        rate = st.samples / wall
        detail = (f"{rate * st.duration_s:.1f} robot-s per wall s; {wall * n / st.samples:.2f} worker-s per "
                  f"sample, {overhead:+.1f} % against bare; ray.init {st.start_s[n]:.1f} s (not counted)")
        if n == 1:
            b.add("study:ray 1 worker", None, rate, "samples/s", detail, target_value=overhead)
        else:
            scaling = 100.0 * rate / (n * st.samples / st.ray_s[1]) if 1 in st.ray_s else float("nan")
            b.add(f"study:ray {n} workers", None, rate, "samples/s",
                  f"scaling from 1 worker {scaling:.0f} %; " + detail,
                  target_value=scaling)
    batched_tick_rows(b)
    batched_ray_rows(b)
    from mm_bringup.bench.study import SCALE_STUDY, SCALE_TARGET_SAMPLES, bench_study_scale
    n = min(o.scale_samples, 4) if o.quick else o.scale_samples
    if n > 0:
        wall, runs = bench_study_scale(n, duration_s=1.0 if o.quick else None)
        b.add(f"study:{SCALE_STUDY}_{SCALE_TARGET_SAMPLES}", None, wall * SCALE_TARGET_SAMPLES / n, "s (extrapolated)",
              f"`mm study` of the shipped {SCALE_STUDY} at {n} samples ({runs} runs"
              f"{', 1 s each' if o.quick else ', 40 s each'}, batched engine, 2 workers): {wall:.1f} s end to end, "
              f"times {SCALE_TARGET_SAMPLES / n:g} (linear in the samples)")


def realtime_rows(b: Bench) -> None:
    """The graph in real-time mode, per node and composed."""
    o = b.options
    if o.realtime_s <= 0:
        return
    for mode, compose in GRAPH_MODES:
        for rate in o.rates:
            duration = 1.0 if o.quick else o.realtime_s
            g = run_graph(rate, duration, b.out / f"realtime{mode.replace(' ', '-')}-{rate:g}", realtime=True,
                          compose=compose)
            b.add(f"realtime{mode}", rate, *realtime_row(g, duration))


#: Every row function of a full run, in table order. A new group of rows is one more function here.
ROWS: list[Callable[[Bench], None]] = [physics_rows, law_rows, inprocess_rows, graph_rows, analysis_rows, study_rows,
                                       realtime_rows]
#: `--only KEY`: the row functions of that run (between the machine rows, as every run).
ONLY: dict[str, list[Callable[[Bench], None]]] = {
    "study": [study_rows],
    "analysis": [analysis_rows],
    "plant": [physics_rows, law_rows, inprocess_rows],
    "floor": [floor_rows],
    "composed": [composed_rows],
    "realtime": [realtime_rows],
}


def bench(options: BenchOptions) -> list[Row]:
    """Every row of :data:`ROWS` (or of ``ONLY[options.only]``) between the machine rows."""
    if options.only is not None and options.only not in ONLY:
        raise ValueError(f"only = {options.only!r}: allowed {sorted(ONLY)}")
    who, commit = machine(), git_commit()
    rows: list[Row] = []

    def add(name: str, rate: float | None, value: float, unit: str, detail: str, target_value: float | None = None,
            ratio: tuple[float, str] | None = None) -> None:
        text = target(name, rate, value if target_value is None else target_value)
        if ratio is not None and name in RATIO_BOUNDS:
            text = "; ".join(t for t in (text, ratio_target(ratio[0], RATIO_BOUNDS[name], ratio[1])) if t)
        rows.append(Row(name=name, rate_hz=rate, value=round(value, 3), unit=unit, detail=detail, target=text,
                        machine=who, commit=commit))

    machine_s: dict[str, list[float]] = {name: [] for name, _ in MACHINE_WORKLOADS}

    def machine_rows(when: str) -> None:
        from mm_bringup.bench.table import machine_workloads

        for (name, what), (_, seconds) in zip(MACHINE_WORKLOADS, machine_workloads().items()):
            machine_s[name].append(seconds)
            add(f"{name} {when}", None, seconds, "s", f"{what}, best of 3, {when} in this run")

    out = Path(options.out) if options.out else Path(tempfile.mkdtemp(prefix="mm-bench-"))
    b = Bench(options=options, add=add, out=out)
    machine_rows("first")
    try:
        for row_function in (ROWS if options.only is None else ONLY[options.only]):
            row_function(b)
    finally:
        machine_rows("last")
    python_s = float(np.mean(machine_s["machine:python"]))
    for r in list(rows):  # the analysis rate against the machine, now that both machine rows are in
        if r.name == "analysis":
            add("analysis per machine", None, r.value * python_s, "msg per machine:python",
                "analysis msg/s x machine:python s (mean of first and last): messages analysed in the time "
                "of the pure-Python workload")
    return rows
