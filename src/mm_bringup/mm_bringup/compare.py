"""`mm compare`: Tables II-III of several runs side by side, the paper's values as reference columns.

Each argument is a run directory (with ``metrics.json`` and ``bag/``), a bag directory, or a
``metrics.json`` file. With ``--out``, overlay figures of the tracking errors are written too.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mm_bringup import analysis
from mm_description.errors import ConfigError


#: What names a run first, then the settings that name it where the compared runs differ (run.json keys).
IDENTITY = ("controller", "hardware", "plant")
SETTINGS = ("trajectory", "seed", "control_rate_hz", "duration_s", "realtime", "gains", "robot", "model")


def _resolve(arg: str) -> tuple[dict[str, Any], dict[str, Any], Path | None]:
    """(what the run is, metrics, bag directory or None) for one argument; what the run is comes from its
    run.json (written by `mm run`) over its metrics.json."""
    path = Path(arg)
    if path.is_file() and path.name.endswith(".json"):
        metrics, bag = json.loads(path.read_text(encoding="utf-8")), path.parent / "bag"
    elif (path / "metrics.json").is_file():
        metrics, bag = json.loads((path / "metrics.json").read_text(encoding="utf-8")), path / "bag"
    elif (path / "metadata.yaml").is_file():
        run = analysis.load_run(path)
        metrics, bag = analysis.compute_metrics(run), path
    else:
        raise ConfigError("RUN_OR_BAG", arg, "a run directory, a bag directory or a metrics.json file")
    folder = path if path.is_dir() else path.parent
    info = {k: metrics[k] for k in (*IDENTITY, *SETTINGS) if k in metrics}
    for candidate in (folder / "run.json", folder.parent / "run.json"):
        if candidate.is_file():
            info.update(json.loads(candidate.read_text(encoding="utf-8")))
            break
    info["folder"] = folder.name
    return info, metrics, bag if bag is not None and (bag / "metadata.yaml").is_file() else None


def _differences(value: Any, others: Sequence[Any], key: str) -> list[str]:
    """`key=value` items of `value` that not every one of `others` shares (nested for robot and model)."""
    if isinstance(value, dict):
        return [item for name in sorted(value)
                for item in _differences(value[name], [o.get(name) if isinstance(o, dict) else None for o in others],
                                         f"{key}.{name}")]
    return [] if all(o == value for o in others) else [f"{key}={value:g}" if isinstance(value, float)
                                                       else f"{key}={value}"]


def run_labels(infos: Sequence[dict[str, Any]]) -> list[str]:
    """A label per run: controller/hardware/plant, then every setting in which the compared runs differ;
    the folder name only where two runs would otherwise share a label."""
    labels = []
    for info in infos:
        parts = ["/".join(str(info.get(k, "?")) for k in IDENTITY)]
        for key in SETTINGS:
            parts += _differences(info.get(key), [o.get(key) for o in infos], key)
        labels.append(" ".join(parts))
    return [f"{label} ({info['folder']})" if labels.count(label) > 1 else label
            for label, info in zip(labels, infos)]


def compare_table(entries: Sequence[tuple[str, dict[str, Any]]]) -> str:
    """Runs' RMSE (truth) beside the paper's Tables II-III."""
    cols = {label: m["rmse_true"] for label, m in entries}
    for controller, values in analysis.PAPER_RMSE.items():
        cols[f"paper:{controller}"] = values
    return analysis.format_table(cols, title="RMSE")


def compare_main(args: Sequence[str], *, out: Path | None = None) -> int:
    resolved = [_resolve(a) for a in args]
    labels = run_labels([info for info, _, _ in resolved])
    entries = [(label, metrics, bag) for label, (_, metrics, bag) in zip(labels, resolved)]
    print(compare_table([(label, metrics) for label, metrics, _ in entries]))
    print("\nPlatform errors over the whole run (Table II); joint errors over each run's steady-state window "
          "(Table III). Truth values; see each metrics.json for the measured ones.")
    if out is not None:
        paths = write_overlays([(label, bag) for label, _, bag in entries if bag is not None], out)
        for p in paths:
            print(f"wrote {p}")
    return 0


def write_overlays(runs: Sequence[tuple[str, Path]], out: Path) -> list[Path]:
    """Tracking errors of every run on shared axes: platform (x, y, phi) and joints (q1..q3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    loaded = [(label, analysis.load_run(bag)) for label, bag in runs]
    written = []
    for name, cols, units in (("platform", (0, 1, 2), ("x (m)", "y (m)", "phi (rad)")),
                              ("joints", (3, 4, 5), ("q1 (deg)", "q2 (deg)", "q3 (deg)"))):
        fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
        for label, run in loaded:
            e = analysis.tracking_errors(run, true=True)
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
