"""The `mm bench` command: its options, the run, the table printed, written as JSON or into a Markdown file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mm_bringup.bench.table import RATES, Row, format_rows, markdown_into, rows_from_json, rows_to_json

#: The `--only` choices (mm_bringup.bench.rows.ONLY's keys; listed here so that parsing imports no row module).
ONLY_CHOICES = ("study", "analysis", "plant", "floor", "composed", "realtime")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `mm bench`."""
    parser.add_argument("--quick", action="store_true", help="smoke test: short runs, few samples (about 1 min)")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the table as JSON")
    parser.add_argument("--markdown-into", type=Path, default=None, metavar="FILE",
                        help="also write the table into FILE between <!-- bench:begin --> and <!-- bench:end -->")
    parser.add_argument("--from-json", type=Path, default=None, metavar="FILE",
                        help="measure nothing: take the rows of an earlier --json FILE (with --markdown-into)")
    parser.add_argument("--rates", type=float, nargs="+", default=list(RATES),
                        help="control rates [Hz] (default: %(default)s; the first is the run's default rate)")
    parser.add_argument("--graph-duration", type=float, default=None,
                        help="sim seconds of each lockstep graph run (default: 40 s at the first rate, else 10 s)")
    parser.add_argument("--realtime-duration", type=float, default=20.0,
                        help="sim seconds of each real-time run; 0 skips them (default: 20)")
    parser.add_argument("--study-samples", type=int, default=8,
                        help="samples of the study rows; 0 skips them (default: 8)")
    parser.add_argument("--study-duration", type=float, default=2.0,
                        help="sim seconds of each study sample (default: 2)")
    parser.add_argument("--scale-samples", type=int, default=100,
                        help="samples of the shipped paper_box study the study:paper_box_1000 row runs end to end "
                             "and extrapolates from; 0 skips it (default: 100)")
    parser.add_argument("--only", choices=ONLY_CHOICES, default=None,
                        help="only these rows, between the machine rows (default: every row); plant: physics, "
                             "laws and in-process; floor: the graph's floor; composed: the composed graph after its "
                             "floor; realtime: the graph in real time, per node and composed")
    parser.add_argument("--bag", type=Path, default=None,
                        help="with --only analysis: time `mm analyze` on this bag instead of a fresh 10 s run")
    parser.add_argument("--out", type=Path, default=None, help="directory for the runs (default: a temporary one)")


def intro(rows: list[Row], source: str) -> str:
    """The line above the generated table: where the rows come from (`source`), their commit and machine."""
    commits = sorted({r.commit for r in rows}) or ["unknown"]
    machines = sorted({r.machine for r in rows}) or ["unknown"]
    return (f"{source}, at commit {', '.join(commits)} on {', '.join(machines)} "
            "(a shared machine: compare rows of one run, as ratios, and against its machine rows).")


def write_markdown(path: Path, rows: list[Row], command: str) -> None:
    """Put the table of `rows` into the Markdown file `path`, between its bench markers."""
    path.write_text(markdown_into(path.read_text(encoding="utf-8"), rows, intro=intro(rows, command)),
                    encoding="utf-8")


def main_bench(args: argparse.Namespace) -> int:
    """Run the bench (or read `--from-json`), print the table, write `--json` and `--markdown-into`. Exit 2 for a
    `--bag` or a file that cannot be used."""
    if args.bag is not None and (args.only != "analysis" or not (args.bag / "metadata.yaml").is_file()):
        print(f"mm bench: --bag {args.bag} needs --only analysis and a bag directory (with metadata.yaml)",
              file=sys.stderr)
        return 2
    markdown = getattr(args, "markdown_into", None)
    if markdown is not None and not markdown.is_file():
        print(f"mm bench: --markdown-into {markdown}: no such file", file=sys.stderr)
        return 2
    source = getattr(args, "from_json", None)
    if source is not None:
        try:
            rows = rows_from_json(source.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            print(f"mm bench: --from-json {source}: {exc}", file=sys.stderr)
            return 2
        command = f"The rows of `{source.name}` (written by `mm bench --json`)"
    else:
        from mm_bringup.bench.rows import BenchOptions, bench

        rows = bench(BenchOptions(quick=args.quick, rates=tuple(args.rates), graph_s=args.graph_duration,
                                  realtime_s=args.realtime_duration, study_samples=args.study_samples,
                                  study_s=args.study_duration, scale_samples=args.scale_samples, only=args.only,
                                  bag=args.bag, out=args.out))
        command = ("Measured by `mm bench" + (" --quick" if args.quick else "")
                   + (f" --only {args.only}" if args.only else "") + "`")
    print(format_rows(rows))
    if args.json is not None:
        args.json.write_text(rows_to_json(rows), encoding="utf-8")
    if markdown is not None:
        try:
            write_markdown(markdown, rows, command)
        except ValueError as exc:
            print(f"mm bench: --markdown-into {markdown}: {exc}", file=sys.stderr)
            return 2
    return 0
