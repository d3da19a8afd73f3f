"""`mm study`: run a study file, resume it, replay one sample as the full graph, rebuild its report."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mm_description.errors import ConfigError
from mm_description.files import load_yaml

USAGE = """mm study FILE [--out DIR] [--workers N] [--address ADDR [--resource NAME=AMOUNT]]
       mm study resume DIR [--workers N] [--address ADDR [--resource NAME=AMOUNT]]
       mm study rerun DIR SAMPLE [--controller C] [--out RUN]
       mm study engines DIR SAMPLE [--controller C]
       mm study report DIR
       mm study compare DIR OTHER_DIR
       mm study fit DIR [--trials N] [--batch B] [--seed S] [--workers N] [--address ADDR [--resource NAME=AMOUNT]]
       mm study calibrate FAMILY --out DIR [--evaluations N] [--population P] [--seed S] [--no-confirm]
                                 [--workers N] [--address ADDR [--resource NAME=AMOUNT]]
       mm study selection CALIBRATION_DIR ..."""


def _ray_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="local Ray: worker processes (default: one per core); ignored with --address")
    p.add_argument("--address", default=None,
                   help="join the Ray cluster at ADDR (host:port of `ray start --head`; default: $RAY_ADDRESS, "
                        "else an embedded local Ray on loopback)")
    p.add_argument("--resource", action="append", default=[], metavar="NAME=AMOUNT",
                   help="a custom Ray resource every task also needs, e.g. worker_only=1 to keep tasks on the nodes "
                        "started with --resources '{\"worker_only\": N}' (repeatable)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _parser(command: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"mm study{'' if command == 'run' else ' ' + command}", usage=USAGE)
    if command == "run":
        p.add_argument("file", type=Path, help="study YAML file (docs/studies.md)")
        p.add_argument("--out", type=Path, default=None, help="study folder (default: studies/<name>/)")
        _ray_options(p)
    elif command == "resume":
        p.add_argument("dir", type=Path, help="a study folder")
        _ray_options(p)
    elif command in ("rerun", "engines"):
        p.add_argument("dir", type=Path, help="a study folder")
        p.add_argument("sample", type=int, help="sample number")
        p.add_argument("--controller", default=None, help="which controller's run (default: the study's first)")
        if command == "rerun":
            p.add_argument("--out", type=Path, default=None, help="run directory (default: DIR/samples/<n>/<c>/run)")
    elif command == "fit":
        p.add_argument("dir", type=Path, help="a finished study folder whose vary holds ranges (e.g. paper_box)")
        p.add_argument("--trials", type=int, default=40, help="TPE trials beyond the study's rows (default: 40)")
        p.add_argument("--batch", type=int, default=None, help="trials per batch (default: the workers)")
        p.add_argument("--seed", type=int, default=0, help="seed of the TPE sampler (default: 0)")
        _ray_options(p)
    elif command == "calibrate":
        p.add_argument("family", type=Path, help="a study file whose vary holds the family's bounded ranges and "
                                                 "choices (e.g. mm_bringup/config/calibration/*.yaml)")
        p.add_argument("--out", type=Path, required=True, help="calibration folder (must not exist)")
        p.add_argument("--evaluations", type=int, default=2000, help="runs of the proposed law, at least "
                                                                     "(default: 2000)")
        p.add_argument("--population", type=int, default=32, help="CMA-ES population per generation (default: 32)")
        p.add_argument("--seed", type=int, default=0, help="seed of CMA-ES (default: 0)")
        p.add_argument("--no-confirm", action="store_true", help="skip the best point's PyBullet runs")
        _ray_options(p)
    elif command == "selection":
        p.add_argument("dirs", type=Path, nargs="+", help="finished calibration folders (mm study calibrate --out)")
    elif command == "compare":
        p.add_argument("dir", type=Path, help="a finished study folder")
        p.add_argument("other", type=Path, help="a finished study folder of the same samples (e.g. on another plant)")
    else:
        p.add_argument("dir", type=Path, help="a study folder")
    return p


def main(argv: Sequence[str]) -> int:
    argv = list(argv)
    command = argv[0] if argv and argv[0] in ("resume", "rerun", "engines", "report", "compare", "fit",
                                                   "calibrate", "selection") else "run"
    if command != "run":
        argv = argv[1:]
    if argv[:1] in (["-h"], ["--help"]) and command == "run":
        print(USAGE)
        print("\nSee docs/studies.md for the study file and what a study writes.")
        return 0
    args = _parser(command).parse_args(argv)
    try:
        return {"run": _run, "resume": _resume, "rerun": _rerun, "engines": _engines, "report": _report,
                "compare": _compare, "fit": _fit, "calibrate": _calibrate,
                "selection": _selection}[command](args)
    except ConfigError as exc:
        print(f"mm study: configuration error: {exc}", file=sys.stderr)
        return 2


def _check_workers(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "an integer >= 1")


#: Resources Ray names itself (a task takes its CPU through num_cpus).
RAY_BUILTIN_RESOURCES = ("CPU", "GPU", "memory", "object_store_memory")


def resources(items: Sequence[str]) -> dict[str, float]:
    """{name: amount} of ``--resource NAME=AMOUNT`` (AMOUNT default 1); ConfigError for a bad one."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, amount = item.partition("=")
        name = name.strip()
        try:
            value = float(amount) if sep else 1.0
        except ValueError:
            value = math.nan
        if not name or name in RAY_BUILTIN_RESOURCES or not math.isfinite(value) or not 0.0 < value <= 1e6:
            raise ConfigError("--resource", item, "NAME=AMOUNT: a custom Ray resource (not "
                              f"{', '.join(RAY_BUILTIN_RESOURCES)}) and an amount in (0, 1e6]")
        out[name] = value
    return out


def _run(args: argparse.Namespace) -> int:
    from mm_bringup.study.runner import prepare, run_study  # noqa: PLC0415
    from mm_bringup.study.spec import load_study  # noqa: PLC0415

    _check_workers(args)
    spec = load_study(args.file)
    out = args.out or Path("studies") / spec.name
    if (out / "study.yaml").exists():
        raise ConfigError("--out", str(out), f"a folder without a study (this one holds one: mm study resume {out})")
    needs = resources(args.resource)
    samples = prepare(spec, out)
    code = run_study(out, samples, workers=args.workers, address=args.address, progress=not args.no_progress,
                     resources=needs)
    if code == 0:
        print(f"study {spec.name}: {out / 'results.parquet'}, {out / 'summary.md'}")
    return code


def _resume(args: argparse.Namespace) -> int:
    from mm_bringup.study.runner import load_prepared, run_study  # noqa: PLC0415

    _check_workers(args)
    needs = resources(args.resource)
    _spec, samples = load_prepared(args.dir)
    code = run_study(args.dir, samples, workers=args.workers, address=args.address, progress=not args.no_progress,
                     resources=needs)
    if code == 0:
        print(f"study resumed and finished: {args.dir / 'results.parquet'}, {args.dir / 'summary.md'}")
    return code


def _fit(args: argparse.Namespace) -> int:
    import os  # noqa: PLC0415

    from mm_bringup.study.fit import main_fit  # noqa: PLC0415

    _check_workers(args)
    if args.trials < 0:
        raise ConfigError("--trials", args.trials, "an integer >= 0")
    batch = args.batch or args.workers or os.cpu_count() or 1
    if batch < 1:
        raise ConfigError("--batch", args.batch, "an integer >= 1")
    return main_fit(args.dir, trials=args.trials, batch=batch, seed=args.seed, workers=args.workers,
                    address=args.address, resources=resources(args.resource))


def _calibrate(args: argparse.Namespace) -> int:
    from mm_bringup.study.calibrate import calibrate  # noqa: PLC0415

    _check_workers(args)
    if not 1 <= args.evaluations <= 1_000_000:
        raise ConfigError("--evaluations", args.evaluations, "an integer in [1, 1000000]")
    if not 2 <= args.population <= 4096:
        raise ConfigError("--population", args.population, "an integer in [2, 4096]")
    calibrate(args.family, args.out, evaluations=args.evaluations, population=args.population, seed=args.seed,
              workers=args.workers, address=args.address, resources=resources(args.resource),
              confirm=not args.no_confirm,
              log=lambda line: print(line, file=sys.stderr, flush=True))
    print((args.out / "calibration.md").read_text(encoding="utf-8"))
    print(f"wrote {args.out}/ (calibration.md, calibration.json, evaluations.jsonl)")
    return 0


def _selection(args: argparse.Namespace) -> int:
    from mm_bringup.study.calibrate import selection_lines  # noqa: PLC0415

    results = []
    for folder in args.dirs:
        path = folder / "calibration.json"
        if not path.is_file():
            raise ConfigError("CALIBRATION_DIR", str(folder), "a finished calibration folder (with calibration.json)")
        results.append(json.loads(path.read_text(encoding="utf-8")))
    print("\n".join(selection_lines(results)))
    return 0


def _report(args: argparse.Namespace) -> int:
    from mm_bringup.study import report  # noqa: PLC0415

    if not (args.dir / "results.parquet").exists():
        raise ConfigError("DIR", str(args.dir), "a study folder holding results.parquet")
    doc = load_yaml(args.dir / "study.yaml", what="study file")
    if not isinstance(doc, dict) or not isinstance(doc.get("study"), dict):
        raise ConfigError("study", None, "a mapping (the study.yaml that mm study wrote)",
                          source=str(args.dir / "study.yaml"))
    spec = doc["study"]
    rows = report.read_table(args.dir)
    report.write_report(rows, args.dir, spec_document=spec)
    print(f"wrote {args.dir / 'summary.md'} and {args.dir / 'figures'}/")
    return 0


def _compare(args: argparse.Namespace) -> int:
    """Two studies of the same samples, paired: how far the second's metrics are from the first's."""
    from mm_bringup.study import report  # noqa: PLC0415

    for field, folder in (("DIR", args.dir), ("OTHER_DIR", args.other)):
        if not (folder / "results.parquet").exists():
            raise ConfigError(field, str(folder), "a finished study folder holding results.parquet")
    comparison = report.compare_studies(report.read_table(args.dir), report.read_table(args.other))
    print("\n".join(report.compare_lines(comparison, (args.dir.name, args.other.name))))
    return 0


def _sample(args: argparse.Namespace) -> tuple[Path, str, Any]:
    """(sample folder, controller, SampleConfig) of ``DIR SAMPLE [--controller C]``; ConfigError for a bad one."""
    from mm_bringup.study.engine import SampleConfig  # noqa: PLC0415
    from mm_bringup.study.runner import sample_dir  # noqa: PLC0415

    folder = sample_dir(args.dir, args.sample)
    if not folder.is_dir():
        raise ConfigError("SAMPLE", args.sample, f"a sample of {args.dir} (samples/<n>/ holds them)")
    controllers = sorted(p.name for p in folder.iterdir() if (p / "config.json").exists())
    controller = args.controller or controllers[0]
    if controller not in controllers:
        raise ConfigError("--controller", controller, str(controllers))
    cfg = SampleConfig.from_dict(json.loads((folder / controller / "config.json").read_text(encoding="utf-8")))
    return folder, controller, cfg


def _engines(args: argparse.Namespace) -> int:
    """The sample on the in-process and on the batched engine, row by row: where the two part."""
    from mm_bringup.study.batch import engine_gap  # noqa: PLC0415
    from mm_bringup.study.engine import located  # noqa: PLC0415

    _, controller, cfg = _sample(args)
    print(f"sample {args.sample} / {controller}: largest relative difference of the recorded rows, "
          "in-process against batched, per second of the run")
    for t, gap in engine_gap(located(cfg, args.dir.resolve())):
        print(f"  t < {t:6.1f} s   {gap:.2e}")
    return 0


def _rerun(args: argparse.Namespace) -> int:
    """The sample as the full graph, with its bag; its metrics compared with the study's row."""
    from mm_bringup.orchestration.run import execute, summarize  # noqa: PLC0415
    from mm_bringup.orchestration.run_config import RunOptions, prepare  # noqa: PLC0415
    from mm_bringup.study.engine import flatten, located, rerun_differences  # noqa: PLC0415
    from mm_bringup.study.runner import metrics_path  # noqa: PLC0415

    folder, controller, cfg = _sample(args)
    files = located(cfg, args.dir.resolve())  # the study's copies of its files, wherever the folder now is
    hardware = str((folder / "hardware.yaml").resolve()) if (folder / "hardware.yaml").exists() else files.hardware
    own = folder / controller / "gains.yaml"  # the controller's params file with the sample's gains
    gains = own.resolve() if own.exists() else (Path(files.gains) if files.gains else None)
    trajectory = str((folder / "trajectory.yaml").resolve()) if (folder / "trajectory.yaml").exists() \
        else files.trajectory  # the sample's initial errors
    options = RunOptions(controller=controller, trajectory=trajectory, hardware=hardware, gains=gains,
                         plant=cfg.plant, duration_s=cfg.duration, seed=cfg.seed, control_rate_hz=cfg.control_rate,
                         out=args.out or folder / controller / "run",
                         robot=tuple(f"{k}={float(v)!r}" for k, v in cfg.robot.items()),
                         model=tuple(f"{k}={float(v)!r}" for k, v in cfg.model.items()))
    result = execute(prepare(options))
    print(summarize(result))
    if result.failures or result.metrics is None:
        return 1
    study_path = metrics_path(args.dir, args.sample, controller)
    if not study_path.exists():
        print(f"the study has no result for sample {args.sample} / {controller} yet; nothing to compare")
        return 0
    ours = flatten(result.metrics)
    differ, engine, tolerance = rerun_differences(ours, json.loads(study_path.read_text(encoding="utf-8")))
    within = "bit for bit" if tolerance == 0.0 else f"to {tolerance:g} relative"
    if differ:
        print(f"DIFFERS from the study's row ({engine} engine, {within}) in {len(differ)} metrics: {differ}")
        return 1
    print(f"metrics.json equals the study's row for sample {args.sample} / {controller} "
          f"({len(ours)} metrics, {within}: the row's {engine} engine)")
    return 0
