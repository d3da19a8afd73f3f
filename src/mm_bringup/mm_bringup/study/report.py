"""A study's table (results.parquet, results.csv) and its report (summary.md, figures/), from the rows alone.

Per controller: the 5/50/95 % quantiles of each metric over the samples that did not diverge, the
paper's Table II/III value and its percentile among them (none where the samples are shorter than the
paper's window of the metric, :data:`mm_bringup.analysis.tracking.PAPER_WINDOW_S`); the paired comparison of the
controllers (same samples); the Spearman rank correlation of each metric with each varied value.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from scipy import stats

from mm_bringup.analysis.tracking import METRIC_KEYS, PAPER_RMSE, uncovered, uncovered_note
from mm_sim.bridge_config import BridgeConfig

#: The metrics the report summarizes: Table II/III on truth, on the measured state, and the largest errors.
METRICS = tuple(f"{g}.{k}" for g in ("rmse_true", "rmse_measured", "max_abs_true") for k in METRIC_KEYS)
#: Columns of a row that are neither a varied value nor a metric.
FIXED = ("sample", "controller", "saturations", "watchdog_trips", "radio.sensor_lost", "radio.command_lost",
         "ticks", "diverged", "reason", "engine", "wall_s", "lyapunov.V3_max_increase")


def write_table(rows: Sequence[Mapping[str, Any]], out: Path) -> None:
    """results.parquet and results.csv: one row per sample and controller."""
    table = pa.Table.from_pylist([dict(r) for r in rows])
    pq.write_table(table, out / "results.parquet")
    pacsv.write_csv(table, out / "results.csv")


def read_table(out: Path) -> list[dict[str, Any]]:
    """The rows of results.parquet."""
    return pq.read_table(out / "results.parquet").to_pylist()


def varied_keys(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The varied values' columns (every column that is not fixed or a metric)."""
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in FIXED and k not in METRICS and k not in keys:
                keys.append(k)
    return keys


def _column(rows: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    """The column as floats; a column of strings (a mode, e.g. the drive) as the index of each value in their
    sorted set, so that rank correlations see it as a two- or more-level factor."""
    values = [r.get(key) for r in rows]
    if any(isinstance(v, str) for v in values):
        levels = sorted({str(v) for v in values if v is not None})
        return np.array([levels.index(str(v)) if v is not None else math.nan for v in values], dtype=float)
    return np.array([float(v) if isinstance(v, (int, float)) and v is not None else math.nan for v in values],
                    dtype=float)


def spearman(rows: Sequence[Mapping[str, Any]], metric: str, keys: Sequence[str]) -> dict[str, float]:
    """Spearman's rho of `metric` with each numeric varied value (NaN when either is constant)."""
    y = _column(rows, metric)
    out = {}
    for k in keys:
        x = _column(rows, k)
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
            out[k] = math.nan
            continue
        out[k] = float(stats.spearmanr(x[ok], y[ok]).statistic)
    return out


def sample_duration_s(rows: Sequence[Mapping[str, Any]], spec_document: Mapping[str, Any]) -> float:
    """The shortest run of `rows` [s]: ticks over the control rate (the row's when varied, else the base's)."""
    base_rate = float(spec_document.get("base", {}).get("control_rate", BridgeConfig.control_rate_hz))
    durations = [float(r["ticks"]) / float(r.get("control_rate", base_rate)) for r in rows
                 if isinstance(r.get("ticks"), (int, float))]
    return min(durations, default=math.nan)


def _fmt(v: float) -> str:
    return "—" if not math.isfinite(v) else f"{v:.4g}"


def summary_lines(rows: Sequence[Mapping[str, Any]], spec_document: Mapping[str, Any]) -> list[str]:
    """The text of summary.md."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    keys = varied_keys(rows)
    base = spec_document.get("base", {})
    lines = [f"# Study {spec_document.get('name')}", "",
             f"{spec_document.get('samples')} samples ({spec_document.get('sampler')}, "
             f"seed {spec_document.get('seed')}) × {len(controllers)} controllers; base: "
             + ", ".join(f"{k} {v}" for k, v in base.items() if v not in (None, {}, "")) + ".",
             "Varied: " + (", ".join(f"`{k}` {v}" for k, v in spec_document.get("vary", {}).items()) or "nothing")
             + ".", ""]
    if len(controllers) > 2:
        lines += leaderboard_lines(rows, controllers)
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if not r["diverged"]]
        paper = PAPER_RMSE.get(c, {})
        wall = _column(mine, "wall_s")
        lines += [f"## {c}", "", f"{len(ok)} of {len(mine)} samples ran to the end; "
                  f"{len(mine) - len(ok)} diverged or failed. Wall time per sample: "
                  f"median {_fmt(float(np.nanmedian(wall)))} s.",
                  ""]
        reasons: dict[str, int] = {}
        for r in mine:
            if r["diverged"]:
                head = re.split(r" (?:at|until) t =", str(r["reason"]))[0]
                reasons[head] = reasons.get(head, 0) + 1
        for reason, n in sorted(reasons.items(), key=lambda kv: -kv[1]):
            lines.append(f"- {n} × {reason}")
        if reasons:
            lines.append("")
        duration = sample_duration_s(ok, spec_document)
        missing = uncovered(duration, "the shortest sample") if paper and math.isfinite(duration) else {}
        lines += ["| metric | 5 % | 50 % | 95 % | paper | paper's percentile | strongest varied value (Spearman ρ) |",
                  "|---|---|---|---|---|---|---|"]
        for metric in METRICS:
            x = _column(ok, metric)
            x = x[np.isfinite(x)]
            q = np.quantile(x, [0.05, 0.5, 0.95]) if x.size else [math.nan] * 3
            group, key = metric.split(".", 1)
            p = paper.get(key, math.nan) if group == "rmse_true" else math.nan
            covered = key not in missing
            pct = (float(stats.percentileofscore(x, p, kind="mean")) if x.size and math.isfinite(p) and covered
                   else math.nan)
            shown = "window not covered" if math.isfinite(p) and not covered else (
                "—" if not math.isfinite(pct) else f"{pct:.0f}")
            rho = spearman(ok, metric, keys)
            finite = {k: v for k, v in rho.items() if math.isfinite(v)}
            strongest = max(finite, key=lambda k: abs(finite[k])) if finite else None
            s = f"`{strongest}` ({finite[strongest]:+.2f})" if strongest else "—"
            lines.append(f"| {metric} | {_fmt(q[0])} | {_fmt(q[1])} | {_fmt(q[2])} | {_fmt(p)} | {shown} | {s} |")
        lines.append("")
        if missing:
            lines += [uncovered_note({f"rmse_true.{k}": why for k, why in missing.items()}), ""]
        if keys:
            lines += ["Spearman ρ of each Table II/III metric (truth) with each varied value:", "",
                      "| metric | " + " | ".join(f"`{k}`" for k in keys) + " |",
                      "|---|" + "---|" * len(keys)]
            for metric in METRICS[:len(METRIC_KEYS)]:
                rho = spearman(ok, metric, keys)
                lines.append(f"| {metric} | " + " | ".join(f"{rho[k]:+.2f}" if math.isfinite(rho[k]) else "—"
                                                           for k in keys) + " |")
            lines.append("")
    for first, other in pairs_of(controllers):
        pairs = paired(rows, first, other)
        lines += [f"## Paired comparison: {first} and {other}", "",
                  f"On the {pairs['n']} samples where both controllers ran to the end: in how many {first}'s "
                  f"error is smaller than {other}'s, and the median of the difference ({first} − {other}).", "",
                  f"| metric | {first} better | median difference |", "|---|---|---|"]
        for metric in METRICS:
            d = pairs["diff"][metric]
            better = int(np.sum(d < 0))
            lines.append(f"| {metric} | {better} of {d.size} | {_fmt(float(np.median(d)) if d.size else math.nan)} |")
        lines.append("")
    return lines


def leaderboard_lines(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str]) -> list[str]:
    """Every controller's Table II-III RMSE (truth: median, 5-95 %) and its paired wins against each law the
    paper reports (:func:`mm_bringup.analysis.tracking.paper_law`) that the study ran."""
    table = [f"rmse_true.{k}" for k in METRIC_KEYS]
    rivals = [c for c in controllers if c in PAPER_RMSE]
    lines = ["## Leaderboard", "",
             "Median (5–95 %) of each Table II–III RMSE (truth) over the samples each controller ran to the end; "
             "wins: of the six metrics on every sample both controllers ran to the end, how many are smaller than "
             "the paper's law's.", "",
             "| controller | ran | " + " | ".join(k for k in METRIC_KEYS) + " | "
             + " | ".join(f"wins vs {r}" for r in rivals) + " |",
             "|---|---|" + "---|" * (len(METRIC_KEYS) + len(rivals))]
    for rival in rivals:
        lines.append(f"| **{rival}, paper (Tables II–III)** | | "
                     + " | ".join(_fmt(PAPER_RMSE[rival].get(k, math.nan)) for k in METRIC_KEYS) + " |"
                     + " |" * len(rivals))
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if not r["diverged"]]
        cells = []
        for metric in table:
            x = _column(ok, metric)
            x = x[np.isfinite(x)]
            q = np.quantile(x, [0.05, 0.5, 0.95]) if x.size else [math.nan] * 3
            cells.append(f"{_fmt(q[1])} ({_fmt(q[0])}–{_fmt(q[2])})")
        wins = []
        for rival in rivals:
            if rival == c:
                wins.append("—")
                continue
            pairs = paired(rows, c, rival)
            better = sum(int(np.sum(pairs["diff"][m] < 0)) for m in table)
            wins.append(f"{better} of {len(table) * pairs['n']}")
        lines.append(f"| {c} | {len(ok)} of {len(mine)} | " + " | ".join(cells) + " | " + " | ".join(wins) + " |")
    return [*lines, ""]


def pairs_of(controllers: Sequence[str]) -> list[tuple[str, str]]:
    """The study's first controller with each other one, in the study's order: the comparisons it reports."""
    return [(controllers[0], c) for c in controllers[1:]]


def paired(rows: Sequence[Mapping[str, Any]], first: str, other: str) -> dict[str, Any]:
    """Per metric, `first` − `other` (controller names) on the samples where both ran to the end."""
    by = {(r["sample"], r["controller"]): r for r in rows}
    samples = sorted({r["sample"] for r in rows})
    both = [s for s in samples if all((s, c) in by and not by[(s, c)]["diverged"] for c in (first, other))]
    diff = {m: np.array([float(by[(s, first)][m]) - float(by[(s, other)][m]) for s in both]) for m in METRICS}
    return {"n": len(both), "diff": diff}


def write_figures(rows: Sequence[Mapping[str, Any]], out: Path,
                  spec_document: Mapping[str, Any] | None = None) -> list[Path]:
    """figures/: each metric's distribution with the paper's value, each metric against its strongest varied
    value, and the paired differences; `spec_document` gives the base control rate (the samples' duration)."""
    import matplotlib  # noqa: PLC0415 - figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    written = []
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    keys = varied_keys(rows)
    table = [f"rmse_true.{k}" for k in METRIC_KEYS]
    shortest = sample_duration_s([r for r in rows if not r["diverged"]], spec_document or {})
    missing = uncovered(shortest) if math.isfinite(shortest) else {}
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, metric in zip(axes.flat, table):
        for i, c in enumerate(controllers):  # a controller's bars and its paper line in one colour
            x = _column([r for r in rows if r["controller"] == c and not r["diverged"]], metric)
            x = x[np.isfinite(x)]
            if x.size:
                ax.hist(x, bins=min(30, max(5, x.size // 4)), alpha=0.5, label=c, color=f"C{i}")
            p = PAPER_RMSE.get(c, {}).get(metric.split(".", 1)[1])
            if p is not None:
                ax.axvline(p, linestyle="--", color=f"C{i}", label=f"paper ({c})")
        ax.set_title(metric + (" (paper's window not covered)" if metric.split(".", 1)[1] in missing else ""),
                     fontsize=9)
    legend: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    handles, labels = list(legend.values()), list(legend)
    # beside the panels, where it hides no bar
    fig.legend(handles, labels, fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    fig.suptitle("Table II/III RMSE over the study (truth); dashed: the paper's value")
    written.append(_save(fig, fig_dir / "distributions.png"))
    if keys:
        fig, axes = plt.subplots(len(controllers), 6, figsize=(16, 3.2 * len(controllers)), squeeze=False)
        for row_axes, c in zip(axes, controllers):
            mine = [r for r in rows if r["controller"] == c and not r["diverged"]]
            for ax, metric in zip(row_axes, table):
                rho = {k: v for k, v in spearman(mine, metric, keys).items() if math.isfinite(v)}
                if not rho:
                    continue
                k = max(rho, key=lambda name: abs(rho[name]))
                ax.scatter(_column(mine, k), _column(mine, metric), s=8)
                ax.set_xlabel(f"{k} (ρ {rho[k]:+.2f})", fontsize=8)
                ax.set_title(f"{c}: {metric}", fontsize=8)
        written.append(_save(fig, fig_dir / "sensitivity.png"))
    for first, other in pairs_of(controllers):
        pairs = paired(rows, first, other)
        fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
        for ax, metric in zip(axes.flat, table):
            d = pairs["diff"][metric]
            if d.size:
                ax.hist(d, bins=min(30, max(5, d.size // 4)))
            ax.axvline(0.0, color="k", linewidth=0.8)
            ax.set_title(f"{metric}: {first} − {other}", fontsize=8)
        name = "paired.png" if len(controllers) == 2 else f"paired_{other}.png"
        written.append(_save(fig, fig_dir / name))
    return written


def _save(fig: Any, path: Path) -> Path:
    """Lay out, write and close a figure."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches="tight")  # with a legend beside the panels
    plt.close(fig)
    return path


def write_report(rows: Sequence[Mapping[str, Any]], out: Path, *, spec_document: Mapping[str, Any]) -> None:
    """summary.md and figures/ from the rows."""
    figures = write_figures(rows, out, spec_document) if rows else []
    lines = summary_lines(rows, spec_document) if rows else ["# No finished samples"]
    lines += [f"![{f.stem}](figures/{f.name})" for f in figures]
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


#: A paired difference within this share of the first study's value counts as agreeing (`mm study compare`).
AGREE_SHARE = 0.05


def _key(row: Mapping[str, Any]) -> tuple[int, str]:
    return int(row["sample"]), str(row["controller"])


def compare_studies(first: Sequence[Mapping[str, Any]], other: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Two studies of the same samples (the same draws of the same varied values; e.g. one file run on two
    plants), paired sample by sample: per controller and metric of :data:`METRICS`, the medians of both, the
    median and largest |other - first| / |first|, and how many pairs agree within :data:`AGREE_SHARE`, over the
    pairs where neither run diverged. ConfigError naming the first sample whose varied values differ, or when the
    two hold different samples."""
    from mm_description.errors import ConfigError  # noqa: PLC0415

    a, b = {_key(r): r for r in first}, {_key(r): r for r in other}
    if a.keys() != b.keys():
        only = sorted(a.keys() ^ b.keys())[:3]
        raise ConfigError("studies", f"(sample, controller) {only} in one of them only",
                          "two studies of the same samples and controllers")
    theirs = set(varied_keys(other))
    keys = [k for k in varied_keys(first) if k in theirs]
    for key in sorted(a):
        for k in keys:
            x, y = a[key].get(k), b[key].get(k)
            if x != y and not (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)):
                raise ConfigError("studies", f"sample {key[0]}: {k} = {x!r} in the first, {y!r} in the other",
                                  "two studies of the same samples (the same file, seed, sampler and samples)")
    out: dict[str, Any] = {}
    for controller in dict.fromkeys(str(r["controller"]) for r in first):  # the first study's order
        pairs = [(a[k], b[k]) for k in sorted(a) if k[1] == controller]
        held = [(x, y) for x, y in pairs if not x.get("diverged") and not y.get("diverged")]
        metrics: dict[str, dict[str, float]] = {}
        for m in METRICS:
            xs = np.array([float(x[m]) for x, _ in held], dtype=float)
            ys = np.array([float(y[m]) for _, y in held], dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.abs(ys - xs) / np.abs(xs)
            ok = np.isfinite(rel)
            metrics[m] = {"first": float(np.median(xs)) if xs.size else math.nan,
                          "other": float(np.median(ys)) if ys.size else math.nan,
                          "rel_median": float(np.median(rel[ok])) if ok.any() else math.nan,
                          "rel_max": float(rel[ok].max()) if ok.any() else math.nan,
                          "agree": int((rel[ok] <= AGREE_SHARE).sum()), "pairs": int(ok.sum())}
        out[controller] = {"pairs": len(pairs), "held": len(held), "metrics": metrics}
    return out


def _pct(v: float) -> str:
    return "—" if not math.isfinite(v) else f"{v:.1%}"


def compare_lines(comparison: Mapping[str, Any], names: tuple[str, str]) -> list[str]:
    """`mm study compare`'s text: per controller, one line per metric (at most 100 characters wide)."""
    lines = [f"1 = {names[0]}, 2 = {names[1]}; per metric: the median of each over the samples held in both, "
             f"the paired |2 - 1| / |1|", ""]
    for controller, c in comparison.items():
        lines += [f"{controller}: {c['held']} of {c['pairs']} paired samples held in both",
                  f"  {'metric':<22s}{'median 1':>11s}{'median 2':>11s}{'rel. median':>13s}{'rel. max':>10s}"
                  f"{'within ' + format(AGREE_SHARE, '.0%'):>15s}"]
        for m, v in c["metrics"].items():
            lines.append(f"  {m:<22s}{_fmt(v['first']):>11s}{_fmt(v['other']):>11s}{_pct(v['rel_median']):>13s}"
                         f"{_pct(v['rel_max']):>10s}{v['agree']:>8d} of {v['pairs']}")
        lines.append("")
    return lines[:-1]
