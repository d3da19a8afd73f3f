"""`mm bench`'s runs of the `mm run` graph (lockstep and real time) and what it reads from their bags."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: The graph's two transports, as (row-name suffix, `mm run --compose`): a process per node, and one process.
GRAPH_MODES = (("", False), (" composed", True))


def bridge_loop_stats(bag_dir: Path) -> dict[str, float]:
    """The ``loop.*`` values of the bridge's last /diagnostics status in the bag (empty if none)."""
    from rosbags.typesys import Stores, get_typestore

    from mm_bringup.bag import read_messages

    store = get_typestore(Stores.ROS2_JAZZY)
    found: dict[str, float] = {}
    for m in read_messages(bag_dir, topics=["/diagnostics"]):
        for status in store.deserialize_cdr(m.data, m.type).status:
            if status.name == "bridge":
                values = {kv.key: kv.value for kv in status.values}
                if "loop.us_per_tick" in values:
                    found = {k: float(v) for k, v in values.items() if k.startswith("loop.") or k == "ticks"}
    return found


@dataclass(frozen=True)
class GraphRun:
    """One `mm run` of the bench: its directory, wall time [s], the bridge's loop statistics, bag counts."""

    out: Path
    wall_s: float
    loop: dict[str, float]
    messages: int
    ticks: int
    failures: tuple[str, ...]
    verdict: str = ""  # real time: the verdict (mm_bringup.orchestration.run_checks: within budget | degraded | failed)


def run_graph(rate_hz: float, duration_s: float, out: Path, *, realtime: bool = False, compose: bool = False
              ) -> GraphRun:
    """The `mm run` graph (recorder included; `compose`: in one process) for `duration_s` of sim time at
    `rate_hz`, not analysed."""
    from mm_bringup.bag import bag_info
    from mm_bringup.orchestration.run import execute
    from mm_bringup.orchestration.run_config import RunOptions, prepare

    prepared = prepare(RunOptions(duration_s=duration_s, control_rate_hz=rate_hz, out=out, realtime=realtime,
                                  progress=False, analyse=False, compose=compose))
    result = execute(prepared)
    bag = out / "bag"
    counts = bag_info(bag).counts
    verdict = result.checks.verdict if result.checks is not None else None
    return GraphRun(out=out, wall_s=result.wall_s, loop=bridge_loop_stats(bag), messages=sum(counts.values()),
                    ticks=counts.get("/clock", 0), failures=tuple(result.failures),
                    verdict="" if verdict is None else verdict.status)


def realtime_row(g: GraphRun, duration_s: float) -> tuple[float, str, str]:
    """The ``realtime`` row of a real-time run `g` of `duration_s` sim seconds: (sim over wall time [-], unit,
    detail: ticks missed and stale, jitter p50/p99 [us] against the due times, published states, bag losses, the
    real-time verdict), from the bridge's final /diagnostics (mm_sim.realtime, mm_sim.loop_stats) and the bag's
    counts. A verdict past the budget is the row's FAILED, as any failure of the run."""
    from mm_bringup.orchestration.run_checks import bridge_report, losses

    bag = g.out / "bag"
    r = bridge_report(bag)
    lost = sum(losses(bag, r).values())

    def f(key: str) -> float:
        return float(r.get(key, "nan"))

    detail = (f"missed deadlines {f('rt.missed_ticks'):.0f}, stale ticks {f('rt.stale_ticks'):.0f} of "
              f"{f('rt.stepped_ticks'):.0f} stepped; jitter p50 {f('loop.jitter_p50_us'):.0f} us, p99 "
              f"{f('loop.jitter_p99_us'):.0f} us; {f('rt.published_ticks'):.0f} states published, "
              f"{lost} messages lost by the bag ({duration_s:g} s)")
    if g.verdict and not any(f.startswith("real-time verdict") for f in g.failures):  # a failed one: below
        detail += f"; real-time verdict: {g.verdict}"
    if g.failures:
        detail += f"; FAILED: {g.failures[0].splitlines()[0]}"
    return f("rt.sim_over_wall"), "sim/wall", detail


