"""The `mm` command line: one entry point for running, analysing and inspecting the workspace.

Subcommands are added as the packages grow; each lives in its own module and registers here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    model = sub.add_parser("model", help="print the robot model (Table I, choices, mass matrix)")
    model.add_argument("--q-r-deg", type=float, nargs=3, default=[45.0, 50.0, 50.0], metavar=("Q1", "Q2", "Q3"),
                       help="arm configuration at which to evaluate the model [deg] (default: 45 50 50)")
    model.set_defaults(func=_cmd_model)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except MmError as exc:
        print(f"mm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
