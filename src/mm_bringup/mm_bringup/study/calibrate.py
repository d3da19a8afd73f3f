"""Calibrate one hypothesis family of the paper's hardware to its experiment with the proposed law by CMA-ES.

A *family* is a study file: its `base` (hardware, trajectory, plant, rate) and its `vary` (the family's values,
each a bounded distribution or a choice). The objective is :func:`mm_bringup.study.fit.score` of the paper's
proposed law (eqs. 17, 25, 32): the sum of squared log ratios to Table II-III and the text's largest errors.
Each bounded value is searched in its probability coordinate u in [0, 1] (the value is the distribution's
inverse CDF at u: a ``uniform`` range linearly, a ``loguniform`` one on a log scale), a choice as an integer
index. Every generation is one batch per Ray worker on the batched engine (:mod:`mm_bringup.study.batch`).

``cmaes`` (CyberAgent) rather than pycma: its CMA-ES with margin (``CMAwM``) searches the choices (the
drives) beside the continuous values in one ask/tell loop, and it is one small pure-numpy package.
The best point is then run with the held-out baseline (the paper's computed-torque gains, and a labelled
well-damped set), and both laws again on PyBullet (docs/hardware.md, the model-selection table).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mm_bringup.analysis.tracking import PAPER_RMSE, paper_law
from mm_bringup.study import job
from mm_bringup.study.engine import (SampleConfig, hardware_document, mm_run_command, run_sample,
                                     trajectory_document)
from mm_bringup.study.fit import DIVERGED_SCORE, metrics_row, score, targets
from mm_bringup.study.runner import atomic_write, init_ray, run_batch_task, sample_config, task_options, typed_values
from mm_bringup.study.sampling import value_at
from mm_bringup.study.spec import Distribution, StudySpec, load_study
from mm_description.errors import ConfigError

#: Distributions a calibration searches in their probability coordinate (bounded support).
BOUNDED = ("uniform", "loguniform", "truncnormal")
#: A paper number counts as reproduced within this relative distance (the model-selection table).
REPRODUCED_WITHIN = 0.25
#: Share of the evaluations whose values give the reported spread.
TOP_SHARE = 0.05


def _damped_gains() -> str:
    """The labelled well-damped computed-torque gains (not the paper's), held out beside the paper's."""
    from importlib import resources  # noqa: PLC0415

    return str(resources.files("mm_control") / "config" / "gains_computed_torque_damped.yaml")


@dataclass(frozen=True)
class Axis:
    """One searched value: its distribution and, for a choice, its number of options."""

    dist: Distribution
    options: int = 0  # 0: continuous in u in [0, 1]

    def value(self, x: float) -> Any:
        if self.options:
            return self.dist.args[int(np.clip(round(float(x)), 0, self.options - 1))]
        return value_at(self.dist, float(np.clip(x, 0.0, 1.0)), 0)


def axes(spec: StudySpec) -> list[Axis]:
    """The search space of a family; ConfigError for a value it cannot search (an unbounded distribution, a list)."""
    out = []
    for d in spec.vary:
        if d.kind == "choice":
            out.append(Axis(d, len(d.args)))
        elif d.kind in BOUNDED:
            out.append(Axis(d))
        else:
            raise ConfigError(f"vary.{d.key}", d.kind, f"one of {[*BOUNDED, 'choice']} (a bounded range to search)",
                              source=spec.source)
    if not out:
        raise ConfigError("vary", {}, "at least one value to calibrate", source=spec.source)
    return out


def optimizer(space: Sequence[Axis], *, population: int, seed: int) -> Any:
    """The CMA-ES of `space`: every u-coordinate starts at the middle of [0, 1], sigma 0.3; with choices, CMAwM."""
    from cmaes import CMA, CMAwM  # noqa: PLC0415

    bounds = np.array([[0.0, float(a.options - 1)] if a.options else [0.0, 1.0] for a in space])
    mean = bounds.mean(axis=1)
    if any(a.options for a in space):
        steps = np.array([1.0 if a.options else 0.0 for a in space])
        return CMAwM(mean=mean, sigma=0.3, bounds=bounds, steps=steps, seed=seed, population_size=population)
    return CMA(mean=mean, sigma=0.3, bounds=bounds, seed=seed, population_size=population)


def _ask(opt: Any) -> tuple[np.ndarray, np.ndarray]:
    """(the point to evaluate, the point to tell) of one candidate (CMAwM tells its continuous relaxation)."""
    x = opt.ask()
    return x if isinstance(x, tuple) else (x, x)


def values_of(space: Sequence[Axis], x: np.ndarray) -> dict[str, Any]:
    """The family's values at the search point `x`, typed as a study sample's."""
    return typed_values({a.dist.key: a.value(v) for a, v in zip(space, x)})


def evaluate(configs: Sequence[SampleConfig], *, ray: Any, remote: Any, shipped: Any, workers: int
             ) -> list[dict[str, Any]]:
    """The rows of `configs`, split into one batch per worker."""
    size = max(1, math.ceil(len(configs) / workers))
    groups = [list(configs[k:k + size]) for k in range(0, len(configs), size)]
    results = ray.get([remote.remote([c.as_dict() for c in group], shipped) for group in groups])
    return [metrics_row(m) for group in results for m in group]


def spread(evaluated: Sequence[Mapping[str, Any]], space: Sequence[Axis], share: float = TOP_SHARE
           ) -> dict[str, dict[str, Any]]:
    """Per value: the median and range over the best `share` of the scored evaluations (a choice: its counts)."""
    scored = sorted((e for e in evaluated if e["score"] < DIVERGED_SCORE), key=lambda e: e["score"])
    top = scored[:max(1, math.ceil(share * len(scored)))]
    out: dict[str, dict[str, Any]] = {}
    for a in space:
        values = [e["values"][a.dist.key] for e in top]
        if a.options:
            out[a.dist.key] = {"counts": {str(o): sum(1 for v in values if v == o) for o in a.dist.args}}
        else:
            arr = np.array(values, dtype=float)
            out[a.dist.key] = {"median": float(np.median(arr)), "low": float(arr.min()), "high": float(arr.max())}
    return {"top": len(top), "values": out}


def twelve(proposed: Mapping[str, Any], baseline: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The 12 numbers of Tables II-III (both laws' RMSE), each with the paper's value and whether it is within 25 %
    (never for a run that diverged)."""
    out = []
    for law, row in ((paper_law("proposed"), proposed), (paper_law("baseline"), baseline)):
        for key, paper in PAPER_RMSE[law].items():
            ours = float(row.get(f"rmse_true.{key}", math.nan))
            ok = not row.get("diverged") and math.isfinite(ours) and abs(ours / paper - 1.0) <= REPRODUCED_WITHIN
            out.append({"law": law, "figure": key, "paper": paper, "ours": ours, "ratio": ours / paper,
                        "reproduced": bool(ok)})
    return out


def search(space: Sequence[Axis], objective: Any, *, evaluations: int, population: int, seed: int = 0,
           log: Any = None, sink: Any = None) -> list[dict[str, Any]]:
    """CMA-ES over `space` until at least `evaluations` points are scored; every evaluation in order.

    `objective(points)`: for a generation's list of value mappings, one (score, row) each. A converged run
    (``should_stop``) starts again from the middle of the space with another seed (a restart, numbered in each
    evaluation). `sink`: a text file that gets each evaluation as a JSON line as soon as its generation is
    scored (a stopped calibration keeps what it computed)."""
    evaluated: list[dict[str, Any]] = []
    generation, restart = 0, 0
    opt = optimizer(space, population=population, seed=seed)
    while len(evaluated) < evaluations:
        asked = [_ask(opt) for _ in range(opt.population_size)]
        points = [values_of(space, x) for x, _ in asked]
        told = []
        for (_, x_tell), values, (value, row) in zip(asked, points, objective(points)):
            told.append((x_tell, min(float(value), DIVERGED_SCORE)))
            evaluated.append({"generation": generation, "restart": restart, "values": values, "score": float(value),
                              "row": row})
            if sink is not None:
                sink.write(json.dumps(evaluated[-1]) + "\n")
        if sink is not None:
            sink.flush()
        opt.tell(told)
        if log is not None:
            log(f"generation {generation}: {len(evaluated)} evaluations, best score "
                f"{min(e['score'] for e in evaluated):.4f}")
        generation += 1
        if opt.should_stop():
            restart += 1
            opt = optimizer(space, population=population, seed=seed + 1000 * restart)
    return evaluated


def calibrate(family: Path, out: Path, *, evaluations: int, population: int, seed: int = 0,
              workers: int | None = None, address: str | None = None,
              resources: Mapping[str, float] | None = None, confirm: bool = True, log: Any = print
              ) -> dict[str, Any]:
    """CMA-ES over `family` (a study file) for at least `evaluations` runs of the proposed law; writes `out`/:
    evaluations.jsonl, calibration.json, calibration.md and the best point's files. `resources`: as
    :func:`mm_bringup.study.runner.run_study`'s."""
    spec = load_study(family)
    proposed, baseline = paper_law("proposed"), paper_law("baseline")
    space = axes(spec)
    if out.exists():
        raise ConfigError("--out", str(out), "a folder that does not exist yet (a calibration is not resumed)")
    out.mkdir(parents=True)
    shutil.copyfile(family, out / "family.yaml")
    workers = workers or os.cpu_count() or 1
    ray, started = init_ray(workers, address, (proposed, baseline))
    try:
        remote = ray.remote(**task_options(resources))(run_batch_task)
        shipped = ray.put(job.bundle(out, (proposed, baseline), local=started))

        def objective(points: Sequence[Mapping[str, Any]]) -> list[tuple[float, dict[str, Any]]]:
            rows = evaluate([sample_config(spec, v, proposed, root=out) for v in points], ray=ray, remote=remote,
                            shipped=shipped, workers=workers)
            return [(score(r), {k: r[k] for k in targets()} | {"diverged": r["diverged"]}) for r in rows]

        with (out / "evaluations.jsonl").open("w", encoding="utf-8") as sink:
            evaluated = search(space, objective, evaluations=evaluations, population=population, seed=seed,
                               log=log, sink=sink)
        best = min(evaluated, key=lambda e: e["score"])
        cfg = sample_config(spec, best["values"], proposed, root=out)
        held = {"paper gains": replace(cfg, controller=baseline),
                "well-damped gains (not the paper's)": replace(cfg, controller=baseline, gains=_damped_gains())}
        rows = evaluate([cfg, *held.values()], ray=ray, remote=remote, shipped=shipped, workers=workers)
    finally:
        if started:
            ray.shutdown()
    result: dict[str, Any] = {
        "family": spec.name, "evaluations": len(evaluated), "population": population, "seed": seed,
        "best": best, "spread": spread(evaluated, space),
        "model": {"proposed": rows[0], "held_out": dict(zip(held, rows[1:]))},
        "twelve": twelve(rows[0], rows[1]),
    }
    result["mm_run"] = write_best(cfg, out)["mm_run"]
    if confirm:
        on_bullet = [replace(cfg, plant="pybullet"), replace(cfg, plant="pybullet", controller=baseline)]
        bullet_rows = [metrics_row(run_sample(c, root=out)) for c in on_bullet]
        result["pybullet"] = {"proposed": bullet_rows[0], "held_out": bullet_rows[1],
                              "twelve": twelve(bullet_rows[0], bullet_rows[1])}
    atomic_write(out / "calibration.json", json.dumps(result, indent=1, default=str) + "\n")
    (out / "calibration.md").write_text("\n".join(report_lines(result, space)) + "\n", encoding="utf-8")
    return result


def write_best(cfg: SampleConfig, out: Path) -> dict[str, Any]:
    """The best point as files `mm run` takes (hardware, trajectory) and the command that runs it as the graph."""
    files: dict[str, Any] = {}
    hw = hardware_document(cfg)
    if hw is not None:
        if cfg.robot:
            hw["robot"] = {**(hw.get("robot") or {}), **cfg.robot}
        (out / "best_hardware.yaml").write_text(
            "# The best point of a calibration (mm study calibrate): a hypothesis fitted to the paper's results,\n"
            "# not the paper's data.\n" + yaml.safe_dump(hw, sort_keys=False), encoding="utf-8")
        files["hardware"] = str(out / "best_hardware.yaml")
    traj = trajectory_document(cfg)
    if traj is not None:
        (out / "best_trajectory.yaml").write_text(yaml.safe_dump(traj, sort_keys=False), encoding="utf-8")
        files["trajectory"] = str(out / "best_trajectory.yaml")
    run = replace(cfg, robot={} if "hardware" in files else cfg.robot)
    files["mm_run"] = " ".join(mm_run_command(run, hardware_file=files.get("hardware"), gains_file=None,
                                              trajectory_file=files.get("trajectory")))
    return files


def _digits(v: Any) -> str:
    return f"{v:.2g}" if isinstance(v, float) else str(v)


def report_lines(result: Mapping[str, Any], space: Sequence[Axis]) -> list[str]:
    """calibration.md: the best values with the spread of the best 5 %, the 12 numbers, the held-out prediction."""
    best, sp = result["best"], result["spread"]
    lines = [f"# Calibration of family {result['family']!r}", "",
             f"CMA-ES, {result['evaluations']} evaluations of {paper_law('proposed')} (population "
             f"{result['population']}, seed {result['seed']}); best score {best['score']:.3g} "
             f"(sum of ln(ours / paper)^2 over 9 figures; 0 is the paper).", "",
             f"| value | best | best {sp['top']} evaluations: median [low, high] |", "|---|---|---|"]
    for a in space:
        s = sp["values"][a.dist.key]
        text = (", ".join(f"{k}: {n}" for k, n in s["counts"].items()) if a.options
                else f"{_digits(s['median'])} [{_digits(s['low'])}, {_digits(s['high'])}]")
        lines.append(f"| `{a.dist.key}` | {_digits(best['values'][a.dist.key])} | {text} |")
    engines = [("exact model (batched)", result["twelve"])]
    if "pybullet" in result:
        engines.append(("PyBullet", result["pybullet"]["twelve"]))
    lines += ["", "| law | figure | paper | " + " | ".join(f"{n}: ours (ratio)" for n, _ in engines) + " |",
              "|---|---|---|" + "---|" * len(engines)]
    for i, first in enumerate(engines[0][1]):
        cells = [f"{t[i]['ours']:.3g} ({t[i]['ratio']:.2f}){' ✓' if t[i]['reproduced'] else ''}" for _, t in engines]
        lines.append(f"| {first['law']} | {first['figure']} | {first['paper']:.3g} | " + " | ".join(cells) + " |")
    for name, twelve_ in engines:
        n = sum(t["reproduced"] for t in twelve_)
        lines.append(f"\n{name}: {n} of 12 within {REPRODUCED_WITHIN:.0%} (✓).")
    runs = [("exact model", paper_law("proposed"), result["model"]["proposed"]),
            ("exact model", paper_law("baseline"), result["model"]["held_out"]["paper gains"])]
    if "pybullet" in result:
        runs += [("PyBullet", paper_law("proposed"), result["pybullet"]["proposed"]),
                 ("PyBullet", paper_law("baseline"), result["pybullet"]["held_out"])]
    for engine, law, row in runs:
        if row["diverged"]:
            lines.append(f"\n{engine}, {law}: diverged ({row['reason']}); its figures cover the run up to then.")
    lines += ["", "Held out (computed torque at the best point, exact model):", ""]
    for name, row in result["model"]["held_out"].items():
        cells = ", ".join(f"{k} {row[f'rmse_true.{k}']:.3g}" for k in PAPER_RMSE[paper_law("baseline")])
        lines.append(f"- {name}: {cells}{' (diverged: ' + row['reason'] + ')' if row['diverged'] else ''}")
    lines += ["", f"As the graph: `{result['mm_run']}`"]
    return lines


def selection_lines(results: Sequence[Mapping[str, Any]]) -> list[str]:
    """The model-selection table of several calibrations (their calibration.json): per family its best score, how
    many of the 12 Table II-III numbers it reproduces within 25 % on each plant (the baseline held out, with the
    paper's gains and with the well-damped set), and which."""
    baseline = paper_law("baseline")
    lines = ["| family | values | evaluations | best score | reproduced, exact model (of 12) | reproduced, PyBullet | "
             f"held-out {baseline}, well-damped gains (of 6) | which (exact model) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        damped = r["model"]["held_out"]["well-damped gains (not the paper's)"]
        damped_ok = sum(t["reproduced"] for t in twelve(r["model"]["proposed"], damped)[6:])
        which = ", ".join(f"{t['law']} {t['figure']}" for t in r["twelve"] if t["reproduced"]) or "none"
        bullet = (f"{sum(t['reproduced'] for t in r['pybullet']['twelve'])}" if "pybullet" in r else "not run")
        lines.append(f"| {r['family']} | {len(r['best']['values'])} | {r['evaluations']} | {r['best']['score']:.3g} | "
                     f"{sum(t['reproduced'] for t in r['twelve'])} | {bullet} | {damped_ok} | {which} |")
    return lines
