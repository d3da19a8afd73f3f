"""The documentation stands on the repository's own files: every relative link resolves inside it."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *ROOT.glob("docs/**/*.md"), *ROOT.glob("src/*/README.md"),
               *ROOT.glob("examples/*/README.md")])
#: A markdown link or image: [text](target) with a target that is not a URL.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _relative_links(text: str) -> list[str]:
    return [t for t in LINK.findall(text) if not re.match(r"^[a-z][a-z0-9+.-]*:", t) and not t.startswith("#")]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves_inside_the_repository(doc: Path) -> None:
    broken = []
    for target in _relative_links(doc.read_text(encoding="utf-8")):
        path = (doc.parent / target.split("#", 1)[0]).resolve()
        if not path.is_relative_to(ROOT) or not path.exists():
            broken.append(target)
    assert not broken, f"{doc.relative_to(ROOT)}: links that do not resolve inside the repository: {broken}"


def test_the_link_checker_sees_a_broken_link() -> None:
    assert _relative_links("see [a](docs/x.md#y), [b](https://ros.org) and [c](#top)") == ["docs/x.md#y"]


def test_no_file_points_outside_the_repository() -> None:
    outside = re.compile(r"\.\./shared|\bDESIGN\.md\b")
    files = [p for p in ROOT.rglob("*") if p.is_file() and p.suffix in {".md", ".py", ".yaml", ".sh", ".xml", ".cfg"}
             and not {".venv", ".git", "runs", "build", "install", "log"} & set(p.relative_to(ROOT).parts)]
    hits = [str(p.relative_to(ROOT)) for p in files if outside.search(p.read_text(encoding="utf-8", errors="replace"))]
    assert hits == [p for p in hits if p == "tests/test_docs.py"], f"files referring outside the repository: {hits}"


def test_the_readme_is_short_and_keeps_the_two_commands() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 150
    assert "```bash\n./mm.sh run\n./mm.sh test\n```" in text


#: The packages whose modules the documents and the sources name.
PACKAGES = {p.name: p for p in [*ROOT.glob("src/*/mm_*"), *ROOT.glob("examples/*/mm_*")] if p.is_dir()}
#: A dotted name of ours (``mm_bringup.bag.writer.BagWriter``) and a path of ours (``mm_sim/presets/paper.yaml``).
DOTTED = re.compile(r"\b((?:%s)(?:\.[A-Za-z_]\w*)+)" % "|".join(PACKAGES))
PATH = re.compile(r"\b((?:src/|examples/)?(?:%s)(?:/[\w.-]+)+)" % "|".join(PACKAGES))


def _module_file(parts: list[str]) -> Path | None:
    """The file (a module, a package's ``__init__.py``) or data folder of the dotted name `parts`, None if none."""
    path = PACKAGES[parts[0]].joinpath(*parts[1:])
    for candidate in (path.with_suffix(".py"), path / "__init__.py"):
        if candidate.is_file():
            return candidate
    return path if path.is_dir() else None


def _defined_names(path: Path) -> set[str]:
    """The names a module defines or imports, at any depth (a class's methods too)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
    return names


def unresolved_names(text: str) -> list[str]:
    """The dotted names and paths of ours in `text` that name no module, attribute of one, file or folder."""
    bad = []
    for name in DOTTED.findall(text):
        parts = name.split(".")
        found = next(((k, f) for k in range(len(parts), 0, -1) if (f := _module_file(parts[:k])) is not None), None)
        if found is None:
            bad.append(name)
            continue
        k, file = found
        if k < len(parts) and not parts[k].startswith("__") and file.is_file() and parts[k] not in _defined_names(file):
            bad.append(name)
    for path in PATH.findall(text):
        path = path.rstrip(".")
        package = path.removeprefix("src/").removeprefix("examples/").split("/")[0]
        places = [ROOT / path, ROOT / "src" / path, ROOT / "examples" / path, PACKAGES[package].parent / path]
        if not any(p.exists() for p in places):
            bad.append(path)
    return bad


def test_the_module_name_check_sees_a_name_that_does_not_exist() -> None:
    assert unresolved_names("mm_description.topics.ODOM, mm_description/urdf/mm_robot.urdf, "
                            "mm_description.topics.NO_SUCH, mm_description.no_such, mm_sim/no_such.py") == [
        "mm_description.topics.NO_SUCH", "mm_description.no_such", "mm_sim/no_such.py"]


def test_every_module_the_documents_and_sources_name_exists() -> None:
    """Each dotted name of ours (``mm_bringup.bag.writer.BagWriter``) and each path of ours
    (``mm_control/config/gains.yaml``) in a document, a source or a test (but this file's examples) names what
    is there."""
    files = [*DOCS, *(p for p in ROOT.glob("src/*/**/*.py") if ".egg-info" not in str(p)),
             *(p for p in ROOT.glob("tests/*.py") if p != Path(__file__).resolve()), *ROOT.glob("examples/*/**/*.py")]
    bad = {str(f.relative_to(ROOT)): names for f in files if (names := unresolved_names(f.read_text(encoding="utf-8")))}
    assert not bad, f"names of modules, attributes or files that do not exist: {bad}"
