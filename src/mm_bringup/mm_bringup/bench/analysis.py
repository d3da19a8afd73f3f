"""`mm bench`'s timing of `mm analyze` (in a fresh process, as the command runs)."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class AnalysisTiming:
    """`mm analyze` on one bag. `messages`: all messages of the bag; `bag_bytes`: its size [B].

    `total_s`, `total_cpu_s`: wall and CPU time (figure workers included) of
    :func:`mm_bringup.orchestration.run.analyse_bag` [s], figures included. Then its two paths, each run again on its
    own [s, wall]: `metrics_s` loads the bag and writes metrics.json and report.md (Lyapunov values included),
    `figures_s` writes the figures.
    """

    messages: int
    bag_bytes: int
    total_s: float
    total_cpu_s: float
    metrics_s: float
    figures_s: float


def bench_analysis(bag: Path, out: Path) -> AnalysisTiming:
    """Time `mm analyze` on `bag` as the command runs it: :func:`time_analysis` in a fresh Python process.

    Not in the bench's own process: that one has imported everything and still holds the native
    threads of the graph runs' DDS participants, under which the figures' worker processes are not
    forked (:func:`mm_bringup.orchestration.run.analyse_bag`)."""
    code = ("import json, sys; from dataclasses import asdict; from pathlib import Path; "
            "from mm_bringup.bench.analysis import time_analysis; "
            "print(json.dumps(asdict(time_analysis(Path(sys.argv[1]), Path(sys.argv[2])))))")
    proc = subprocess.run([sys.executable, "-c", code, str(bag), str(out)], capture_output=True, text=True,
                          check=False, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"timing mm analyze failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return AnalysisTiming(**json.loads(proc.stdout.strip().splitlines()[-1]))


def _cpu_s() -> float:
    """CPU time [s] of this process and of its waited-for children (the figure workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def time_analysis(bag: Path, out: Path) -> AnalysisTiming:
    """Time `mm analyze` (:func:`mm_bringup.orchestration.run.analyse_bag`) on `bag`, then its metrics and figures paths
    apart.

    The paths are those of ``analyse_bag``: :func:`~mm_bringup.analysis.tracking.load_run`, the Lyapunov series
    with the run's gains (run.json beside the bag), metrics and report; then
    :func:`~mm_bringup.analysis.figures.write_figures` on the loaded run. Outputs go under `out`.
    """
    from mm_bringup.bag import bag_info
    from mm_bringup.orchestration.run import analyse_bag

    info = bag_info(bag)
    messages = sum(info.counts.values())
    size = sum(p.stat().st_size for p in Path(bag).iterdir() if p.is_file())
    wall, cpu = time.perf_counter(), _cpu_s()
    analyse_bag(bag, out)  # imports matplotlib and Pinocchio inside the timing, as `mm analyze`
    total_s, total_cpu_s = time.perf_counter() - wall, _cpu_s() - cpu

    from mm_bringup.analysis import tracking
    from mm_bringup.analysis.figures import write_figures
    from mm_control.gains import load_gains

    try:
        run_info = json.loads((Path(bag).parent / "run.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        run_info = {}
    alone = out / "paths-alone"
    alone.mkdir(parents=True, exist_ok=True)
    wall = time.perf_counter()
    run = tracking.load_run(bag)
    lyap = None
    if bool(np.isfinite(run.V_des[:, 3]).any()):
        lyap = tracking.lyapunov_series(run, K=load_gains(run_info.get("gains")).arm.K)
    metrics = tracking.compute_metrics(run, info=run_info, V3=None if lyap is None else lyap["V3"])
    tracking.write_metrics(metrics, alone / "metrics.json")
    tracking.write_report(metrics, alone / "report.md")
    metrics_s = time.perf_counter() - wall
    wall = time.perf_counter()
    write_figures(run, alone / "figures", controller=str(metrics["controller"]),
                  arm_window_s=tuple(metrics["window"]["arm_s"]), lyapunov=lyap)
    figures_s = time.perf_counter() - wall
    return AnalysisTiming(messages=messages, bag_bytes=size, total_s=total_s, total_cpu_s=total_cpu_s,
                          metrics_s=metrics_s, figures_s=figures_s)


def analysis_rows(a: AnalysisTiming, source: str, add: Callable[..., None]) -> None:
    """The ``analysis`` rows of one :class:`AnalysisTiming`; `source` says which bag it timed (a path the user gave,
    or the bench's own run, whose temporary folder names no machine's files)."""
    add("analysis", None, a.messages / a.total_s, "msg/s",
        f"`mm analyze`, figures included: {a.messages} messages, bag {a.bag_bytes / 1e6:.1f} MB, "
        f"{a.total_s:.2f} s wall, {a.total_cpu_s:.2f} s CPU ({a.messages / a.total_cpu_s:,.0f} msg/s of CPU); "
        f"its paths alone: metrics {a.metrics_s:.2f} s, figures {a.figures_s:.2f} s ({source})")
    add("analysis:metrics", None, a.messages / a.metrics_s, "msg/s",
        "load_run + Lyapunov + metrics.json + report.md, without the figures")
    add("analysis:figures", None, a.figures_s, "s", "write_figures: the paper's Figs. 5-10 (or 11-12) + Lyapunov")


