"""The table of `mm bench`: its rows, the targets, the machine's identity and yardstick, Markdown and JSON."""

from __future__ import annotations

import fnmatch
import json
import math
import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mm_control.registry import DEFAULT
from mm_sim.bridge_config import BridgeConfig

#: The control rate of a run that names none [Hz]: the bench's first rate, of its 40 s graph run and its bag.
DEFAULT_RATE = BridgeConfig.control_rate_hz
#: The bench's control rates [Hz]: the default and the rate of the simulation's earlier figures.
RATES: tuple[float, ...] = (DEFAULT_RATE, 500.0)

#: Targets, keyed by row name and rate (None: any rate): (comparison, value, unit). A name with ``*`` is a
#: pattern (fnmatch) for rows named after each controller; an exact name comes first.
TARGETS: dict[tuple[str, float | None], tuple[str, float, str]] = {
    ("graph", 500.0): (">=", 2.0, "RTF"),
    ("graph", 1000.0): (">=", 1.0, "RTF"),
    ("graph composed", 500.0): (">=", 2.0, "RTF"),
    ("graph composed", 1000.0): (">=", 1.0, "RTF"),
    ("in-process", 500.0): (">=", 30.0, "RTF"),
    (f"law:{DEFAULT}", None): ("<=", 30.0, "us median"),
    ("analysis", None): (">=", 100_000.0, "msg/s"),
    ("study:ray 1 worker", None): ("<=", 5.0, "% overhead"),
    ("study:ray 2 workers", None): (">=", 90.0, "% scaling"),
    ("study.batched_tick:*.N256", None): (">=", 50.0, "x cheaper"),
    ("study:batched ray 1 worker", None): ("<=", 5.0, "% overhead"),
    ("study:batched ray 2 workers", None): (">=", 90.0, "% scaling"),
    ("study:paper_box_1000", None): ("<=", 600.0, "s"),
}


@dataclass(frozen=True)
class Row:
    """One line of the table. `value`/`unit`: the main figure; `detail`: the secondary figures."""

    name: str
    rate_hz: float | None
    value: float
    unit: str
    detail: str
    target: str
    machine: str
    commit: str



def machine() -> str:
    """CPU model (/proc/cpuinfo) and logical core count, e.g. ``Intel(R) Xeon(R) Processor x2``."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model} x{os.cpu_count()}"


def git_commit() -> str:
    """Short hash of HEAD of the workspace (``+dirty`` with uncommitted changes), or ``unknown``."""
    root = Path(__file__).resolve().parents[4]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


#: The machine rows' workloads, as (row name, what it is): fixed work whose time tracks the machine's speed.
_MATMUL_REPEATS = 50
MACHINE_WORKLOADS = (("machine:python", "pure Python: 3e6 integer additions in a for loop"),
                     ("machine:numpy", f"numpy: 256x256 float64 matmul x {_MATMUL_REPEATS}"))


def machine_workloads() -> dict[str, float]:
    """Wall seconds [s] of each :data:`MACHINE_WORKLOADS` workload, the fastest of 3 repetitions each."""

    def python() -> None:
        total = 0
        for i in range(3_000_000):
            total += i

    a = np.random.default_rng(0).standard_normal((256, 256))

    def matmul() -> None:
        b = a
        for _ in range(_MATMUL_REPEATS):
            b = a @ b
            b *= 1.0 / 16.0  # keeps the values finite

    out: dict[str, float] = {}
    for (name, _), work in zip(MACHINE_WORKLOADS, (python, matmul)):
        best = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            work()
            best = min(best, time.perf_counter() - t0)
        out[name] = best
    return out


def target(name: str, rate: float | None, value: float) -> str:
    """The target text of row `name` at `rate` whose compared figure is `value` (:data:`TARGETS`), e.g.
    ``>= 90 % scaling: met``; '' for a row without a target."""
    spec = TARGETS.get((name, rate)) or TARGETS.get((name, None))
    if spec is None:
        spec = next((s for (pattern, r), s in TARGETS.items()
                     if "*" in pattern and r in (rate, None) and fnmatch.fnmatchcase(name, pattern)), None)
    if spec is None:
        return ""
    op, bound, unit = spec
    met = value >= bound if op == ">=" else value <= bound
    return f"{op} {bound:g} {unit}: {'met' if met else 'MISSED'}"


def ratio_target(ratio: float, bound: float, what: str) -> str:
    """The target text of a ratio of two rows of the same run, e.g. ``1.62x against floor <= 2x: met``."""
    met = math.isfinite(ratio) and ratio <= bound
    return f"{ratio:.2f}x {what} <= {bound:g}x: {'met' if met else 'MISSED'}"


def format_rows(rows: list[Row]) -> str:
    """The table as Markdown (one header, one line per row; machine and commit in every row)."""
    head = "| measure | rate [Hz] | value | unit | detail | target | machine | commit |"
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        rate = "" if r.rate_hz is None else f"{r.rate_hz:g}"
        lines.append(f"| {r.name} | {rate} | {r.value:,.6g} | {r.unit} | {r.detail} | {r.target} | {r.machine} | "
                     f"{r.commit} |")
    return "\n".join(lines)




#: The markers of the generated table in a Markdown file (docs/performance.md).
BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"


def rows_to_json(rows: list[Row]) -> str:
    """The rows as `mm bench --json` writes them."""
    return json.dumps([asdict(r) for r in rows], indent=2) + "\n"


def rows_from_json(text: str) -> list[Row]:
    """The rows of a `mm bench --json` file; a clear error for a row without a field of :class:`Row`."""
    rows = []
    for i, item in enumerate(json.loads(text)):
        missing = [f for f in Row.__dataclass_fields__ if f not in item]
        if missing:
            raise ValueError(f"bench JSON row {i}: missing fields {missing}; "
                             f"a row has {list(Row.__dataclass_fields__)}")
        rows.append(Row(**{f: item[f] for f in Row.__dataclass_fields__}))
    return rows


def markdown_into(text: str, rows: list[Row], *, intro: str = "") -> str:
    """`text` (a Markdown file) with what lies between :data:`BEGIN` and :data:`END` replaced by `intro` and the
    table of `rows`; an error naming the markers if `text` does not hold them once, in order."""
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ValueError(f"the file must hold {BEGIN} once, then {END} once: the table goes between them")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    body = (intro.rstrip() + "\n\n" if intro.strip() else "") + format_rows(rows)
    return f"{head}{BEGIN}\n{body}\n{END}{tail}"
