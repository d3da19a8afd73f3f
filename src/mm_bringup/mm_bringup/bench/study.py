"""`mm bench`'s study rows: the same samples bare and as Ray tasks, on the scalar engine (one sample a task) and on
the batched one (one batch a task); the shipped study end to end."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class StudyTiming:
    """Wall seconds of `samples` study samples of `duration_s` each: run bare, and on Ray per worker count
    (`ray_s`, from the first submission to the last result; `start_s`: ray.init)."""

    samples: int
    duration_s: float
    bare_s: float
    ray_s: dict[int, float]
    start_s: dict[int, float]


def bench_study(samples: int, duration_s: float, workers: tuple[int, ...] = (1, 2)) -> StudyTiming:
    """The ``study`` rows' measurements (module docstring). Each Ray run first warms every worker with one short
    sample (imports, plant construction), so that the figure is the steady state a long study sees."""
    from mm_bringup.study.engine import SampleConfig, run_sample
    from mm_control.registry import DEFAULT
    from mm_bringup.study.runner import run_task

    configs = [SampleConfig(controller=DEFAULT, hardware="paper_no_coulomb", plant="pybullet",
                            duration=duration_s, model={"mass_scale": 0.9 + 0.2 * i / max(samples - 1, 1)})
               for i in range(samples)]
    run_sample(configs[0])  # this process's imports
    start = time.perf_counter()
    for cfg in configs:
        run_sample(cfg)
    bare_s = time.perf_counter() - start
    warm = SampleConfig(controller=DEFAULT, hardware="paper_no_coulomb", duration=0.1).as_dict()
    ray_s, start_s, _ = _time_on_ray(run_task, {"num_cpus": 1}, (warm,), [(cfg.as_dict(),) for cfg in configs],
                                     workers)
    return StudyTiming(samples=samples, duration_s=duration_s, bare_s=bare_s, ray_s=ray_s, start_s=start_s)


def _time_on_ray(task: Callable[..., Any], options: dict[str, Any], warm: tuple[Any, ...],
                 work: Sequence[tuple[Any, ...]], workers: Sequence[int]
                 ) -> tuple[dict[int, float], dict[int, float], dict[int, list[Any]]]:
    """({workers: wall seconds}, {workers: ray.init seconds}, {workers: the results}): on a local Ray with each
    count of `workers` (this machine, loopback, no dashboard, the study workers' environment), `task` as a Ray
    task of `options` with each arguments of `work` submitted at once, from the first submission to the last
    result; every worker first runs `task(*warm)` once (imports, first calls), not counted."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    from mm_bringup.study.runner import WORKER_ENV

    ray_s, start_s, results = {}, {}, {}
    for n in workers:
        t0 = time.perf_counter()
        ray.init(address="local", num_cpus=n, include_dashboard=False, _node_ip_address="127.0.0.1",
                 runtime_env={"env_vars": dict(WORKER_ENV)}, log_to_driver=False, logging_level="WARNING")
        start_s[n] = time.perf_counter() - t0
        try:
            remote = ray.remote(**options)(task)
            ray.get([remote.remote(*warm) for _ in range(n)])
            t0 = time.perf_counter()
            results[n] = ray.get([remote.remote(*args) for args in work])
            ray_s[n] = time.perf_counter() - t0
        finally:
            ray.shutdown()
    return ray_s, start_s, results


def _loop_s(results: Sequence[list[dict[str, Any]]]) -> float:
    """The BatchLoops' own seconds (construction and run: the samples' ``wall_s``, summed) of batch tasks'
    `results`; RuntimeError when a batch ran on the scalar engine instead."""
    for metrics in (m for result in results for m in result):
        if "batch_fallback" in metrics:
            raise RuntimeError(f"a bench batch ran on the scalar engine: {metrics['batch_fallback']}")
    return float(sum(m["wall_s"] for result in results for m in result))


@dataclass(frozen=True)
class BatchedRayTiming:
    """Wall seconds of `batches` batches of `size` samples of `controller`, `duration_s` each, on the batched
    engine: bare, one after the other in this process (`bare_s`), and on Ray per worker count (`ray_s`, from the
    first submission to the last result; `start_s`: ray.init). `loop_s`: the BatchLoops' own seconds in each
    (construction and run, without the metrics; key 0: bare), what the Ray figures owe to the work itself."""

    controller: str
    batches: int
    size: int
    duration_s: float
    bare_s: float
    ray_s: dict[int, float]
    start_s: dict[int, float]
    loop_s: dict[int, float]


def bench_batched_ray(size: int = 128, duration_s: float = 2.0, *, batches: int = 2,
                      workers: tuple[int, ...] = (1, 2)) -> BatchedRayTiming:
    """The ``study:batched`` rows' measurements: `batches` batches of `size` samples of the paper's proposed law
    (:func:`mm_bringup.study.batch.bench_configs`: exact-model plant, paper hardware, radio loss, every sample its
    own seed), each batch one call of the study runner's batch task
    (:func:`mm_bringup.study.runner.run_batch_task`: the BatchLoop, then each sample's metrics), bare in this
    process one after the other, then one batch a Ray task with the runner's task options. This process and every
    Ray worker first run one small batch (imports, numba's kernels), not counted."""
    from mm_bringup.analysis.tracking import paper_law
    from mm_bringup.study.batch import bench_configs
    from mm_bringup.study.runner import run_batch_task, task_options

    controller = paper_law("proposed")
    work = [([c.as_dict() for c in bench_configs(controller, size, duration_s, first_seed=k * size)],)
            for k in range(batches)]
    warm = ([c.as_dict() for c in bench_configs(controller, 2, 0.1)],)
    run_batch_task(*warm)
    start = time.perf_counter()
    bare = [run_batch_task(*args) for args in work]
    bare_s = time.perf_counter() - start
    ray_s, start_s, results = _time_on_ray(run_batch_task, task_options(), warm, work, workers)
    loop_s = {0: _loop_s(bare), **{n: _loop_s(r) for n, r in results.items()}}
    return BatchedRayTiming(controller=controller, batches=batches, size=size, duration_s=duration_s, bare_s=bare_s,
                            ray_s=ray_s, start_s=start_s, loop_s=loop_s)


#: The shipped study the scale row runs, and the sample count its figure is extrapolated to.
SCALE_STUDY = "paper_box"
SCALE_TARGET_SAMPLES = 1000


def bench_study_scale(samples: int, *, workers: int = 2, duration_s: float | None = None) -> tuple[float, int]:
    """(wall seconds, runs) of the shipped :data:`SCALE_STUDY` at `samples` samples (both its controllers, its
    plant: the batched engine), end to end through `mm study`'s runner on a local Ray with `workers` workers,
    into a temporary folder: drawing, validating and writing the samples, Ray's start, every run, the table and
    the report. `duration_s` shortens each run (None: the trajectory's 40 s)."""
    import dataclasses
    import tempfile
    from importlib import resources
    from pathlib import Path

    from mm_bringup.study.runner import prepare, run_study
    from mm_bringup.study.spec import load_study

    path = Path(str(resources.files("mm_bringup") / "config" / "studies" / f"{SCALE_STUDY}.yaml"))
    spec = load_study(path)
    spec = dataclasses.replace(spec, samples=samples, base=dataclasses.replace(spec.base, duration=duration_s))
    with tempfile.TemporaryDirectory(prefix="mm-bench-scale-") as tmp:
        out = Path(tmp) / SCALE_STUDY
        start = time.perf_counter()
        todo = prepare(spec, out)
        code = run_study(out, todo, workers=workers, progress=False)
        wall = time.perf_counter() - start
    if code != 0:
        raise RuntimeError(f"the {SCALE_STUDY} study at {samples} samples ended with status {code}")
    return wall, samples * len(spec.controllers)
