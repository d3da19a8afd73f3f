"""`mm bench`'s study rows: the same samples bare and as Ray tasks."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass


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
    from mm_bringup.study.runner import WORKER_ENV, run_task

    configs = [SampleConfig(controller=DEFAULT, hardware="paper_no_coulomb", plant="pybullet",
                            duration=duration_s, model={"mass_scale": 0.9 + 0.2 * i / max(samples - 1, 1)})
               for i in range(samples)]
    run_sample(configs[0])  # this process's imports
    start = time.perf_counter()
    for cfg in configs:
        run_sample(cfg)
    bare_s = time.perf_counter() - start
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    ray_s, start_s = {}, {}
    for n in workers:
        t0 = time.perf_counter()
        ray.init(address="local", num_cpus=n, include_dashboard=False, _node_ip_address="127.0.0.1",
                 runtime_env={"env_vars": dict(WORKER_ENV)}, log_to_driver=False, logging_level="WARNING")
        start_s[n] = time.perf_counter() - t0
        try:
            remote = ray.remote(num_cpus=1)(run_task)
            warm = SampleConfig(controller=DEFAULT, hardware="paper_no_coulomb", duration=0.1).as_dict()
            ray.get([remote.remote(warm) for _ in range(n)])
            t0 = time.perf_counter()
            ray.get([remote.remote(cfg.as_dict()) for cfg in configs])
            ray_s[n] = time.perf_counter() - t0
        finally:
            ray.shutdown()
    return StudyTiming(samples=samples, duration_s=duration_s, bare_s=bare_s, ray_s=ray_s, start_s=start_s)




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
