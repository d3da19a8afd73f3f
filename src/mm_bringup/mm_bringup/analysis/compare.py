"""`mm compare`: Tables II-III of several runs side by side, the paper's values as reference columns.

Each argument is a run directory (with ``metrics.json`` and ``bag/``), a bag directory, or a
``metrics.json`` file. Each run's column is named by its controller and its place on the command line
(``decentralized-1``), or by ``--label NAME=RUN``; a legend under the table gives each run's folder and the
settings in which the runs differ. Text (default), Markdown or CSV; ``--figure`` draws the table,
``--out`` overlays the runs' tracking errors.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import sys
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mm_bringup.analysis import tracking
from mm_description.errors import ConfigError


#: The run.json keys that tell runs apart, in the legend's order.
SETTINGS = ("controller", "without", "hardware", "plant", "trajectory", "gains", "seed", "control_rate_hz",
            "duration_s", "realtime", "robot", "model")
#: Settings whose value may be a file: the legend shows its name only.
FILE_SETTINGS = ("hardware", "trajectory", "gains")
#: What a `--label` NAME may be: a short word a table column and a CSV header can hold.
LABEL_NAME = re.compile(r"[A-Za-z0-9_.:+-]{1,24}")
#: What `--label` accepts, for its error messages.
LABEL_ALLOWED = ("NAME=RUN: NAME of 1-24 letters, digits or _.:+- (no spaces), RUN one of the runs given "
                 "as written ({runs}) or its place 1..{n}")
#: Widest line of the text output [characters]: the legend and the notes wrap at it.
WIDTH = 120


@dataclass(frozen=True)
class Run:
    """One compared run: its column name, the argument naming it, what it is, its metrics and its bag."""

    name: str
    arg: str
    folder: Path
    info: dict[str, Any]
    metrics: dict[str, Any]
    bag: Path | None


def _resolve(arg: str) -> tuple[Path, dict[str, Any], dict[str, Any], Path | None]:
    """(folder, what the run is, metrics, bag directory or None) for one argument; what the run is comes from
    its run.json (written by `mm run`) over its metrics.json."""
    path = Path(arg)
    if path.is_file() and path.name.endswith(".json"):
        metrics, bag = json.loads(path.read_text(encoding="utf-8")), path.parent / "bag"
    elif (path / "metrics.json").is_file():
        metrics, bag = json.loads((path / "metrics.json").read_text(encoding="utf-8")), path / "bag"
    elif (path / "metadata.yaml").is_file():
        run = tracking.load_run(path)
        metrics, bag = tracking.compute_metrics(run), path
    else:
        raise ConfigError("RUN_OR_BAG", arg, "a run directory, a bag directory or a metrics.json file")
    folder = path if path.is_dir() else path.parent
    info = {k: metrics[k] for k in SETTINGS if k in metrics}
    for candidate in (folder / "run.json", folder.parent / "run.json"):
        if candidate.is_file():
            info.update(json.loads(candidate.read_text(encoding="utf-8")))
            break
    return folder, info, metrics, bag if (bag / "metadata.yaml").is_file() else None


def parse_labels(items: Sequence[str], args: Sequence[str]) -> dict[int, str]:
    """The `--label NAME=RUN` items as {run index: NAME}; RUN is an argument as written or its place 1..n."""
    allowed = LABEL_ALLOWED.format(runs=", ".join(args), n=len(args))
    out: dict[int, str] = {}
    for item in items:
        name, sep, run = item.partition("=")
        if not sep or not LABEL_NAME.fullmatch(name):
            raise ConfigError("--label", item, allowed)
        same = [i for i, a in enumerate(args) if run and Path(a) == Path(run)]
        if same:
            index = same[0]
        elif run.isdigit() and 1 <= int(run) <= len(args):
            index = int(run) - 1
        else:
            raise ConfigError("--label", item, allowed)
        if index in out or name in out.values():
            raise ConfigError("--label", item, allowed + "; each run and each NAME at most once")
        out[index] = name
    return out


def column_names(infos: Sequence[Mapping[str, Any]], labels: Mapping[int, str] | None = None) -> list[str]:
    """A short column name per run: its `labels` entry, else its controller and its place (1-based)."""
    labels = labels or {}
    automatic = [f"{info.get('controller', 'run')}-{i + 1}" for i, info in enumerate(infos)]
    for i, name in labels.items():
        if name in automatic[:i] + automatic[i + 1:]:
            raise ConfigError("--label", name, "a NAME other than the other runs' column names "
                              + ", ".join(a for j, a in enumerate(automatic) if j != i))
    return [labels.get(i, a) for i, a in enumerate(automatic)]


def _flat(value: Any, key: str) -> dict[str, Any]:
    """`value` as {dotted key: leaf value} (robot and model are mappings of fields)."""
    if isinstance(value, Mapping):
        return {k: v for name in sorted(value) for k, v in _flat(value[name], f"{key}.{name}").items()}
    return {key: value}


#: A setting a run does not record.
_UNRECORDED = object()


def _shown(key: str, value: Any, others: Sequence[Any]) -> str:
    """`value` for the legend: a float in %g, a list comma-separated (``-`` if empty), a file by its name (its
    path if another run's file has that name), None (the default, e.g. of gains) as ``default``."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return ",".join(str(v) for v in value) or "-"
    if key.split(".")[0] in FILE_SETTINGS and isinstance(value, str) and "/" in value:
        name = Path(value).name
        if not any(isinstance(o, str) and o != value and Path(o).name == name for o in others):
            return name
    return "?" if value is _UNRECORDED else "default" if value is None else str(value)


def differences(infos: Sequence[Mapping[str, Any]]) -> list[dict[str, str]]:
    """Per run, {setting: value shown} of the settings (:data:`SETTINGS`, robot and model by field) in which the
    runs differ; a setting a run does not record is ``?``."""
    flat = [{k: v for key in SETTINGS if key in info for k, v in _flat(info[key], key).items()} for info in infos]
    keys = list(dict.fromkeys(k for f in flat for k in f))
    differing = [k for k in keys if any(f.get(k) != flat[0].get(k) for f in flat)]
    return [{k: _shown(k, f.get(k, _UNRECORDED), [o.get(k) for o in flat]) for k in differing} for f in flat]


def load_runs(args: Sequence[str], labels: Sequence[str] = ()) -> list[Run]:
    """The runs named by `args`, with their column names (`labels`: the `--label` items)."""
    chosen = parse_labels(labels, args)  # before the runs are read: a bag's metrics take a while
    resolved = [_resolve(a) for a in args]
    names = column_names([info for _, info, _, _ in resolved], chosen)
    return [Run(name=n, arg=a, folder=folder, info=info, metrics=m, bag=bag)
            for n, a, (folder, info, m, bag) in zip(names, args, resolved)]


def _paper_columns(runs: Sequence[Run]) -> dict[str, dict[str, float]]:
    """The paper's columns: those of the compared runs' controllers, or all when none is the paper's."""
    mine = [c for c in dict.fromkeys(str(r.info.get("controller")) for r in runs) if c in tracking.PAPER_RMSE]
    return {f"paper:{c}": tracking.PAPER_RMSE[c] for c in (mine or tracking.PAPER_RMSE)}


def _uncovered(run: Run) -> dict[str, str]:
    """The run's metrics whose paper window it does not reach (:func:`mm_bringup.analysis.tracking.uncovered`)."""
    duration = run.metrics.get("duration_s")
    return tracking.uncovered(float(duration)) if isinstance(duration, (int, float)) else {}


def _cells(runs: Sequence[Run]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the table as text: a run's value is marked ``*`` where the paper's window of the
    metric is beyond the run's end."""
    paper = _paper_columns(runs)
    header = ["RMSE", *(r.name for r in runs), *paper]
    rows = []
    for key in tracking.METRIC_KEYS:
        row = [key]
        for r in runs:
            v = float(r.metrics.get("rmse_true", {}).get(key, math.nan))
            row.append(f"{v:.4f}" + ("*" if key in _uncovered(r) else ""))
        rows.append(row + [f"{values[key]:.4f}" for values in paper.values()])
    return header, rows


def _legend(runs: Sequence[Run]) -> list[tuple[str, str, str]]:
    """(column, folder, differing settings) per run."""
    diffs = differences([r.info for r in runs])
    return [(r.name, str(r.folder), " ".join(f"{k}={v}" for k, v in d.items()) or "(same settings)")
            for r, d in zip(runs, diffs)]


def _footnotes(runs: Sequence[Run]) -> list[str]:
    """The lines under the table: what the values are, and why a value is marked."""
    lines = [("Truth values: platform errors over the whole run (Table II), joint errors over each run's "
              "second half (Table III).")]
    marked = list(dict.fromkeys(k for r in runs for k in _uncovered(r)))
    if marked:
        start, end = tracking.PAPER_WINDOW_S[marked[0]]
        lines.append(f"* {', '.join(marked)}: the run ends before the paper's window ({start:g}–{end:g} s), so "
                     "the value is not comparable with the paper's.")
    return lines


def format_text(runs: Sequence[Run]) -> str:
    """The table, the legend and the footnotes as aligned text."""
    header, rows = _cells(runs)
    widths = [max(len(line[i]) for line in (header, *rows)) for i in range(len(header))]
    out = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(line, widths)))
           for line in (header, *rows)]
    legend = _legend(runs)
    nw, fw = max(len(n) for n, _, _ in legend), max(len(f) for _, f, _ in legend)
    out += ["", "Runs (folder, settings that differ):"]
    for n, f, s in legend:
        lead = f"  {n.ljust(nw)}  {f.ljust(fw)}  "
        if len(lead) > WIDTH // 2:  # a long folder: the settings go under it
            out.append(lead.rstrip())
            lead = " " * (nw + 4)
        out += textwrap.wrap(s, WIDTH, initial_indent=lead, subsequent_indent=" " * len(lead),
                             break_on_hyphens=False) or [lead.rstrip()]
    notes = [line for note in _footnotes(runs) for line in textwrap.wrap(note, WIDTH, subsequent_indent="  ")]
    return "\n".join(out + [""] + notes)


def format_markdown(runs: Sequence[Run]) -> str:
    """The table and the legend as two Markdown tables, the footnotes under them."""
    header, rows = _cells(runs)

    def table(head: Sequence[str], body: Sequence[Sequence[str]], align: str) -> list[str]:
        return ["| " + " | ".join(head) + " |", "|" + "|".join(align for _ in head) + "|",
                *("| " + " | ".join(c.replace("|", "\\|").replace("*", "\\*") for c in line) + " |"
                  for line in body)]

    lines = table(header, rows, "---:")
    lines[1] = "|---|" + "|".join("---:" for _ in header[1:]) + "|"
    lines += ["", *table(["run", "folder", "settings that differ"],
                         [(n, f"`{f}`", s) for n, f, s in _legend(runs)], "---")]
    return "\n".join(lines + [""] + [line.replace("*", "\\*", 1) for line in _footnotes(runs)])


def format_csv(runs: Sequence[Run]) -> str:
    """One record per run and per paper column: name, folder, the recorded duration [s], the six RMSE (truth),
    then the settings in which the runs differ (empty for the paper's columns)."""
    diffs = differences([r.info for r in runs])
    keys = list(dict.fromkeys(k for d in diffs for k in d))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["name", "folder", "recorded_s", *tracking.METRIC_KEYS, *keys])
    for r, d in zip(runs, diffs):
        writer.writerow([r.name, str(r.folder), r.metrics.get("duration_s", ""),
                         *(r.metrics.get("rmse_true", {}).get(k, "") for k in tracking.METRIC_KEYS),
                         *(d.get(k, "") for k in keys)])
    for name, values in _paper_columns(runs).items():
        writer.writerow([name, "", tracking.PAPER_DURATION_S, *(values[k] for k in tracking.METRIC_KEYS),
                         *("" for _ in keys)])
    return buf.getvalue().rstrip("\n")


def write_figure(runs: Sequence[Run], path: Path) -> Path:
    """One panel per metric: each run's RMSE (truth) as a bar beside the paper's values (hatched, grey); a log
    scale where the values span more than a factor 50. A run marked ``*`` ends before the paper's window."""
    import matplotlib  # noqa: PLC0415 - matplotlib only when asked

    matplotlib.use("Agg")
    from matplotlib.figure import Figure  # noqa: PLC0415

    paper = _paper_columns(runs)
    names = [r.name for r in runs] + list(paper)
    fig = Figure(figsize=(3.2 * 3, 2.6 * 2 + 0.4), dpi=100)
    axes = fig.subplots(2, 3)
    for ax, key in zip(axes.flat, tracking.METRIC_KEYS):
        values = [float(r.metrics.get("rmse_true", {}).get(key, math.nan)) for r in runs]
        values += [v[key] for v in paper.values()]
        colors = [f"C{i % 10}" for i in range(len(runs))] + ["0.75"] * len(paper)
        bars = ax.bar(range(len(names)), values, color=colors, edgecolor="0.3", linewidth=0.6)
        for bar in bars[len(runs):]:
            bar.set_hatch("//")
        finite = [v for v in values if math.isfinite(v) and v > 0]
        if finite and max(finite) / min(finite) > 50.0:
            ax.set_yscale("log")
        ax.set_xticks(range(len(names)),
                      [n + ("*" if i < len(runs) and key in _uncovered(runs[i]) else "") for i, n in enumerate(names)],
                      rotation=35, ha="right", fontsize=7)
        ax.tick_params(axis="y", labelsize=7)
        ax.set_ylabel(f"RMSE ({key.rsplit('_', 1)[1]})", fontsize=7)
        ax.set_title(f"{key} (Table {'III' if key.startswith('q') else 'II'})", fontsize=9)
    fig.suptitle("RMSE (truth) of each run beside the paper's (hatched)"
                 + ("; *: the run ends before the paper's window" if any(_uncovered(r) for r in runs) else ""),
                 fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


#: The outputs of `mm compare`, by the option choosing them.
FORMATS = {"text": format_text, "markdown": format_markdown, "csv": format_csv}


def compare_main(args: Sequence[str], *, out: Path | None = None, labels: Sequence[str] = (),
                 fmt: str = "text", figure: Path | None = None) -> int:
    """Print the comparison of the runs `args` in `fmt` (:data:`FORMATS`); write `figure` and the overlays in
    `out` when given. Reports go to stderr when the output is CSV or Markdown, so that stdout stays a file."""
    runs = load_runs(args, labels)
    print(FORMATS[fmt](runs))
    report = sys.stdout if fmt == "text" else sys.stderr
    if figure is not None:
        print(f"wrote {write_figure(runs, figure)}", file=report)
    if out is not None:
        for p in write_overlays([(r.name, r.bag) for r in runs if r.bag is not None], out):
            print(f"wrote {p}", file=report)
    return 0


def write_overlays(runs: Sequence[tuple[str, Path]], out: Path) -> list[Path]:
    """Tracking errors of every run on shared axes: platform (x, y, phi) and joints (q1..q3)."""
    import matplotlib  # noqa: PLC0415 - matplotlib only when a figure is asked for

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    out.mkdir(parents=True, exist_ok=True)
    loaded = [(label, tracking.load_run(bag)) for label, bag in runs]
    written = []
    for name, cols, units in (("platform", (0, 1, 2), ("x (m)", "y (m)", "phi (rad)")),
                              ("joints", (3, 4, 5), ("q1 (deg)", "q2 (deg)", "q3 (deg)"))):
        fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
        for label, run in loaded:
            e = tracking.tracking_errors(run, true=True)
            scale = 180.0 / np.pi if name == "joints" else 1.0
            for ax, c in zip(axes, cols):
                ax.plot(run.t, e[:, c] * scale, label=label)
        for ax, unit in zip(axes, units):
            ax.set(ylabel=f"error {unit}")
        axes[0].legend(fontsize=7)
        axes[-1].set(xlabel="time (sec)")
        fig.tight_layout()
        path = out / f"compare_{name}_errors.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
