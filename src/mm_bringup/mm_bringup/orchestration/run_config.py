"""`mm run`'s configuration: the options, checked all at once, and the parameters of every node (start nothing).

:func:`prepare` validates the whole configuration (gains, trajectory, preset, overrides, the bridge's
parameters) and raises :class:`mm_description.errors.ConfigError` naming the option or file, the field,
the value and the range; :func:`write_params_file` writes the run's ROS 2 parameters file. Running the
prepared graph: :mod:`mm_bringup.orchestration.run`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mm_bringup.orchestration.graph import (check_parameter, check_without, controller_spec, node_names,
                                            per_tick_topics, schemas)
from mm_bringup.view.config import NODE_NAME as VIEW_NODE
from mm_control.registry import DEFAULT
from mm_description.errors import ConfigError
from mm_description.files import check_directory_path, parse_yaml
from mm_description.params import PAPER, RobotParams, apply_overrides, as_dict, parse_override_items
from mm_sim.bridge_config import PARAMETERS as BRIDGE_PARAMETERS
from mm_sim.bridge_config import BridgeConfig
from mm_sim.config import HardwareConfig, load_hardware_file, load_preset
from mm_sim.plant import PlantKind

#: Executable (and node name) of the live Foxglove view (`--foxglove`); not essential to the run.
FOXGLOVE_VIEW = VIEW_NODE


@dataclass(frozen=True, kw_only=True)
class RunOptions:
    """Everything `mm run` was asked for. Validated by :func:`prepare`."""

    controller: str = DEFAULT  # a registered controller (mm_control.registry)
    trajectory: str = "paper"
    hardware: str = "paper"
    gains: Path | None = None
    plant: str = "pybullet"
    duration_s: float | None = None
    seed: int = 0
    realtime: bool = False
    control_rate_hz: float | None = None
    out: Path | None = None
    overrides: tuple[str, ...] = ()
    robot: tuple[str, ...] = ()
    model: tuple[str, ...] = ()
    domain_id: int | None = None
    graph_timeout_s: float = 60.0
    progress: bool = True
    analyse: bool = True
    compose: bool = False
    #: A node left out (graph.replaceable) for one of the user's serving its topics (docs/extending.md).
    without: str | None = None
    foxglove_port: int | None = None  # serve the run on ws://127.0.0.1:PORT (None: no live view)
    #: Real time: a verdict past the budget fails the run (False: printed only; mm_bringup.orchestration.run_checks).
    realtime_budget: bool = True


def parse_override(text: str, controller: str) -> tuple[str, str, Any]:
    """``node.name:=value`` → (node, name, YAML-parsed value: :func:`mm_description.files.parse_yaml`), `node` a
    node of a run of `controller`."""
    if ":=" not in text or "." not in text.split(":=", 1)[0]:
        raise ConfigError("--param", text, "node.name:=value")
    key, raw = text.split(":=", 1)
    node, name = key.split(".", 1)
    if node not in node_names(controller):
        raise ConfigError("--param", text, f"a node of the run among {sorted(node_names(controller))}")
    check_parameter(node, name)
    try:
        value = parse_yaml(raw) if raw else ""
    except yaml.YAMLError as exc:
        raise ConfigError("--param", text, f"a YAML value ({exc})") from exc
    except ValueError:  # an integer beyond Python's digit limit
        raise ConfigError(f"--param {node}.{name}", f"{raw[:20]}... ({len(raw)} characters)",
                          "a YAML value (an integer of at most 4300 digits)") from None
    return node, name, value


def model_nodes(controller: str) -> tuple[str, ...]:
    """The nodes that take the controllers' model (``model.*``): the trajectory generator's IK and the controller's
    nodes; the bridge takes the simulated robot (``robot.*``)."""
    return ("trajectory_generator", *controller_spec(controller).node_names)


def resolve_robot_and_model(hardware: HardwareConfig, robot: Sequence[str | Mapping[str, Any]] = (),
                            model: Sequence[str | Mapping[str, Any]] = ()) -> tuple[RobotParams, RobotParams]:
    """The simulated robot (Table I, the hardware file's ``robot:``, then `robot`) and the controllers' model
    (Table I, then `model`). Items are ``KEY=VALUE``, YAML files or mappings (mm_description.params)."""
    return (apply_overrides(hardware.robot, parse_override_items(robot, option="--robot"), option="--robot"),
            apply_overrides(PAPER, parse_override_items(model, option="--model"), option="--model"))


@dataclass(frozen=True)
class PreparedRun:
    """A validated run: where it writes and the parameters of every node."""

    options: RunOptions
    out: Path
    node_parameters: dict[str, dict[str, Any]]
    duration_s: float
    control_rate_hz: float
    domain_id: int | None  # None: lease one at execute() (processes.lease_domain)
    info: dict[str, Any] = field(default_factory=dict)


def prepare(options: RunOptions) -> PreparedRun:
    """Validate everything and compute each node's parameters; start nothing. Raises ConfigError."""
    from mm_control.registry import check_gains, load_controller_gains, node_gain_values  # noqa: PLC0415 - light --help
    from mm_control.trajectory_file import load_trajectory  # noqa: PLC0415

    if options.foxglove_port is not None and not 1 <= options.foxglove_port <= 65535:
        raise ConfigError("--foxglove", options.foxglove_port, "a TCP port in 1..65535")
    if options.plant not in (plants := [k.value for k in PlantKind]):
        raise ConfigError("--plant", options.plant, " | ".join(plants))
    spec = controller_spec(options.controller)
    check_without(options.controller, options.without)
    gains = load_controller_gains(spec, options.gains)
    hardware_is_file = Path(options.hardware).suffix in (".yaml", ".yml")
    hardware = load_hardware_file(options.hardware) if hardware_is_file else load_preset(options.hardware)
    robot, model = resolve_robot_and_model(hardware, options.robot, options.model)
    trajectory = load_trajectory(options.trajectory, params=model)  # the generator's IK runs on the model
    params: dict[str, dict[str, Any]] = {name: {} for name in node_names(options.controller)}
    for node in model_nodes(options.controller):
        params[node]["model"] = as_dict(model)
    params["bridge"]["robot"] = as_dict(robot)
    for node in spec.node_names:
        params[node].update(node_gain_values(spec, node, options.gains))
    duration = float(options.duration_s if options.duration_s is not None else trajectory.duration)
    if not (math.isfinite(duration) and 0 < duration <= trajectory.duration + 1e-9):
        # Past its end the trajectory generator publishes nothing: every later tick would wait out the
        # bridge's lockstep timeout.
        raise ConfigError("--duration", options.duration_s,
                          f"(0, {trajectory.duration:g}] s, the length of trajectory {options.trajectory!r}")
    rate = float(BridgeConfig.control_rate_hz if options.control_rate_hz is None else options.control_rate_hz)
    q0, _nu0 = trajectory.initial_state()
    params["trajectory_generator"].update({"trajectory": str(options.trajectory)})
    params["bridge"].update({
        "plant": options.plant, "seed": int(options.seed),
        "mode": "realtime" if options.realtime else "lockstep", "duration_s": duration,
        "wait_for_graph": True, "wait_for_recorder": True,
        "wait_for_nodes": [n for n in node_names(options.controller, options.without)
                           if n not in ("bridge", "recorder")],
        "wait_for_topics": list(per_tick_topics(options.controller)),
        "control_rate_hz": rate, "q0": [float(v) for v in q0],
        **_arm_damping(gains),
    })
    if hardware_is_file:
        params["bridge"]["hardware_file"] = str(Path(options.hardware).resolve())
    else:
        params["bridge"]["hardware"] = options.hardware
    bridge_overrides: set[str] = set()  # bridge parameters set with --param (named so in its errors)
    for text in options.overrides:
        node, name, value = parse_override(text, options.controller)
        if node == "bridge":
            bridge_overrides.add(name)
        if node == options.without:
            raise ConfigError("--param", text, f"a parameter of a node the run starts ({node} is left out: --without)")
        if name.startswith(("model.", "robot.")):  # a nested field of the mapping written above
            params[node][name.split(".", 1)[0]][name.split(".", 1)[1]] = value
        else:
            param = schemas()[node].get(name)
            if param is not None:  # the node's own check (a gain's too); a double given as 1000 is written 1000.0
                value = param.validate(value, source=f"--param {node}.{name}")
                value = list(value) if isinstance(value, tuple) else value
            params[node][name] = value
    running = [n for n in spec.nodes if n.name != options.without]
    if len(running) == len(spec.nodes):
        # the gains file's cross-node rules are checked by load_controller_gains: a failure here comes from --param
        given = {n.name: {g: spec.gain_schema[g].check(params[n.name][g], source="--param") for g in n.gains}
                 for n in running}
        check_gains(spec, given, "--param")
    _check_bridge(params["bridge"], overridden=bridge_overrides)
    rate = float(params["bridge"]["control_rate_hz"])
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    out = options.out or Path("runs") / f"{stamp}-{options.controller}"
    check_directory_path(out, field="--out", allowed="a directory to write the run in")
    if (Path(out) / "bag").is_dir() and any((Path(out) / "bag").iterdir()):
        # the recorder would refuse it after every node has started
        raise ConfigError("--out", str(out), "a directory without a recorded bag (a new run directory)")
    domain = options.domain_id if options.domain_id is not None else _pick_domain()
    info = {"controller": options.controller, "trajectory": options.trajectory,
            "hardware": options.hardware, "gains": None if options.gains is None else str(options.gains),
            "plant": options.plant, "seed": options.seed,
            "control_rate_hz": rate, "duration_s": duration, "realtime": options.realtime,
            "robot_overrides": list(options.robot), "model_overrides": list(options.model),
            "robot": as_dict(robot), "model": as_dict(model), "without": options.without}
    return PreparedRun(options, Path(out), params, duration, rate, domain, info)


#: The `mm run` option that sets a bridge parameter (the others are set with ``--param bridge.NAME:=VALUE``).
_BRIDGE_OPTIONS = {"control_rate_hz": "--control-rate", "seed": "--seed", "duration_s": "--duration",
                   "plant": "--plant", "hardware": "--hardware"}


def _arm_damping(gains: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The bridge's ``K_dr`` (its control-rate check of the arm's damping, mm_sim.rate) from the controller's gains,
    when a node of it has one; otherwise the bridge's own default (the paper's)."""
    for values in gains.values():
        if "K_dr" in values:
            return {"K_dr": [float(v) for v in np.diag(values["K_dr"])]}
    return {}


def _check_bridge(values: Mapping[str, Any], *, overridden: set[str]) -> None:
    """The bridge's own parameter checks (mm_sim.bridge_config, the ranges its node declares), before any node
    starts; the error names the `mm run` option that set the value."""
    try:
        BridgeConfig.from_mapping({k: v for k, v in values.items() if k in BRIDGE_PARAMETERS})
    except ConfigError as exc:
        option = (f"--param bridge.{exc.field}" if exc.field in overridden or exc.field not in _BRIDGE_OPTIONS
                  else _BRIDGE_OPTIONS[exc.field])
        raise ConfigError(option, exc.value, f"{exc.allowed} (the bridge's {exc.field})") from None


def _pick_domain() -> int | None:
    """The domain the caller chose with ROS_DOMAIN_ID, if any; None: execute() leases a free one."""
    env = os.environ.get("ROS_DOMAIN_ID")
    if env and env.isdigit() and 0 <= int(env) <= 232:
        return int(env)
    return None


def write_params_file(run: PreparedRun, path: Path) -> None:
    """The ROS 2 parameters file of the run: one section per node, plus use_sim_time for all."""
    doc: dict[str, Any] = {"/**": {"ros__parameters": {"use_sim_time": True}}}
    for node in node_names(run.options.controller, run.options.without):
        values = dict(run.node_parameters.get(node, {}))
        if node == "recorder":
            values["output"] = str((run.out / "bag").resolve())
            values.setdefault("diagnostics_period", 0.25)
        doc[node] = {"ros__parameters": values}
    if run.options.foxglove_port is not None:
        doc[FOXGLOVE_VIEW] = {"ros__parameters": {"port": int(run.options.foxglove_port)}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
