"""House rules: the maths imports no ROS (only node shells and message conversions may); packages import only
what the layering allows; no project modules import each other in a cycle."""

from __future__ import annotations

import ast
import re
from collections.abc import Collection, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROS_MODULES = {"rclpy", "std_msgs", "sensor_msgs", "nav_msgs", "geometry_msgs", "trajectory_msgs",
               "rosgraph_msgs", "diagnostic_msgs", "builtin_interfaces", "rcl_interfaces", "rosidl_runtime_py",
               "launch", "launch_ros"}
#: Package-internal layering: who may import whom (docs/design.md §2).
ALLOWED = {
    "mm_description": set(),
    "mm_control": {"mm_description"},
    "mm_sim": {"mm_description"},
    "mm_bringup": {"mm_description", "mm_control", "mm_sim"},
}


#: The modules of mm_description.runtime that are the node shells' shared rclpy code (parent's only inside
#: watch_parent); its other modules (the process plumbing: hosted, watchdog, allocator, sync) import no ROS.
RUNTIME_SHELLS = {"process.py", "parameters.py", "robot_parameters.py", "qos.py", "stamps.py", "diagnostics.py",
                  "parent.py"}


def _is_shell(path: Path) -> bool:
    parts = path.relative_to(ROOT / "src").parts
    return "nodes" in parts or path.name in {"conversions.py"} or path.name.endswith("_node.py") \
        or path.name.endswith(".launch.py") or (parts[1:3] == ("mm_description", "runtime")
                                                 and path.name in RUNTIME_SHELLS)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _sources() -> list[Path]:
    return [p for p in (ROOT / "src").glob("*/*/**/*.py") if "/test/" not in p.as_posix()]


def test_there_are_sources_to_check() -> None:
    assert len(_sources()) >= 5


def test_math_modules_import_no_ros() -> None:
    offenders = {str(p.relative_to(ROOT)): sorted(_imports(p) & ROS_MODULES)
                 for p in _sources() if not _is_shell(p) and _imports(p) & ROS_MODULES}
    assert not offenders, f"ROS imports outside node shells/conversions: {offenders}"


def test_packages_import_only_what_the_layering_allows() -> None:
    offenders = {}
    for p in _sources():
        package = p.relative_to(ROOT / "src").parts[0]
        ours = {m for m in _imports(p) if m in ALLOWED} - {package}
        if ours - ALLOWED[package]:
            offenders[str(p.relative_to(ROOT))] = sorted(ours - ALLOWED[package])
    assert not offenders, f"imports that break the layering: {offenders}"


def test_the_study_engine_loads_no_ros() -> None:
    """`mm study` and its Ray workers run the in-process engine: importing it (and the engine's own imports)
    loads no ROS module, so a cluster machine needs no ROS install."""
    import subprocess
    import sys

    code = ("import sys, mm_bringup.study.runner, mm_bringup.study.cli, mm_bringup.orchestration.inprocess; "
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({sorted(ROS_MODULES)!r})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == "[]", done.stdout


def _project_modules() -> dict[str, Path]:
    """{dotted name: file} of every module of the packages under src/ (a package by its ``__init__.py``)."""
    return {".".join(p.relative_to(ROOT / "src").parts[1:]).removesuffix(".py").removesuffix(".__init__"): p
            for p in _sources()}


def _imported_modules(path: Path, modules: Collection[str]) -> set[str]:
    """The project modules `path` imports, at module level or inside a function (a deferred import ties the two
    modules as much), not under ``if TYPE_CHECKING:``. ``from a import b``: a.b if it is a module, else a;
    ``import a.b``: the longest project module that a.b starts with."""
    def module_of(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            if isinstance(child, ast.Import):
                found.update(m for a in child.names if (m := module_of(a.name)))
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                found.update(m for a in child.names
                             if (m := f"{child.module}.{a.name}" if f"{child.module}.{a.name}" in modules
                                 else module_of(child.module)))
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
    return found


def _import_graph() -> dict[str, set[str]]:
    """{module: the other project modules it imports} over every module under src/."""
    modules = _project_modules()
    return {name: _imported_modules(path, modules) - {name} for name, path in modules.items()}


def _cycle(graph: Mapping[str, Collection[str]]) -> list[str]:
    """One cycle of `graph` as the path ``[a, b, ..., a]``, [] if it has none (depth-first, iterative)."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    for root in sorted(graph):
        if root in state:
            continue
        path, stack = [root], [iter(sorted(graph[root]))]
        state[root] = 1
        while stack:
            step = next(stack[-1], None)
            if step is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(step) == 1:
                return [*path[path.index(step):], step]
            elif step not in state:
                state[step] = 1
                path.append(step)
                stack.append(iter(sorted(graph.get(step, ()))))
    return []


def test_the_cycle_search_finds_a_cycle_and_only_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"c"}, "c": set(), "d": {"a", "c"}}) == []


def test_no_project_modules_import_each_other_in_a_cycle() -> None:
    """No module of src/ imports, through any chain of project modules, itself: what two modules both need lives
    in a third, lower one."""
    graph = _import_graph()
    assert {"mm_bringup.orchestration.run", "mm_bringup.nodes.supervisor", "mm_description.topics"} <= set(graph)
    cycle = _cycle(graph)
    assert not cycle, f"an import cycle: {' -> '.join(cycle)}"


def test_importing_a_subpackage_loads_no_ros_and_no_pybullet() -> None:
    """A package's ``__init__`` is thin: importing mm_bringup.analysis, mm_description.runtime, ... loads no ROS
    module and no PyBullet (the node shells' packages, nodes/, aside); each module imports what it needs."""
    import subprocess
    import sys

    packages = sorted(m for m, p in _project_modules().items() if p.name == "__init__.py" and ".nodes" not in m
                      and "." in m)
    assert {"mm_bringup.analysis", "mm_bringup.orchestration", "mm_bringup.view", "mm_description.runtime"} <= set(
        packages)
    code = (f"import importlib, sys; [importlib.import_module(m) for m in {packages!r}]; "
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({sorted(ROS_MODULES | {'pybullet'})!r})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == "[]", done.stdout


#: Node executables that host other nodes, so a node's ``main`` may run in them (the recorder runs as a
#: container of itself), as every node runs through mm_description.runtime.process; the controller host runs
#: every node of every registered controller, so the container hosts it too.
HOSTS = {"mm_bringup.nodes.container", "mm_control.nodes.controller_node"}


def _node_executables() -> dict[str, str]:
    """{module: console script} of every node executable (setup.py ``console_scripts`` under */nodes/)."""
    scripts: dict[str, str] = {}
    for setup in (ROOT / "src").glob("*/setup.py"):
        for script, module in re.findall(r"[\"'](\w+)\s*=\s*([\w.]+):\w+[\"']", setup.read_text(encoding="utf-8")):
            if ".nodes." in module:
                scripts[module] = script
    return scripts


def _module_imports(path: Path) -> set[str]:
    """Every dotted name `path` imports: ``import a.b`` -> a.b; ``from a import b`` -> a and a.b."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_no_node_imports_another_node_executable() -> None:
    """A node executable's module is imported by no other module under */nodes/: what nodes share lives in the
    helper modules (mm_description.runtime.*, mm_control.nodes.common, mm_bringup.nodes), not in a node."""
    executables = _node_executables()
    assert {"mm_control.nodes.controller_node", "mm_sim.nodes.bridge"} <= set(executables)
    offenders = {}
    for p in _sources():
        if "nodes" not in p.relative_to(ROOT / "src").parts:
            continue
        module = ".".join(p.relative_to(ROOT / "src").parts[1:]).removesuffix(".py").removesuffix(".__init__")
        imported = sorted(m for m in _module_imports(p) & (set(executables) - HOSTS) if m != module)
        if imported:
            offenders[str(p.relative_to(ROOT))] = imported
    assert not offenders, f"node shells that import another node's module: {offenders}"


#: Modules that may name a controller or a controller node as a string, each for its reason; the registry's
#: entries (the modules its entry points name) may as well, since each is where a controller is defined.
NAMES_ALLOWED = {
    "mm_control/registry.py": "DEFAULT, the controller a run takes when none is asked for",
    "mm_control/gains.py": "the paper's gain schema and the node sections of its params file (decentralized's)",
    "mm_description/topics.py": "the contract's topics name the default graph's publisher in their documentation",
    "mm_bringup/bench/floor_node.py": "the DDS floor bench models the default graph's five processes",
    "mm_bringup/testing/node_processes.py": "the test kit's fixture of the built-in nodes' executables, remapped",
}


def _entry_modules() -> set[str]:
    from importlib.metadata import entry_points

    return {ep.value.split(":")[0] for ep in entry_points(group="mm.controllers")}


def test_no_module_outside_the_registry_entries_names_a_controller() -> None:
    """Every consumer reads the controller registry: no string constant of a module is a registered controller's
    name or one of its nodes' names, except in a controller's own module and NAMES_ALLOWED."""
    from mm_control.registry import controllers

    specs = controllers()
    names = set(specs) | {n for spec in specs.values() for n in spec.node_names}
    assert {"decentralized", "computed_torque", "platform_controller", "arm_controller"} <= names
    entries = _entry_modules()
    offenders: dict[str, list[str]] = {}
    for p in _sources():
        rel = p.relative_to(ROOT / "src").parts
        module = ".".join(rel[1:]).removesuffix(".py")
        if module in entries or "/".join(rel[1:]) in NAMES_ALLOWED:
            continue
        found = sorted({n.value for n in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
                        if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value in names})
        if found:
            offenders[str(p.relative_to(ROOT))] = found
    assert not offenders, f"modules that name a controller instead of reading the registry: {offenders}"
