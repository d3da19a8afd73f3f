"""The arguments of ``experiment.launch.py``, validated, and the nodes they start (no ROS, no `launch`).

The allowed values come from the sources `mm run` uses: the controller registry (:mod:`mm_control.registry`),
:data:`mm_sim.config.PRESET_NAMES`, :class:`mm_sim.plant.PlantKind` and the shipped trajectories
(:func:`mm_control.trajectory_file.available_trajectories`); every node's parameters come from
:func:`mm_bringup.orchestration.run_config.prepare`, so a launch starts the graph of `mm run` with the same parameters
(gains, initial state, duration, robot and model). Differences: the recorder writes ``bag`` and
ends by itself at the end of the run (``exit_at_run_end``), and there is no run directory.

At the end of the run the launch checks the bag as `mm run` does (:func:`end_of_run`, the checks of
:mod:`mm_bringup.orchestration.run_checks`): counts per tick, lost messages, a second writer on a topic of the graph,
the real-time verdict, a divergence; the launch file's handler ends the launch with exit 1 when one fails.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mm_bringup.orchestration import graph
from mm_bringup.orchestration.graph import node_command, node_names
from mm_bringup.orchestration.run_checks import parse_budget
from mm_bringup.view.config import NODE_NAME as FOXGLOVE_VIEW
from mm_control import registry
from mm_description.errors import ConfigError
from mm_sim.bridge_config import PARAMETERS as BRIDGE
from mm_sim.config import PRESET_NAMES
from mm_sim.plant import PlantKind

#: The allowed values of the closed-set arguments.
CONTROLLERS: tuple[str, ...] = registry.names()
PLANTS: tuple[str, ...] = tuple(k.value for k in PlantKind)
HARDWARE_PRESETS: tuple[str, ...] = PRESET_NAMES
BOOLEANS = {"true": True, "false": False, "1": True, "0": False}
#: The radio seed's range, the bridge's own.
SEED_RANGE = tuple(int(v) for v in BRIDGE["seed"].range or ())

#: The default of every argument of the launch file.
DEFAULTS: dict[str, str] = {
    "controller": registry.DEFAULT,
    "trajectory": "paper",
    "hardware": BRIDGE["hardware"].default,
    "plant": BRIDGE["plant"].default,
    "seed": str(BRIDGE["seed"].default),
    "duration_s": "0",
    "realtime": "false",  # lockstep
    "record": "true",
    "bag": "",  # the recorder's default: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory
    "without": "",  # none of our nodes left out
    "foxglove": "0",  # no live view
    # a real-time verdict past the failing bound fails the launch (mm_bringup.orchestration.run_checks)
    "realtime_budget": "on",
}
#: Nodes a launch may leave out for a user's own (`mm run --without`), over every registered controller.
REPLACEABLE: tuple[str, ...] = tuple(sorted({n for c in CONTROLLERS for n in graph.replaceable(c)}))
#: Nodes whose death does not end the run: observers outside the contract.
OBSERVERS: tuple[str, ...] = (FOXGLOVE_VIEW,)

#: The package of each executable of the graph (``ros2 run <package> <executable>``).
PACKAGES: dict[str, str] = {
    "bridge": "mm_sim",
    "trajectory_generator": "mm_control",
    graph.CONTROLLER_HOST: "mm_control",
    "recorder": "mm_bringup",
    FOXGLOVE_VIEW: "mm_bringup",
}


def trajectory_names() -> list[str]:
    """The shipped trajectory names (a YAML or CSV file is also accepted)."""
    from mm_control.trajectory_file import available_trajectories  # noqa: PLC0415 - numpy, only when asked

    return available_trajectories()


def one_of(values: tuple[str, ...] | list[str]) -> str:
    """``a | b | c``: how the help texts and the errors list allowed values."""
    return " | ".join(values)


@dataclass(frozen=True)
class LaunchNode:
    """One process of the launch: `ros2 run package executable` as node `name` with `parameters`."""

    name: str
    package: str
    executable: str
    parameters: dict[str, Any]
    arguments: tuple[str, ...] = ()  # the executable's command-line arguments (the controller host's)


@dataclass(frozen=True)
class LaunchPlan:
    """The validated arguments and the nodes to start, in start order (the bridge last)."""

    nodes: tuple[LaunchNode, ...]
    record: bool
    bag: str  # the recorder's bag directory (chosen here when the argument is '': the checks read it)
    duration_s: float  # [s] of sim time the bridge steps
    controller: str = registry.DEFAULT
    realtime: bool = False
    control_rate_hz: float = BRIDGE["control_rate_hz"].default
    without: str | None = None
    budget: bool = True  # realtime_budget:=on


def parse_bool(name: str, text: str) -> bool:
    """`text` as a launch boolean (true | false, also 1 | 0, any case); ConfigError naming `name` otherwise."""
    try:
        return BOOLEANS[str(text).strip().lower()]
    except KeyError:
        raise ConfigError(name, text, "true | false") from None


def _seed(text: str) -> int:
    low, high = SEED_RANGE
    try:
        seed = int(str(text).strip())
    except ValueError:
        seed = None
    if seed is None or not low <= seed <= high:
        raise ConfigError("seed", text, f"an integer in [{low}, {high}]")
    return seed


def _port(text: str) -> int | None:
    try:
        port = int(str(text).strip())
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise ConfigError("foxglove", text, "a TCP port in [1, 65535], or 0 for no live view")
    return port or None


def _duration(text: str) -> float | None:
    try:
        duration = float(str(text).strip())
    except ValueError:
        duration = math.nan
    if not (math.isfinite(duration) and duration >= 0.0):
        raise ConfigError("duration_s", text, "a number of seconds >= 0 (0: the trajectory's duration)")
    return duration or None


def plan(values: Mapping[str, str]) -> LaunchPlan:
    """Validate the launch arguments `values` (strings, as `launch` gives them; a missing one takes its
    DEFAULTS value, a name not in DEFAULTS is ignored: it belongs to the launch file) and compute each
    node's parameters. Raises ConfigError naming the argument, its value and the allowed values."""
    from mm_bringup.orchestration.run_config import RunOptions, prepare  # noqa: PLC0415 - loads numpy, gains, trajectories

    arg = {name: str(values.get(name, default)) for name, default in DEFAULTS.items()}
    if arg["controller"] not in CONTROLLERS:
        raise ConfigError("controller", arg["controller"], one_of(CONTROLLERS))
    if arg["plant"] not in PLANTS:
        raise ConfigError("plant", arg["plant"], one_of(PLANTS))
    hardware_is_file = Path(arg["hardware"]).suffix in (".yaml", ".yml")
    if not hardware_is_file and arg["hardware"] not in HARDWARE_PRESETS:
        raise ConfigError("hardware", arg["hardware"], f"{one_of(HARDWARE_PRESETS)} or a hardware YAML file")
    record = parse_bool("record", arg["record"])
    realtime = parse_bool("realtime", arg["realtime"])
    budget = parse_budget("realtime_budget", arg["realtime_budget"])
    controller = arg["controller"]
    without = arg["without"] or None
    port = _port(arg["foxglove"])
    options = RunOptions(controller=controller, trajectory=arg["trajectory"], hardware=arg["hardware"],
                         plant=arg["plant"], seed=_seed(arg["seed"]), duration_s=_duration(arg["duration_s"]),
                         realtime=realtime, progress=False, analyse=False, without=without, foxglove_port=port)
    try:
        prepared = prepare(options)  # loads the trajectory (names listed when unknown), the preset, the gains
    except ConfigError as exc:
        if exc.field == "--duration":  # the launch calls it duration_s
            allowed = f"0 (the trajectory's duration) or {exc.allowed}"
            raise ConfigError("duration_s", arg["duration_s"], allowed) from exc
        if exc.field == "--without":
            raise ConfigError("without", arg["without"], exc.allowed) from exc
        raise
    bag = arg["bag"]
    if record and not bag:  # the name the recorder would choose, chosen here so that the end of run finds the bag
        from mm_bringup.orchestration.recorder_config import default_output  # noqa: PLC0415

        bag = default_output()
    nodes = []
    if port is not None:  # first, as `mm run` starts it: it sees the graph form
        nodes.append(LaunchNode(FOXGLOVE_VIEW, PACKAGES[FOXGLOVE_VIEW], FOXGLOVE_VIEW,
                                {"use_sim_time": True, "port": port}))
    for name in node_names(controller, without):
        if name == "recorder" and not record:
            continue
        parameters: dict[str, Any] = {"use_sim_time": True, **prepared.node_parameters.get(name, {})}
        if name == "recorder":
            parameters.update(output=bag, diagnostics_period=0.25, exit_at_run_end=True)
        if name == "bridge":
            # Without a recorder the bridge must not wait for one; with it, the first tick waits until
            # the recorder reports every subscription matched (a recorder that cannot record never does).
            parameters["wait_for_recorder"] = record
        executable, arguments = node_command(name, controller)
        nodes.append(LaunchNode(name, PACKAGES[executable], executable, parameters, arguments))
    return LaunchPlan(nodes=tuple(nodes), record=record, bag=bag, duration_s=prepared.duration_s,
                      controller=controller, realtime=realtime, control_rate_hz=prepared.control_rate_hz,
                      without=without, budget=budget)


def end_of_run(run: LaunchPlan, *, cwd: Path | None = None) -> tuple[bool, str]:
    """(ok, message) at the end of a launch's run, whose bridge and recorder exited 0: the checks of `mm run`
    (:func:`mm_bringup.orchestration.run_checks.check_run`) on the run's bag, relative to `cwd` (default: the working
    directory, the recorder's). `ok` False: the launch must fail (exit 1) with `message`, which names each
    failure; True: `message` starts "run complete" and adds the verdict and the warnings."""
    from mm_bringup.orchestration.run_checks import check_run  # noqa: PLC0415 - numpy, the bag reader, the analysis

    if not run.record:
        return True, ("run complete (record:=false: no bag, so its counts, its writers"
                      + (", the real-time verdict" if run.realtime else "") + " and a divergence are not checked)")
    bag = Path(run.bag) if cwd is None else Path(cwd) / run.bag
    checks = check_run(bag, run.controller, realtime=run.realtime, control_rate_hz=run.control_rate_hz,
                       without=run.without, budget=run.budget)
    verdict = [] if checks.verdict is None or checks.verdict.line() in checks.warnings + checks.failures else [
        checks.verdict.line()]
    notes = [*verdict, *(f"WARNING: {w}" for w in checks.warnings)]
    if checks.failures:
        return False, "\n".join([f"run failed: bag {run.bag}", *(f"FAILED: {f}" for f in checks.failures), *notes])
    return True, "\n".join([f"run complete: bag {run.bag} finalized", *notes])
