"""One sample of a study on the in-process engine: its configuration, its `mm run` twin, its metrics row.

No ROS and no Ray. A :class:`SampleConfig` is plain data (it crosses to Ray workers as a dict); the
files that make it a `mm run` (hardware.yaml, gains.yaml) are produced here from the same mappings
the engine uses, so the command in a sample's folder replays exactly that sample as the full graph.
A file a config names by a relative path (a study's copy of its trajectory, hardware or gains file,
``inputs/...``) lies under a root given when it runs (:func:`located`): the study folder, wherever it
is, or a Ray worker's copy of those files.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mm_bringup.analysis import tracking
from mm_control.reference import wrap_angle
from mm_control.registry import DEFAULT
from mm_description.errors import ConfigError
from mm_description.files import load_yaml
from mm_description.params import PAPER, RobotParams, apply_overrides, as_dict
from mm_description.urdf import JOINT_LIMITS
from mm_sim.bridge_config import BridgeConfig

#: A sample whose platform is this far from its reference has diverged [m].
DIVERGED_PLATFORM_M = 1.0
#: ... or whose heading is this far from its reference [rad].
DIVERGED_HEADING_RAD = math.pi / 2
#: ... or whose arm joint is this far from its reference [rad].
DIVERGED_JOINT_RAD = math.pi / 2
#: ... or whose actuators stayed saturated at every tick for this long [s].
DIVERGED_SATURATION_S = 2.0

#: The engine that produced a sample's row (its metrics.json ``engine``; a row without one: the in-process engine)
#: and how far, relative, the same sample run as the full graph (`mm study rerun`) may differ from that row: the
#: in-process engine computes the graph's numbers bit for bit, the batched engine equal to 1e-9 (docs/studies.md).
IN_PROCESS, BATCHED = "in_process", "batched"
RERUN_TOLERANCE = {IN_PROCESS: 0.0, BATCHED: 1e-9}

# Offsets of the values the divergence checks read in InProcessLoop's recorded row.
_GT_X, _GT_Q = 1, (17, 20, 23)
_REF_X, _REF_Q = 41, (48, 49, 50)


@dataclass(frozen=True)
class SampleConfig:
    """Everything one run of a study is: the `mm run` options and the overrides of this sample.

    `hardware_overrides`: {section: {key: value}} on the `hardware` preset or file. `gain_overrides`:
    {node: {name: value}} on the `gains` file (node ``/**`` for the shared section). `robot`, `model`:
    RobotParams overrides (mm_description.params.apply_overrides) of the simulated robot and of the
    controllers' model. `initial_state`: {``platform_error[i]`` or ``arm_error[i]``: value} on the trajectory's
    initial errors ([m, m, rad]; [rad]; :meth:`mm_control.trajectory.Trajectory.with_initial_errors`).
    """

    controller: str = DEFAULT
    trajectory: str = "paper"
    hardware: str = "paper"
    hardware_overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    plant: str = "pybullet"
    duration: float | None = None
    control_rate: float = BridgeConfig.control_rate_hz
    gains: str | None = None
    gain_overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    robot: Mapping[str, float] = field(default_factory=dict)
    model: Mapping[str, float] = field(default_factory=dict)
    seed: int = 0
    initial_state: Mapping[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SampleConfig:
        return cls(**dict(data))


def _is_file(name: str) -> bool:
    return Path(name).suffix in (".yaml", ".yml")


def is_path(name: str) -> bool:
    """True when a trajectory or hardware option names a file (a suffix or a folder), not a shipped name."""
    return "/" in name or Path(name).suffix.lower() in (".yaml", ".yml", ".csv")


def located(cfg: SampleConfig, root: str | Path | None) -> SampleConfig:
    """`cfg` with its relative file names (trajectory, hardware, gains) taken under `root`; `cfg` when None."""
    if root is None:
        return cfg

    def under(name: str | None) -> str | None:
        if name is None or not is_path(name) or Path(name).is_absolute():
            return name
        return str(Path(root) / name)

    return replace(cfg, trajectory=under(cfg.trajectory), hardware=under(cfg.hardware), gains=under(cfg.gains))


def hardware_document(cfg: SampleConfig) -> dict[str, Any] | None:
    """The hardware file of the sample ({extends: preset, section: {...}}), or None when it has no overrides."""
    if not cfg.hardware_overrides:
        return None
    if _is_file(cfg.hardware):
        doc = load_yaml(cfg.hardware, what="hardware file") or {}
    else:
        doc = {"extends": cfg.hardware}
    for section, values in cfg.hardware_overrides.items():
        doc[section] = {**(doc.get(section) or {}), **values}
    return doc


def trajectory_document(cfg: SampleConfig) -> dict[str, Any] | None:
    """The trajectory file of the sample (its YAML trajectory with the sample's initial errors), or None when it
    sets none; ConfigError for a CSV trajectory, whose file has no initial state to set."""
    from mm_control.trajectory import initial_error_key  # noqa: PLC0415
    from mm_control.trajectory_file import resolve_trajectory_path  # noqa: PLC0415

    if not cfg.initial_state:
        return None
    path = resolve_trajectory_path(cfg.trajectory)
    if path.suffix.lower() == ".csv":
        raise ConfigError("trajectory", cfg.trajectory, "a YAML trajectory (trajectory.initial_state.* sets its "
                          "initial_state; a CSV trajectory has none)")
    doc = load_yaml(path, what="trajectory file")
    initial = dict(doc.get("initial_state") or {})
    for key, value in cfg.initial_state.items():
        parsed = initial_error_key(key)
        if parsed is None:
            raise ConfigError("initial_state", key, "platform_error[i] or arm_error[i], i in 0..2")
        name, i = parsed
        vector = [float(v) for v in initial.get(name, [0.0, 0.0, 0.0])]
        vector[i] = float(value)
        initial[name] = vector
    doc["initial_state"] = initial
    return doc


def gains_document(cfg: SampleConfig) -> dict[str, Any] | None:
    """The gains params file of the sample (the base file, else its controller's own, with the overrides), or
    None when it has none."""
    from mm_control.registry import get, gains_path  # noqa: PLC0415

    if not cfg.gain_overrides:
        return None
    path = gains_path(get(cfg.controller, option="controller"), cfg.gains)
    doc = load_yaml(path, what="params file")
    for node, values in cfg.gain_overrides.items():
        section = doc.setdefault(node, {}).setdefault("ros__parameters", {})
        for name, value in values.items():
            section[name] = value
    return doc


def resolve_gain_overrides(cfg_gains: str | None, flat: Mapping[str, Any], controller: str
                            ) -> dict[str, dict[str, Any]]:
    """{``gains.<node>.<name>[i]``: value} -> {node: {name: full value}} for the gains `controller` declares (a
    study's other controllers' gains are not its own), vector gains completed from the base file (else
    `controller`'s own)."""
    from mm_bringup.study.spec import ALL_NODES, GAIN_KEY  # noqa: PLC0415
    from mm_control.gains import node_parameters  # noqa: PLC0415
    from mm_control.registry import get, gains_path  # noqa: PLC0415

    spec = get(controller, option="controller")
    path = gains_path(spec, cfg_gains)
    out: dict[str, dict[str, Any]] = {}
    for key, value in flat.items():
        m = GAIN_KEY.match(key)
        assert m is not None, key  # spec.check_key accepted it
        if m["node"] == ALL_NODES and m["name"] not in spec.gain_schema:
            continue
        if m["node"] != ALL_NODES and m["node"] not in spec.node_names:
            continue
        node = "/**" if m["node"] == ALL_NODES else m["node"]
        lookup = node  # node_parameters("/**") is the shared section alone
        section = out.setdefault(node, {})
        if m["index"] is None:
            section[m["name"]] = value
            continue
        current = section.get(m["name"])
        if current is None:
            current = [float(v) for v in np.ravel(node_parameters(lookup, path=path)[m["name"]])]
        i = int(m["index"])
        if i >= len(current):
            from mm_description.errors import ConfigError  # noqa: PLC0415

            raise ConfigError(f"vary.{key}", value, f"an index below {len(current)}, the length of {m['name']}")
        current[i] = float(value)
        section[m["name"]] = current
    return out


def robot_and_model(cfg: SampleConfig) -> tuple[Any, RobotParams, RobotParams]:
    """The sample's hardware (HardwareConfig), simulated robot and model; ConfigError for a bad value."""
    from mm_sim.config import load_hardware_file, load_preset, parse_hardware  # noqa: PLC0415

    doc = hardware_document(cfg)
    if doc is not None:
        hw = parse_hardware(doc, name=f"{Path(cfg.hardware).stem}+sample", source="sample hardware")
    else:
        hw = load_hardware_file(cfg.hardware) if _is_file(cfg.hardware) else load_preset(cfg.hardware)
    robot = apply_overrides(hw.robot, cfg.robot, option="robot")
    model = apply_overrides(PAPER, cfg.model, option="model")
    return hw, robot, model


def load_sample_gains(cfg: SampleConfig) -> Any:
    """The sample's controller gains by node (validated; ConfigError for a bad value)."""
    from mm_control.registry import get, load_controller_gains  # noqa: PLC0415

    spec = get(cfg.controller, option="controller")
    doc = gains_document(cfg)
    if doc is None:
        return load_controller_gains(spec, cfg.gains)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "gains.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
        return load_controller_gains(spec, path)


def mm_run_command(cfg: SampleConfig, *, hardware_file: str | None, gains_file: str | None,
                   trajectory_file: str | None = None) -> list[str]:
    """The `mm run` arguments that run this sample as the full graph (files: the sample's hardware, gains and
    trajectory)."""
    args = ["mm", "run", "--controller", cfg.controller, "--trajectory", trajectory_file or cfg.trajectory,
            "--hardware", hardware_file or cfg.hardware, "--plant", cfg.plant, "--seed", str(cfg.seed),
            "--control-rate", repr(float(cfg.control_rate))]
    if cfg.duration is not None:
        args += ["--duration", repr(float(cfg.duration))]
    if gains_file or cfg.gains:
        args += ["--gains", str(gains_file or cfg.gains)]
    args += [a for k, v in cfg.robot.items() for a in ("--robot", f"{k}={float(v)!r}")]
    args += [a for k, v in cfg.model.items() for a in ("--model", f"{k}={float(v)!r}")]
    return args


def flatten(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The table columns of a sample's metrics: Table II/III (truth, measured), the largest errors, V3."""
    row: dict[str, Any] = {}
    for group in ("rmse_true", "rmse_measured", "max_abs_true"):
        for key in tracking.METRIC_KEYS:
            row[f"{group}.{key}"] = float(metrics.get(group, {}).get(key, math.nan))
    row["lyapunov.V3_max_increase"] = float(metrics.get("lyapunov", {}).get("V3_max_increase", math.nan))
    return row


def scalar_loop(cfg: SampleConfig) -> tuple[Any, Any, RobotParams, RobotParams]:
    """(the sample's recording :class:`mm_bringup.orchestration.inprocess.InProcessLoop`, its gains, robot and model),
    its files as paths this process reads (:func:`located`); ConfigError for a bad value."""
    from mm_bringup.orchestration.inprocess import InProcessLoop  # noqa: PLC0415

    hw, robot, model = robot_and_model(cfg)
    gains = load_sample_gains(cfg)
    loop = InProcessLoop(control_rate_hz=cfg.control_rate, hardware=hw, gains=gains, robot=robot, model=model,
                         plant=cfg.plant, trajectory=cfg.trajectory, seed=cfg.seed, controller=cfg.controller,
                         record=True, initial_state=cfg.initial_state)
    return loop, gains, robot, model


def run_sample(cfg: SampleConfig, *, root: str | Path | None = None) -> dict[str, Any]:
    """Run one sample to its end (or its divergence) and return its metrics.json content.

    `root`: the folder of the config's relative file names (:func:`located`); metrics.json records the names.
    Never raises for what the sample itself does: an error or a divergence is recorded under
    ``diverged`` and ``reason`` (metrics over the ticks run so far, NaN when there are none).
    """
    start = time.perf_counter()
    metrics: dict[str, Any] = {"controller": cfg.controller}
    reason = ""
    loop = None
    files = located(cfg, root)
    try:
        loop, gains, robot, model = scalar_loop(files)
        duration = float(cfg.duration if cfg.duration is not None else loop.traj.duration)
        ticks = round(duration * cfg.control_rate)
        reason = _run(loop, ticks)
        info = {"controller": cfg.controller, "trajectory": cfg.trajectory, "hardware": cfg.hardware,
                "plant": cfg.plant, "robot": as_dict(robot), "model": as_dict(model)}
        metrics = sample_metrics(loop, info, gains, robot)
        metrics.update(loop.sim.counters())
    except Exception as exc:  # noqa: BLE001 - a sample that raises is a row with its reason
        reason = reason or f"error: {type(exc).__name__}: {exc}"
    finally:
        if loop is not None:
            loop.close()
    metrics["diverged"] = bool(reason)
    metrics["reason"] = reason
    metrics["engine"] = IN_PROCESS
    metrics["wall_s"] = time.perf_counter() - start
    return metrics


def rerun_differences(ours: Mapping[str, float], row: Mapping[str, Any]) -> tuple[dict[str, tuple[float, float]],
                                                                                 str, float]:
    """The metrics of a rerun (`ours`, :func:`flatten` of its metrics.json) that differ from the study's `row` (its
    metrics.json) by more than the tolerance of the engine that produced the row (:data:`RERUN_TOLERANCE`,
    relative); with that engine and tolerance. NaN equals NaN."""
    engine = str(row.get("engine", IN_PROCESS))
    tolerance = RERUN_TOLERANCE.get(engine, 0.0)
    theirs = flatten(row)
    differ = {}
    for key, value in ours.items():
        other = theirs[key]
        if math.isnan(value) and math.isnan(other):
            continue
        if not (value == other or abs(value - other) <= tolerance * abs(other)):
            differ[key] = (value, other)
    return differ, engine, tolerance


class DivergenceMonitor:
    """The divergence rules of N samples (one for the scalar engine), tick by tick: :meth:`update` on each tick's
    recorded rows (InProcessLoop's order) and the plants' saturation counts after it; a non-empty reason stops
    that sample at that tick."""

    def __init__(self, control_dt: float, saturations: Any = 0) -> None:
        self.dt = float(control_dt)
        self.last_saturations = np.array(saturations, dtype=np.int64).reshape(-1)
        self.held = np.zeros(self.last_saturations.shape)

    def update(self, rows: Any, saturations: Any) -> list[str]:
        """The reason of each sample ('' for those that go on); `rows` (N, values), `saturations` (N,)."""
        rows = np.asarray(rows, dtype=float).reshape(len(self.held), -1)
        gt_q, ref_q = rows[:, list(_GT_Q)], rows[:, list(_REF_Q)]
        low, high = np.array(JOINT_LIMITS).T
        checks = [np.isfinite(np.concatenate((rows[:, _GT_X:_GT_X + 5], gt_q, rows[:, -5:]), axis=1)).all(axis=1),
                  ~(np.hypot(rows[:, _REF_X] - rows[:, _GT_X], rows[:, _REF_X + 1] - rows[:, _GT_X + 1])
                    > DIVERGED_PLATFORM_M),
                  ~(np.abs(wrap_angle(rows[:, _REF_X + 2] - rows[:, _GT_X + 2])) > DIVERGED_HEADING_RAD)]
        joint_ok = ~(np.abs(ref_q - gt_q) > DIVERGED_JOINT_RAD)
        within = (low <= gt_q) & (gt_q <= high)
        saturations = np.asarray(saturations, dtype=np.int64).reshape(-1)
        self.held = np.where(saturations > self.last_saturations, self.held + self.dt, 0.0)
        self.last_saturations = saturations
        ok = np.logical_and.reduce(checks) & joint_ok.all(axis=1) & within.all(axis=1)
        ok &= ~(self.held >= DIVERGED_SATURATION_S)
        reasons = [""] * len(ok)
        for i in np.flatnonzero(~ok):
            reasons[i] = self._reason(rows[i], [c[i] for c in checks], joint_ok[i], within[i])
        return reasons

    @staticmethod
    def _reason(row: Any, checks: list[bool], joint_ok: Any, within: Any) -> str:
        t = row[0] * 1e-9
        if not checks[0]:
            return f"non-finite state or command at t = {t:.3f} s"
        if not checks[1]:
            return f"platform error above {DIVERGED_PLATFORM_M} m at t = {t:.3f} s"
        if not checks[2]:
            return f"heading error above {math.degrees(DIVERGED_HEADING_RAD):.0f} deg at t = {t:.3f} s"
        for j, g in enumerate(_GT_Q):
            if not joint_ok[j]:
                return f"q{j + 1} error above {math.degrees(DIVERGED_JOINT_RAD):.0f} deg at t = {t:.3f} s"
            if not within[j]:
                low, high = JOINT_LIMITS[j]
                return f"q{j + 1} = {row[g]:.3f} rad outside its limits [{low:.3f}, {high:.3f}] at t = {t:.3f} s"
        return f"actuators saturated at every tick for {DIVERGED_SATURATION_S} s until t = {t:.3f} s"


def _run(loop: Any, ticks: int) -> str:
    """Step `ticks` ticks; the reason of a divergence ('' if none), which stops the run at that tick."""
    monitor = DivergenceMonitor(loop.control_dt, loop.sim.plant.saturations)
    for _ in range(ticks):
        loop.step()
        reason = monitor.update([loop.last_row], [loop.sim.plant.saturations])[0]
        if reason:
            return reason
    return ""


def sample_metrics(loop: Any, info: dict[str, Any], gains: Any, robot: RobotParams) -> dict[str, Any]:
    """compute_metrics on the recorded ticks, with V3 (eq. 38) of the simulated robot when V_des exists."""
    if loop.recorded < 2:
        return {"controller": info["controller"]}
    data = loop.run_data(info)
    V3 = None
    sliding = tracking.lyapunov_gain(str(info["controller"]), gains=gains)
    if sliding is not None and bool(np.isfinite(data.V_des[:, 3]).any()):
        V3 = tracking.lyapunov_series(data, K=sliding[0], params=robot, K_node=sliding[1])["V3"]
    out = tracking.compute_metrics(data, info=info, V3=V3)
    out.pop("messages", None)
    return out
