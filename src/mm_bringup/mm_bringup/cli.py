"""The `mm` command line: one entry point for running, analysing and inspecting the workspace.

Subcommands are added as the packages grow; each lives in its own module and registers here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mm_bringup.orchestration import interrupt
from mm_description.dynamics import Model
from mm_description.errors import MmError
from mm_description.params import PAPER


def _cmd_model(args: argparse.Namespace) -> int:
    """Print the robot model: Table I, the modelling choices and the inertia at a configuration."""
    q = np.array([0.0, 0.0, 0.0, *np.deg2rad(args.q_r_deg)])
    print("Robot parameters (Table I and the choices of mm_description.params):")
    for name, value in vars(PAPER).items():
        print(f"  {name:20s} {value:.6g}")
    for armature in (True, False):
        t = Model(PAPER, armature=armature).terms(q, np.zeros(6))
        label = "with actuator armature" if armature else "bare links (Table I only)"
        print(f"\nM(q) at q_r = {args.q_r_deg} deg, {label}:")
        print(np.array2string(t.M, precision=5, suppress_small=True, max_line_width=120))
        print("  M11_bar =", np.array2string(t.M11_bar, precision=5, suppress_small=True))
        print("  eig(M22) =", np.array2string(np.linalg.eigvalsh(t.M22), precision=6))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    """`mm run`: the experiment end to end (see mm_bringup.orchestration.run)."""
    from mm_bringup.orchestration.run import main_run
    from mm_bringup.orchestration.run_config import RunOptions

    options = RunOptions(
        controller=args.controller, trajectory=args.trajectory, hardware=args.hardware, gains=args.gains,
        plant=args.plant, duration_s=args.duration, seed=args.seed, realtime=args.realtime,
        control_rate_hz=args.control_rate, out=args.out, overrides=tuple(args.param or ()),
        robot=tuple(args.robot or ()), model=tuple(args.model or ()),
        domain_id=args.domain_id, progress=not args.no_progress, compose=args.compose, without=args.without,
        foxglove_port=args.foxglove, realtime_budget=args.realtime_budget == "on",
    )
    return main_run(options)


def _cmd_controllers(args: argparse.Namespace) -> int:
    """`mm controllers`: every registered controller, its nodes, the channels each reads and writes, its gains."""
    from mm_control.registry import GROUP, controllers

    for name, spec in controllers().items():
        batch = "batched" if spec.batch is not None else "scalar engine only"
        print(f"{name}: {spec.summary} [{batch}; gains {spec.gains_file.name}]")
        for node in spec.nodes:
            print(f"  {node.name}: reads {', '.join(('odom', 'joint_states', *node.reads))}; "
                  f"writes {', '.join(node.writes)}; gains {', '.join(node.gains)}")
    print(f"\n(entry points of group {GROUP}; docs/extending.md adds one)")
    return 0


def _cmd_analyze(args: argparse.Namespace) -> int:
    """`mm analyze BAG`: metrics, report and figures from a recorded bag."""
    from mm_bringup.analysis.tracking import PAPER_RMSE, format_table, paper_marks
    from mm_bringup.orchestration.run import analyse_bag

    bag = Path(args.bag)
    beside = bag.parent if (bag.parent / "run.json").exists() else bag.parent / "analysis"
    out = Path(args.out) if args.out else beside
    out.mkdir(parents=True, exist_ok=True)
    metrics = analyse_bag(bag, out)
    cols = {"true": metrics["rmse_true"], "measured": metrics["rmse_measured"]}
    marks, note = {}, ""
    if str(metrics["controller"]) in PAPER_RMSE:
        cols["paper"] = PAPER_RMSE[str(metrics["controller"])]
        marks, note = paper_marks(metrics)
    print(format_table(cols, title=f"RMSE {metrics['controller']}", marks=marks))
    if note:
        print(note)
    print(f"\nwrote {out / 'metrics.json'}, {out / 'report.md'}, {out / 'figures'}/")
    return 0


def _cmd_recover(args: argparse.Namespace) -> int:
    """`mm recover BAG`: make a killed recorder's bag readable (mm_bringup.bag.recover)."""
    from mm_bringup.bag import BagError, recover

    try:
        report = recover(args.bag, keep_original=args.keep_original)
    except (BagError, OSError) as exc:
        print(f"mm recover: {exc}", file=sys.stderr)
        return 1
    if report.was_complete:
        print(f"{report.path}: every file was finalized; nothing lost ({report.message_count} messages)")
    else:
        print(f"{report.path}: recovered {report.message_count} messages on {len(report.counts)} topics; "
              f"{report.bytes_discarded} bytes after the last complete chunk dropped"
              + (f"; {report.stop_reason}" if report.stop_reason else ""))
    for topic, count in sorted(report.counts.items()):
        print(f"  {topic:34s} {count}")
    print(f"next: mm analyze {report.path}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    """`mm compare RUN_OR_BAG ...`: Tables II-III side by side, with the paper's values."""
    from mm_bringup.analysis.compare import compare_main

    return compare_main(args.runs, out=args.out, labels=args.label or (), fmt=args.format, figure=args.figure)


def _cmd_bench(args: argparse.Namespace) -> int:
    """`mm bench`: one table of speeds (see mm_bringup.bench)."""
    from mm_bringup.bench import main_bench

    return main_bench(args)


def _port(text: str) -> int:
    """A TCP port number from the command line (its range is checked by mm_bringup.orchestration.run_config.prepare)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port; allowed: an integer in 1..65535") from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run the paper's experiment end to end (all nodes, lockstep, recorded)")
    from mm_control.registry import DEFAULT, names  # the allowed values' one source (also the launch's)
    from mm_sim.config import PRESET_NAMES
    from mm_bringup.view.config import PARAMETERS as VIEW
    from mm_sim.bridge_config import PARAMETERS as BRIDGE
    from mm_sim.plant import PlantKind
    from mm_bringup.orchestration.run_checks import BUDGET_CHOICES, FAILING_SHARE

    run.add_argument("--controller", default=DEFAULT, metavar="NAME",
                     help=f"a registered controller: {' | '.join(names())} (default: {DEFAULT}; `mm controllers` "
                          "lists them, docs/extending.md adds one)")
    run.add_argument("--trajectory", default="paper", help="trajectory name or YAML/CSV file (default: paper)")
    run.add_argument("--hardware", default="paper",
                     help=f"hardware preset ({' | '.join(PRESET_NAMES)}) or a hardware YAML file "
                          "(default: paper)")
    run.add_argument("--gains", type=Path, default=None, metavar="FILE",
                     help="controller gains, a ROS 2 params file like mm_control/config/gains.yaml "
                          "(default: the paper's gains)")
    run.add_argument("--plant", choices=[k.value for k in PlantKind], default=BRIDGE["plant"].default,
                     help="physics: PyBullet contacts or the exact constrained model "
                          f"(default: {BRIDGE['plant'].default})")
    run.add_argument("--duration", type=float, default=None, help="run length [s] (default: the trajectory's)")
    run.add_argument("--seed", type=int, default=BRIDGE["seed"].default,
                     help=f"seed of the radio link's random generator (default: {BRIDGE['seed'].default})")
    run.add_argument("--realtime", action="store_true", help="wall-clock physics instead of lockstep")
    run.add_argument("--realtime-budget", choices=BUDGET_CHOICES, default="on",
                     help=f"on (default): a real-time run whose stale-command or missed-deadline share exceeds "
                          f"{100 * FAILING_SHARE:g} %% fails (exit 1); off: its verdict is printed, the run does "
                          "not fail for it (docs/reliability.md, the real-time budget)")
    run.add_argument("--control-rate", type=float, default=None,
                     help=f"control rate [Hz] (default: {BRIDGE['control_rate_hz'].default:g})")
    run.add_argument("--out", type=Path, default=None, help="run directory (default: runs/<timestamp>-<controller>/)")
    run.add_argument("--param", action="append", metavar="NODE.NAME:=VALUE",
                     help="override a node parameter, e.g. bridge.control_rate_hz:=1000 (repeatable)")
    run.add_argument("--robot", action="append", metavar="KEY=VALUE|FILE",
                     help="the simulated robot only: a RobotParams field, <field>_scale, mass_scale or inertia_scale "
                          "(e.g. payload_mass=0.3), or a YAML file of them (repeatable; default: Table I)")
    run.add_argument("--model", action="append", metavar="KEY=VALUE|FILE",
                     help="the model the controllers and the trajectory's IK believe, same forms "
                          "(e.g. mass_scale=1.1; repeatable; default: Table I)")
    run.add_argument("--domain-id", type=int, default=None,
                     help="ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else a free one leased for the run)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    run.add_argument("--compose", action="store_true",
                     help="every node in one process on one executor (the `container` executable) instead of "
                          "a process per node: same nodes, topics and bag, less DDS cost per tick")
    run.add_argument("--without", default=None, metavar="NODE",
                     help="leave out one of our nodes (a node of the controller, or trajectory_generator) and wait "
                          "for a node of yours on the run's domain that publishes its topics (docs/extending.md)")
    run.add_argument("--foxglove", type=_port, nargs="?", const=VIEW["port"].default, default=None, metavar="PORT",
                     help=f"serve the run's topics and URDF live to Foxglove on ws://{VIEW['host'].default}:PORT "
                          f"(default port {VIEW['port'].default}; docs/foxglove.md); the view never slows the run")
    run.set_defaults(func=_cmd_run)

    sub.add_parser("controllers", help="the registered controllers: nodes, channels, gains").set_defaults(
        func=_cmd_controllers)

    an = sub.add_parser("analyze", help="metrics.json, report.md and the paper's figures from a bag")
    an.add_argument("bag", help="rosbag2 directory (e.g. runs/<run>/bag)")
    an.add_argument("--out", default=None, help="output directory (default: the run directory of the bag)")
    an.set_defaults(func=_cmd_analyze)

    rec = sub.add_parser("recover", help="make the bag of a killed recorder readable (complete chunks kept)")
    rec.add_argument("bag", help="rosbag2 directory whose recorder was killed (no metadata.yaml or no MCAP summary)")
    rec.add_argument("--keep-original", action="store_true", help="keep each rewritten file as <file>.damaged")
    rec.set_defaults(func=_cmd_recover)

    cmp_ = sub.add_parser("compare", help="Tables II-III of several runs side by side, with the paper's values")
    cmp_.add_argument("runs", nargs="+", help="run directories, bags or metrics.json files")
    cmp_.add_argument("--label", action="append", metavar="NAME=RUN",
                      help="name RUN's column NAME; RUN as written or its place 1..n (repeatable; default: "
                           "controller-<place>, e.g. decentralized-1)")
    fmt = cmp_.add_mutually_exclusive_group()
    fmt.add_argument("--markdown", dest="format", action="store_const", const="markdown", default="text",
                     help="print the table and the legend as Markdown")
    fmt.add_argument("--csv", dest="format", action="store_const", const="csv",
                     help="print one CSV record per run and per paper column")
    cmp_.add_argument("--figure", type=Path, default=None, metavar="FILE",
                      help="write a PNG of each metric, the runs' values beside the paper's")
    cmp_.add_argument("--out", type=Path, default=None, help="directory for the overlay figures")
    cmp_.set_defaults(func=_cmd_compare)

    # `mm replay ...` and `mm study ...` hand their arguments on untouched (see main()).
    sub.add_parser("study", help="many in-process runs over distributions, on Ray (`mm study --help`)",
                   add_help=False)
    sub.add_parser("replay", help="republish a bag on its topics with /clock (`mm replay --help`)", add_help=False)
    from mm_bringup.bench import add_arguments as bench_arguments  # numpy only

    bench = sub.add_parser("bench", help="speed of physics, in-process loop, graph, laws, analysis, real time")
    bench_arguments(bench)
    bench.set_defaults(func=_cmd_bench)
    model = sub.add_parser("model", help="print the robot model (Table I, choices, mass matrix)")
    model.add_argument("--q-r-deg", type=float, nargs=3, default=[45.0, 50.0, 50.0], metavar=("Q1", "Q2", "Q3"),
                       help="arm configuration at which to evaluate the model [deg] (default: 45 50 50)")
    model.set_defaults(func=_cmd_model)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    interrupt.install()  # SIGTERM as Ctrl-C: `mm run` (and `mm bench`) stop the nodes they started, then exit
    if argv[:1] == ["replay"]:
        from mm_bringup.nodes.replay import main as replay_main

        return replay_main(["mm replay", *argv[1:]])
    if argv[:1] == ["study"]:
        from mm_bringup.study.cli import main as study_main

        return study_main(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except MmError as exc:
        print(f"mm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
