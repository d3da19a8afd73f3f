"""The package READMEs' parameter tables, generated from the nodes' schemas (:mod:`mm_description.schema`).

    python -m mm_bringup.schema_docs           # from the repository root: rewrite every table in place
    python -m mm_bringup.schema_docs --check   # exit 1, naming the README, when a table differs

A table sits between ``<!-- parameters:NODE -->`` and ``<!-- /parameters:NODE -->`` in its package's
README; everything outside the markers is hand-written. Here, not in mm_description: the schemas live in
every package, and only mm_bringup may import them all.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from mm_description.schema import ParamSpec, Schema

#: The command that rewrites the tables (printed by --check and by the test that compares them).
COMMAND = "python -m mm_bringup.schema_docs"


def _schemas() -> dict[str, tuple[str, Schema]]:
    """Node name -> (README path relative to the repository, its schema): every node of the graph
    (:func:`mm_bringup.orchestration.graph.schemas`) and the live view."""
    from mm_bringup.orchestration.graph import schemas  # noqa: PLC0415
    from mm_bringup.orchestration.recorder_config import PARAMETERS as RECORDER  # noqa: PLC0415
    from mm_bringup.view.config import PARAMETERS as VIEW  # noqa: PLC0415
    from mm_control.gains import node_parameters  # noqa: PLC0415
    from mm_control.registry import node_owner  # noqa: PLC0415
    from mm_sim.bridge_config import PARAMETERS as BRIDGE  # noqa: PLC0415

    def with_file_defaults(schema: Schema) -> Schema:  # the gains' defaults, as its controller's gains file gives them
        owner = node_owner(schema.node)
        given = node_parameters(schema.node, path=owner.gains_file) if owner is not None else {}
        return Schema(schema.node, (spec.with_default(given[name]) if spec.default is None and name in given
                                    else spec for name, spec in schema.items()))

    import mm_control  # noqa: PLC0415

    def shipped(node: str) -> bool:  # mm_control's own nodes: another package's controller documents its own
        owner = node_owner(node)
        return owner is None or Path(mm_control.__file__).parent in Path(owner.gains_file).resolve().parents

    # the README of each node outside mm_control; a controller's node and the trajectory generator: mm_control's
    readmes = {BRIDGE.node: "src/mm_sim/README.md", RECORDER.node: "src/mm_bringup/README.md",
               VIEW.node: "src/mm_bringup/README.md"}
    out: dict[str, tuple[str, Schema]] = {}
    for name, schema in {**schemas(), VIEW.node: VIEW}.items():
        if name in readmes:
            out[name] = (readmes[name], schema)
        elif shipped(name):
            out[name] = ("src/mm_control/README.md", with_file_defaults(schema))
    return out


def _value(spec: ParamSpec, value: object) -> str:
    if value is None:
        return spec.default_text or "–"
    if spec.default_text:
        return f"{_plain(value)} ({spec.default_text})"
    return _plain(value)


def _plain(value: object) -> str:
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, (tuple, list)):
        return "`[" + ", ".join(_plain(v).strip("`") for v in value) + "]`"
    if isinstance(value, str):
        return f"`{value!r}`" if value == "" else f"`{value}`"
    if isinstance(value, float):  # as ROS types it: 500.0, not 500
        return f"`{value!r}`"
    return f"`{value}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def table(schema: Schema) -> str:
    """The Markdown table of `schema`: parameter, type, default, unit, allowed values, live or not, meaning."""
    rows = ["| Parameter | Type | Default | Unit | Allowed | Live | Meaning |", "|---|---|---|---|---|---|---|"]
    for spec in schema.values():
        rows.append("| " + " | ".join(_cell(c) for c in (
            f"`{spec.name}`", spec.type.value, _value(spec, spec.default), spec.unit or "–", spec.allowed,
            "live" if spec.live else "read-only", spec.description)) + " |")
    return "\n".join(rows)


def _markers(node: str) -> tuple[str, str]:
    return f"<!-- parameters:{node} -->", f"<!-- /parameters:{node} -->"


def render(text: str, node: str, schema: Schema, *, where: str) -> str:
    """`text` with the table of `node` between its markers replaced by `schema`'s; ValueError without markers."""
    begin, end = _markers(node)
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise ValueError(f"{where}: no {begin} ... {end} markers")
    return pattern.sub(lambda _m: f"{begin}\n{table(schema)}\n{end}", text, count=1)


def generated(root: Path) -> dict[Path, tuple[str, str]]:
    """README path -> (its text, its text with every table regenerated), in the repository at `root`."""
    out: dict[Path, tuple[str, str]] = {}
    for node, (readme, schema) in _schemas().items():
        path = root / readme
        before = out[path][0] if path in out else path.read_text(encoding="utf-8")
        current = out[path][1] if path in out else before
        out[path] = (before, render(current, node, schema, where=readme))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrite the tables (exit 0) or, with ``--check``, exit 1 naming every README whose tables differ."""
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a table is out of date")
    parser.add_argument("--root", type=Path, default=Path("."), help="the repository (default: the working directory)")
    args = parser.parse_args(argv)
    tables = generated(args.root)
    stale = [path for path, (before, after) in tables.items() if before != after]
    if args.check:
        for path in stale:
            print(f"{path}: parameter tables differ from the schemas; run `{COMMAND}`", file=sys.stderr)
        return 1 if stale else 0
    for path, (_before, after) in tables.items():
        path.write_text(after, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
