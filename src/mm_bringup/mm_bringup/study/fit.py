"""Fit a study's uncertain values to the paper's decentralized experiment, and predict computed torque from it.

The search space is the study's `vary` (its uniform ranges and its choices: the hardware's plausible
values, :mod:`mm_sim.config`'s ``ranges``). The objective is the sum of squared log ratios of the
decentralized run's figures to the paper's: Table II-III (six RMSE) and the text's largest platform
errors (x 2.5 cm, y 0.35 cm, phi 0.13 rad); a log ratio weighs "twice too big" and "half" alike, and
each figure counts once whatever its unit. A sample that diverges scores :data:`DIVERGED_SCORE`.

The optimizer is optuna's TPE sampler (seeded, multivariate), asked for a batch of trials at a time,
each batch run on Ray as study samples: it takes the study's own rows as its first observations, so
the fit starts where the study's space-filling design left off, and it handles the discrete choices
(the drive, the radio latency) beside the continuous ranges. CMA-ES cannot take categorical values, and
a scipy method needs gradients or many more sequential evaluations than 2 cores allow.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from mm_bringup.analysis.tracking import PAPER_RMSE, paper_law
from mm_bringup.study import job
from mm_bringup.study.engine import hardware_document, located, run_sample
from mm_bringup.study.runner import (atomic_write, init_ray, run_task, collect_rows, load_prepared, sample_config,
                                     task_options)
from mm_bringup.study.spec import StudySpec
from mm_description.errors import ConfigError

#: The text's largest platform errors of the decentralized experiment (Section 5) [m, m, rad].
PAPER_MAX = {"x_m": 0.025, "y_m": 0.0035, "phi_rad": 0.13}
#: Objective of a sample that diverged or failed.
DIVERGED_SCORE = 1.0e3


def targets() -> dict[str, float]:
    """Every figure the objective compares, by its row column, with the paper's value."""
    out = {f"rmse_true.{k}": v for k, v in PAPER_RMSE[paper_law("proposed")].items()}
    out.update({f"max_abs_true.{k}": v for k, v in PAPER_MAX.items()})
    return out


def score(row: Mapping[str, Any]) -> float:
    """Sum over :func:`targets` of ln(value / paper)^2; DIVERGED_SCORE for a diverged or non-positive figure."""
    if row.get("diverged"):
        return DIVERGED_SCORE
    total = 0.0
    for key, paper in targets().items():
        value = row.get(key)
        if value is None or not (isinstance(value, (int, float)) and value > 0.0 and math.isfinite(value)):
            return DIVERGED_SCORE
        total += math.log(float(value) / paper) ** 2
    return total


def _space(spec: StudySpec) -> dict[str, Any]:
    import optuna  # noqa: PLC0415

    space: dict[str, Any] = {}
    for d in spec.vary:
        if d.kind == "uniform":
            space[d.key] = optuna.distributions.FloatDistribution(float(d.args[0]), float(d.args[1]))
        elif d.kind == "choice":
            space[d.key] = optuna.distributions.CategoricalDistribution(list(d.args))
        else:
            raise ConfigError(f"vary.{d.key}", d.kind, "uniform or choice for a fit (a range to search)",
                              source=spec.source)
    return space


def metrics_row(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """A sample's table row (:func:`mm_bringup.study.engine.flatten`) with its divergence and reason."""
    from mm_bringup.study.engine import flatten  # noqa: PLC0415

    return {**flatten(metrics), "diverged": bool(metrics.get("diverged")), "reason": metrics.get("reason", "")}


def fit(folder: Path, *, trials: int, batch: int, seed: int = 0, workers: int | None = None,
        address: str | None = None, resources: Mapping[str, float] | None = None) -> dict[str, Any]:
    """Run `trials` more samples of the paper's proposed law chosen by TPE, then its baseline (held out) at the
    best; write fit/. `resources`: as :func:`mm_bringup.study.runner.run_study`'s."""
    import optuna  # noqa: PLC0415

    spec, samples = load_prepared(folder)
    proposed, baseline = paper_law("proposed"), paper_law("baseline")
    if proposed not in spec.controllers:
        raise ConfigError("controllers", list(spec.controllers), f"a study with {proposed}, the paper's proposed law")
    space = _space(spec)
    out = folder / "fit"
    (out / "trials").mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(
        seed=seed, multivariate=True, n_startup_trials=0))
    evaluated: list[dict[str, Any]] = []
    for r in collect_rows(folder, samples):
        if r["controller"] != proposed:
            continue
        values = {k: r[k] for k in space}
        evaluated.append({"origin": f"study sample {r['sample']}", "values": values, "row": r, "score": score(r)})
    for path in sorted((out / "trials").glob("*.json")):  # a fit stopped before: its trials count
        evaluated.append(json.loads(path.read_text(encoding="utf-8")))
    for e in evaluated:
        study.add_trial(optuna.trial.create_trial(params=e["values"], distributions=space, value=e["score"]))
    done = len(list((out / "trials").glob("*.json")))
    ray, started = init_ray(workers, address, (proposed,))
    try:
        remote = ray.remote(**task_options(resources))(run_task)
        shipped = ray.put(job.bundle(folder, (proposed,), local=started))
        while done < trials:
            asked = [study.ask(space) for _ in range(min(batch, trials - done))]
            configs = [sample_config(spec, t.params, proposed, root=folder) for t in asked]
            results = ray.get([remote.remote(c.as_dict(), shipped) for c in configs])
            for t, metrics in zip(asked, results):
                row = metrics_row(metrics)
                value = score(row)
                study.tell(t, value)
                entry = {"origin": f"fit trial {done}", "values": t.params, "row": row, "score": value}
                atomic_write(out / "trials" / f"{done:04d}.json", json.dumps(entry, indent=1) + "\n")
                evaluated.append(entry)
                done += 1
    finally:
        if started:
            ray.shutdown()
    best = min(evaluated, key=lambda e: e["score"])
    held_out = run_sample(sample_config(spec, best["values"], baseline, root=folder), root=folder)
    result = {"best": best, "held_out": {"controller": baseline, "row": metrics_row(held_out)},
              "evaluated": len(evaluated), "space": {k: _describe(v) for k, v in space.items()},
              "spec": spec.as_document()}
    atomic_write(out / "fit.json", json.dumps(result, indent=1, default=str) + "\n")
    write_fitted_preset(spec, best["values"], out / "paper_fitted.yaml", root=folder)
    (out / "fit.md").write_text("\n".join(report_lines(result, evaluated)) + "\n", encoding="utf-8")
    return result


def _describe(d: Any) -> Any:
    return list(d.choices) if hasattr(d, "choices") else [d.low, d.high]


def write_fitted_preset(spec: StudySpec, values: Mapping[str, Any], path: Path, *, root: Path | None = None) -> None:
    """The fitted hardware as a hardware file: {extends: the base preset, robot: ..., sections: ...}; `root`: the
    study folder (of the base's relative file names)."""
    cfg = located(sample_config(spec, values, paper_law("proposed"), root=root), root)
    doc = hardware_document(cfg) or {"extends": cfg.hardware}
    if cfg.robot:
        doc["robot"] = dict(cfg.robot)
    header = ("# The paper's hardware fitted to its decentralized experiment (mm study fit): every value inside\n"
              "# its plausible range (paper preset, ranges:). Not the paper's data: a fit to its results.\n")
    path.write_text(header + yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def report_lines(result: Mapping[str, Any], evaluated: Sequence[Mapping[str, Any]]) -> list[str]:
    """fit.md: the best values in their ranges, the fitted figures against the paper's, the held-out prediction."""
    best, held_out = result["best"], result["held_out"]
    proposed, baseline, ct = paper_law("proposed"), held_out["controller"], held_out["row"]
    lines = [f"# Fit of the uncertain hardware to the paper's experiment with {proposed}", "",
             f"{result['evaluated']} {proposed} samples scored (the study's rows, then TPE trials); objective: "
             "sum of ln(ours / paper)^2 over Table II-III and the largest platform errors. Best: "
             f"{best['origin']}, score {best['score']:.3f}.", "",
             "| value | fitted | range | position in the range |", "|---|---|---|---|"]
    for key, rng in result["space"].items():
        v = best["values"][key]  # a float for a range, the chosen value for a choice
        pos = f"{100.0 * (v - rng[0]) / (rng[1] - rng[0]):.0f} %" if isinstance(v, float) else "a choice"
        lines.append(f"| `{key}` | {_fmt(v)} | {rng} | {pos} |")
    lines += ["", f"| figure | paper | {proposed}, fitted | ratio | best of all samples |", "|---|---|---|---|---|"]
    for key, paper in targets().items():
        ours = best["row"][key]
        reach = min((e["row"][key] for e in evaluated if not e["row"].get("diverged")),
                    key=lambda v: abs(math.log(v / paper)) if v and v > 0 else math.inf)
        lines.append(f"| {key} | {paper:.4g} | {ours:.4g} | {ours / paper:.2f} | {reach:.4g} |")
    lines += ["", f"Held out: {baseline} on the fitted hardware, against the paper's Table II-III:", "",
              f"| figure | paper | {baseline}, predicted | ratio |", "|---|---|---|---|"]
    for key, paper in PAPER_RMSE[baseline].items():
        ours = ct[f"rmse_true.{key}"]
        lines.append(f"| rmse_true.{key} | {paper:.4g} | {ours:.4g} | {ours / paper:.2f} |")
    return lines


def main_fit(folder: Path, *, trials: int, batch: int, seed: int, workers: int | None, address: str | None,
             resources: Mapping[str, float] | None = None) -> int:
    result = fit(folder, trials=trials, batch=batch, seed=seed, workers=workers, address=address, resources=resources)
    print((folder / "fit" / "fit.md").read_text(encoding="utf-8"))
    print(f"best score {result['best']['score']:.3f}; wrote {folder / 'fit'}/ (fit.md, fit.json, paper_fitted.yaml)")
    return 0
