"""Run a study on Ray: one task per (sample, controller), every finished one written to disk as it ends.

Local by default: an embedded Ray on loopback with one worker per core, usage reporting off, BLAS threads 1 per
worker, stopped at the end. With an address (``--address`` or ``RAY_ADDRESS``) it joins a cluster made with ``ray
start`` and ships the code with the job; every task receives the contents of the files the study names
(:mod:`.job`), so a worker needs the pinned dependencies only. A task whose worker dies is retried by Ray
(``max_retries``); a sample that raises or diverges is a row with its reason. Each result is written atomically to
``samples/<sample>/<controller>/metrics.json``; the table is built from those files, so a stopped or killed study
resumes (:func:`run_study` with ``resume=True``) without recomputing what is there.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml

from mm_bringup.study import job, report
from mm_bringup.study.engine import (IN_PROCESS, SampleConfig, gains_document, hardware_document, load_sample_gains,
                                     located, mm_run_command, resolve_gain_overrides, robot_and_model, run_sample,
                                     trajectory_document)
from mm_bringup.study.sampling import draw
from mm_bringup.study.spec import StudySpec, parse_study
from mm_description.errors import ConfigError
from mm_sim.bridge_config import BridgeConfig

#: Times Ray reruns a task whose worker process died (a task that raises is not retried: it is a row).
MAX_RETRIES = 3
#: Environment of every worker: one BLAS thread (the samples are the parallelism).
WORKER_ENV = job.WORKER_ENV


def sample_config(spec: StudySpec, values: Mapping[str, Any], controller: str, *,
                  root: str | Path | None = None) -> SampleConfig:
    """The concrete run of one sample and controller: `spec.base` with the sampled `values` applied (`root`: the
    folder of the base's relative file names, the study folder)."""
    b = spec.base
    hardware: dict[str, dict[str, Any]] = {}
    robot, model = dict(b.robot), dict(b.model)
    gains_flat: dict[str, Any] = {}
    initial: dict[str, float] = {}
    seed, control_rate = b.seed, b.control_rate
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if key == "seed":
            seed = int(value)
        elif key == "control_rate":
            control_rate = float(value)
        elif head == "robot":
            robot[rest] = float(value)
        elif head == "model":
            model[rest] = float(value)
        elif head == "hardware":
            section, _, name = rest.partition(".")
            hardware.setdefault(section, {})[name] = value
        elif head == "trajectory":  # trajectory.initial_state.<name>[i]
            initial[rest.partition(".")[2]] = float(value)
        else:
            gains_flat[key] = value
    cfg = SampleConfig(controller=controller, trajectory=b.trajectory, hardware=b.hardware,
                       hardware_overrides=hardware, plant=b.plant, duration=b.duration,
                       control_rate=control_rate, gains=b.gains, robot=robot, model=model, seed=seed,
                       initial_state=initial)
    if gains_flat:
        base_gains = located(cfg, root).gains
        cfg = replace(cfg, gain_overrides=resolve_gain_overrides(base_gains, gains_flat, controller))
    return cfg


def typed_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """Sampled values in the type of what they set: a tick count or the seed is an integer (a drawn number
    floored), a switch a bool; the table and study.yaml record these, the values that ran."""
    from dataclasses import fields  # noqa: PLC0415

    from mm_sim.config import SECTIONS  # noqa: PLC0415

    out: dict[str, Any] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        default: Any = 0 if key == "seed" else None
        if head == "hardware":
            section, _, name = rest.partition(".")
            default = {f.name: f.default for f in fields(SECTIONS[section])}.get(name)
        if isinstance(default, bool):
            out[key] = bool(value)
        elif isinstance(default, int) and isinstance(value, float):
            out[key] = int(math.floor(value))
        else:
            out[key] = value
    return out


def atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def sample_dir(out: Path, sample: int) -> Path:
    return out / "samples" / f"{sample:04d}"


def prepare(spec: StudySpec, out: Path) -> list[dict[str, Any]]:
    """Copy the files the study names into `out` (:func:`.job.copy_inputs`), validate every sample (exit 2 before
    any runs), write study.yaml and each sample's files; the samples. Every path a sample's files hold is
    relative to `out`, so the folder may move."""
    drawn = list(map(typed_values, draw(spec)))
    for i, values in enumerate(drawn):
        for c in spec.controllers:
            try:
                cfg = sample_config(spec, values, c)
                robot_and_model(cfg)
                load_sample_gains(cfg)
                trajectory_document(cfg)
                BridgeConfig(control_rate_hz=float(cfg.control_rate))  # the rate the bridge accepts
            except ConfigError as err:
                raise ConfigError(f"sample {i}: {err.field}", err.value, err.allowed, source=spec.source) from None
    spec, inputs = job.copy_inputs(spec, out)
    out.mkdir(parents=True, exist_ok=True)
    samples = [{"sample": i, "values": values,
                "configs": {c: sample_config(spec, values, c, root=out) for c in spec.controllers}}
               for i, values in enumerate(drawn)]
    doc = {"study": spec.as_document(), "source": spec.source, "inputs": inputs,
           "samples": [{"sample": s["sample"], "values": s["values"]} for s in samples]}
    atomic_write(out / "study.yaml", yaml.safe_dump(doc, sort_keys=False))
    for s in samples:
        d = sample_dir(out, s["sample"])
        rel = d.relative_to(out)
        d.mkdir(parents=True, exist_ok=True)
        first = next(iter(s["configs"].values()))
        hw = hardware_document(located(first, out))
        hw_file = None
        if hw is not None:
            hw_file = (rel / "hardware.yaml").as_posix()
            atomic_write(d / "hardware.yaml", yaml.safe_dump(hw, sort_keys=False))
        traj, traj_file = trajectory_document(located(first, out)), None  # the sample's initial errors
        if traj is not None:
            traj_file = (rel / "trajectory.yaml").as_posix()
            atomic_write(d / "trajectory.yaml", yaml.safe_dump(traj, sort_keys=False))
        for c, cfg in s["configs"].items():
            (d / c).mkdir(exist_ok=True)
            gains, gains_file = gains_document(located(cfg, out)), None  # the controller's own file, overrides applied
            if gains is not None:
                gains_file = (rel / c / "gains.yaml").as_posix()
                atomic_write(d / c / "gains.yaml", yaml.safe_dump(gains, sort_keys=False))
            atomic_write(d / c / "config.json", json.dumps(cfg.as_dict(), indent=1) + "\n")
            command = mm_run_command(cfg, hardware_file=hw_file, gains_file=gains_file, trajectory_file=traj_file)
            atomic_write(d / c / "command.txt", " ".join(command) + f" --out {(rel / c / 'run').as_posix()}\n")
    return samples


def load_prepared(out: Path) -> tuple[StudySpec, list[dict[str, Any]]]:
    """The spec and samples of an existing study folder (for resume and rerun)."""
    path = out / "study.yaml"
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError:
        raise ConfigError("DIR", str(out), "a study folder (holding study.yaml)") from None
    spec = parse_study(doc["study"], source=str(path))
    samples = []
    for s in doc["samples"]:
        configs = {c: SampleConfig.from_dict(json.loads((sample_dir(out, s["sample"]) / c / "config.json").read_text()))
                   for c in spec.controllers}
        samples.append({"sample": s["sample"], "values": s["values"], "configs": configs})
    return spec, samples


def init_ray(workers: int | None, address: str | None, controllers: tuple[str, ...] = ()) -> tuple[Any, bool]:
    """Ray, connected; True when this process started it (and must stop it). On a cluster the job ships the code
    of the workspace and of `controllers` (:func:`.job.runtime_env`)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray  # noqa: PLC0415 - only `mm study` needs Ray

    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        env = job.runtime_env(controllers, ship_code=True)
        ray.init(address=address, runtime_env=env, log_to_driver=False, logging_level="WARNING")
        return ray, False
    env = job.runtime_env(controllers, ship_code=False)
    ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, include_dashboard=False,
             _node_ip_address="127.0.0.1", runtime_env=env, log_to_driver=False, logging_level="WARNING")
    return ray, True


class Progress:
    """One line on stderr: done and failed counts, rate, ETA."""

    def __init__(self, total: int, done: int, *, enabled: bool) -> None:
        self.total, self.done, self.failed, self.new = total, done, 0, 0
        self.start = time.monotonic()
        self.enabled = enabled
        self.show()

    def add(self, failed: bool) -> None:
        self.done += 1
        self.new += 1
        self.failed += int(failed)
        self.show()

    def show(self) -> None:
        if not self.enabled:
            return
        elapsed = time.monotonic() - self.start
        rate = self.new / elapsed if elapsed > 0 and self.new else 0.0
        eta = (self.total - self.done) / rate if rate else math.nan
        eta_text = time.strftime("%H:%M:%S", time.gmtime(eta)) if math.isfinite(eta) else "--:--:--"
        bar = "#" * int(30 * self.done / max(self.total, 1))
        sys.stderr.write(f"\r[{bar:<30s}] {self.done}/{self.total} done, {self.failed} failed, ETA {eta_text}")
        if self.done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def metrics_path(out: Path, sample: int, controller: str) -> Path:
    return sample_dir(out, sample) / controller / "metrics.json"


def task_options(resources: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The Ray options of a study task: retries, one CPU, and the custom `resources` each task also needs."""
    options: dict[str, Any] = {"max_retries": MAX_RETRIES, "retry_exceptions": False, "num_cpus": 1}
    if resources:
        options["resources"] = {str(k): float(v) for k, v in resources.items()}
    return options


def run_study(out: Path, samples: list[dict[str, Any]], *, workers: int | None = None, address: str | None = None,
              progress: bool = True, resources: Mapping[str, float] | None = None) -> int:
    """Run every (sample, controller) without a metrics.json yet, then write the table and the report.

    `resources`: custom Ray resources each task needs (e.g. a label only worker nodes have). Exit status 0 when
    every task finished (diverged samples included), 130 when interrupted.
    """
    todo = [(s["sample"], c, cfg) for s in samples for c, cfg in s["configs"].items()
            if not metrics_path(out, s["sample"], c).exists()]
    total = sum(len(s["configs"]) for s in samples)
    bar = Progress(total, total - len(todo), enabled=progress and (sys.stderr.isatty() or
                                                                   os.environ.get("MM_PROGRESS") == "1"))
    if todo:
        controllers = tuple(dict.fromkeys(c for _, c, _ in todo))
        ray, started = init_ray(workers, address, controllers)
        try:
            options = task_options(resources)
            remote = ray.remote(**options)(run_task)
            remote_batch = ray.remote(**options)(run_batch_task)
            shipped = ray.put(job.bundle(out, controllers, local=started))
            batches, single = batch_groups(todo, workers=workers or os.cpu_count() or 1, root=out)
            pending = {remote.remote(cfg.as_dict(), shipped): [(i, c)] for i, c, cfg in single}
            pending.update({remote_batch.remote([cfg.as_dict() for _, _, cfg in group], shipped):
                            [(i, c) for i, c, _ in group] for group in batches})
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
                for ref in ready:
                    keys = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                        results = result if isinstance(result, list) else [result]
                    except Exception as exc:  # noqa: BLE001 - a task lost after its retries is a row too
                        results = [{"controller": c, "diverged": True, "wall_s": math.nan,
                                    "reason": f"task failed after {MAX_RETRIES} retries: {type(exc).__name__}: {exc}"}
                                   for _, c in keys]
                    for (i, c), metrics in zip(keys, results):
                        atomic_write(metrics_path(out, i, c), json.dumps(metrics, indent=2, sort_keys=True) + "\n")
                        bar.add(bool(metrics.get("diverged")))
                if not ready:
                    bar.show()
        except KeyboardInterrupt:
            sys.stderr.write(f"\nmm study: interrupted; the finished samples are kept. Finish with: "
                             f"mm study resume {out}\n")
            return 130
        finally:
            if started:
                ray.shutdown()
    rows = collect_rows(out, samples)
    report.write_table(rows, out)
    report.write_report(rows, out, spec_document=yaml.safe_load((out / "study.yaml").read_text())["study"])
    return 0


def run_task(config: dict[str, Any], shipped: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The Ray task: one sample on the in-process engine, its files and controllers from `shipped` (:func:`.job.
    bundle`; None: the config's file names as they are)."""
    root = job.prepare_worker(shipped) if shipped is not None else None
    return run_sample(SampleConfig.from_dict(config), root=root)


#: The most samples one batched task steps together.
MAX_BATCH = 256


def batch_groups(todo: list[tuple[int, str, SampleConfig]], *, workers: int, root: str | Path | None = None
                 ) -> tuple[list[list[Any]], list[Any]]:
    """(batches, the rest): the tasks the batched engine runs (exact-model plant, a controller with a batched step,
    nothing it does not do), grouped by controller and control rate into at most `workers` batches per group of at
    most MAX_BATCH samples; the others one by one. `root`: the folder of the configs' relative file names."""
    from mm_bringup.study.batch import unsupported  # noqa: PLC0415

    by_rate: dict[tuple[str, float], list[Any]] = {}
    single = []
    for task in todo:
        cfg = task[2]
        try:
            why = unsupported(located(cfg, root))
        except ConfigError as err:
            why = str(err)
        if why:
            single.append(task)
        else:
            by_rate.setdefault((cfg.controller, float(cfg.control_rate)), []).append(task)
    batches = []
    for tasks in by_rate.values():
        size = min(MAX_BATCH, max(1, math.ceil(len(tasks) / max(1, workers))))
        batches += [tasks[k:k + size] for k in range(0, len(tasks), size)]
    return batches, single


def run_batch_task(configs: list[dict[str, Any]], shipped: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """The Ray task of a batch: the samples on the batched engine; on the scalar engine one by one if the batch
    cannot run (each metrics.json then says why under ``batch_fallback``). `shipped`: as :func:`run_task`'s."""
    from mm_bringup.study.batch import run_samples  # noqa: PLC0415

    root = job.prepare_worker(shipped) if shipped is not None else None
    cfgs = [SampleConfig.from_dict(c) for c in configs]
    try:
        return run_samples(cfgs, root=root)
    except Exception as exc:  # noqa: BLE001 - e.g. a sample whose reference cannot be computed: the scalar engine says why
        why = f"{type(exc).__name__}: {exc}"
        return [{**run_sample(cfg, root=root), "batch_fallback": why} for cfg in cfgs]


def collect_rows(out: Path, samples: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per sample and controller, from the metrics.json files (each sample once, by construction)."""
    from mm_bringup.study.engine import flatten  # noqa: PLC0415

    rows = []
    for s in samples:
        for c in s["configs"]:
            path = metrics_path(out, s["sample"], c)
            if not path.exists():
                continue
            m = json.loads(path.read_text(encoding="utf-8"))
            row: dict[str, Any] = {"sample": s["sample"], "controller": c}
            row.update(s["values"])
            row.update(flatten(m))
            for key in ("saturations", "watchdog_trips", "radio.sensor_lost", "radio.command_lost", "ticks"):
                row[key] = m.get(key, None)
            row["diverged"] = bool(m.get("diverged"))
            row["reason"] = str(m.get("reason", ""))
            row["engine"] = str(m.get("engine", IN_PROCESS))
            row["wall_s"] = float(m.get("wall_s", math.nan))
            rows.append(row)
    return rows
