"""Bag analysis: the paper's Tables II-III (RMSE) and Figs. 5-12 from any bag of this graph.

Works with no simulation running. Messages are decoded by :mod:`mm_bringup.analysis.decode` (the `rosbags`
type store, an independent CDR implementation, no ROS import); every per-tick topic is aligned on its
header stamp t_k. Errors follow the paper: platform errors x_r - x, y_r - y, phi_r - phi in `odom` over the
whole run (Table II, Figs. 7-8), joint errors q_r_des - q over the steady-state window (Table III,
Figs. 9-10, and their zooms).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mm_bringup.bag import bag_info
from mm_bringup.analysis.columns import read_topics
from mm_bringup.analysis.decode import DECODERS, AnalysisError, TopicSeries, decode_topic, gain_changes
from mm_description import topics as T
from mm_control.gains import check_gain
from mm_description.errors import ConfigError
from mm_control.reference import wrap_angle
from mm_description.params import PAPER, RobotParams

Array = NDArray[np.float64]

#: Steady-state window of the arm errors (Table III), as a fraction of the run: its second half.
#: The paper zooms on 28-32 s of a 40 s run and calls it the steady-state stage.
ARM_WINDOW_FRACTION = 0.5

class _PaperRMSE(Mapping[str, Mapping[str, float]]):
    """The paper's published RMSE (Tables II and III) by controller name, for the registered controllers whose
    entry carries them (:attr:`mm_control.controller.ControllerSpec.paper`); read from the registry on first use."""

    def _table(self) -> dict[str, Mapping[str, float]]:
        from mm_control.registry import controllers  # noqa: PLC0415 - the laws load only when asked

        return {name: spec.paper.rmse for name, spec in controllers().items() if spec.paper is not None}

    def __getitem__(self, name: str) -> Mapping[str, float]:
        return self._table()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._table())

    def __len__(self) -> int:
        return len(self._table())


#: The paper's published RMSE by controller, the reference column of `mm compare`.
PAPER_RMSE: Mapping[str, Mapping[str, float]] = _PaperRMSE()


def paper_law(role: str) -> str:
    """The registered controller the paper reports as `role` (``proposed`` or ``baseline``); ConfigError if none."""
    from mm_control.registry import controllers  # noqa: PLC0415

    for name, spec in controllers().items():
        if spec.paper is not None and spec.paper.role == role:
            return name
    raise ConfigError("controller", role, "a registered controller carrying the paper's results in that role")


METRIC_KEYS = ("x_m", "y_m", "phi_rad", "q1_deg", "q2_deg", "q3_deg")
#: Length of the paper's run [s].
PAPER_DURATION_S = 40.0
#: The part of the paper's run each published value is taken over [s]: Table III's steady state, its second
#: half. Table II's platform values are over the whole run, which every run has (no entry).
PAPER_WINDOW_S: dict[str, tuple[float, float]] = {
    k: (PAPER_DURATION_S / 2.0, PAPER_DURATION_S) for k in ("q1_deg", "q2_deg", "q3_deg")}
#: A run reaches a window's end when it is this short of it at most [fraction of the end]: a 40 s run ends at
#: 39.998 s (its last tick).
WINDOW_TOLERANCE = 0.01


def uncovered(duration_s: float, what: str = "this run") -> dict[str, str]:
    """Metrics whose paper window `what` (a run) of `duration_s` [s] does not reach, each with why (one line)."""
    return {k: f"the paper's value is over {a:g}–{b:g} s of its run; {what} lasts {duration_s:.1f} s"
            for k, (a, b) in PAPER_WINDOW_S.items() if duration_s < b * (1.0 - WINDOW_TOLERANCE)}


def uncovered_note(missing: Mapping[str, str]) -> str:
    """One line naming the metrics of `missing` (:func:`uncovered`) and why they get no paper comparison."""
    if not missing:
        return ""
    why = next(iter(missing.values()))
    return f"{', '.join(missing)}: window not covered, no comparison with the paper ({why})."


@dataclass(frozen=True)
class RunData:
    """A recorded run, one row per control tick present in every topic the analysis needs.

    Columns of each array, all SI: `gt_odom`, `odom`: x, y, phi, v, w. `gt_joints`, `joints`:
    for each of the 5 joints (wheels R, L, arm 1-3): position, velocity, effort. `ref_platform`:
    x_r, y_r, phi_r, v_r, w_r, v_r_dot, w_r_dot. `ref_arm`: q_r_des (3), q_r_des_dot (3),
    q_r_des_ddot (3). `V_des`: same layout as ref_platform (v_des at 3, w_des at 4). `ee_des`: x, y, z.
    Missing optional topics are arrays of NaN.
    """

    t: Array
    gt_odom: Array
    odom: Array
    gt_joints: Array
    joints: Array
    ref_platform: Array
    ref_arm: Array
    V_des: Array
    ee_des: Array
    wheel_effort: Array
    arm_effort: Array
    counts: dict[str, int] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    gain_changes: list[dict[str, Any]] = field(default_factory=list)

    @property
    def has_ground_truth_joints(self) -> bool:
        return bool(np.isfinite(self.gt_joints[:, 6]).any())

    def q(self, *, true: bool) -> Array:
        """Whole-body q = [x, y, phi, q1, q2, q3] per tick, from truth or from the sensors (N x 6)."""
        odom = self.gt_odom if true else self.odom
        joints = self.gt_joints if true and self.has_ground_truth_joints else self.joints
        return np.column_stack([odom[:, :3], joints[:, 6::3]])

    def q_r_dot(self, *, true: bool) -> Array:
        joints = self.gt_joints if true and self.has_ground_truth_joints else self.joints
        return joints[:, 7::3]


def _last_per_stamp(series: TopicSeries) -> TopicSeries:
    """The series with one row per stamp, sorted by stamp: of repeated stamps the last message wins."""
    reversed_stamps = series.stamps_ns[::-1]
    stamps, first_in_reversed = np.unique(reversed_stamps, return_index=True)
    keep = len(reversed_stamps) - 1 - first_in_reversed
    return TopicSeries(stamps_ns=stamps, rows=series.rows[keep])


def load_run(bag_dir: str | Path, *, vectorized: bool = True) -> RunData:
    """Decode a bag into per-tick arrays on the stamps that every required topic has.

    One pass over the bag (:func:`mm_bringup.analysis.columns.read_topics`); each topic decoded by
    :func:`decode_topic` (`vectorized`: see there). Of two messages of one topic with the same
    header stamp, the later one in the bag counts.
    """
    bag_dir = Path(bag_dir)
    info = bag_info(bag_dir)
    read = read_topics(bag_dir, topics=[*DECODERS, T.DIAGNOSTICS.name])
    series: dict[str, TopicSeries] = {}
    for name in DECODERS:
        if name in read and len(read[name]):
            try:
                series[name] = _last_per_stamp(decode_topic(read[name], vectorized=vectorized))
            except AnalysisError as exc:
                raise AnalysisError(f"{bag_dir}: {exc}") from exc
    if T.GROUND_TRUTH_ODOM.name not in series:
        raise AnalysisError(f"{bag_dir}: no {T.GROUND_TRUTH_ODOM.name} messages; not a bag of this graph")
    required = (T.GROUND_TRUTH_ODOM.name, T.ODOM.name, T.JOINT_STATES.name, T.REFERENCE_PLATFORM.name,
                T.REFERENCE_ARM.name)
    for name in required:
        if name not in series:
            raise AnalysisError(f"{bag_dir}: topic {name} is missing or empty; the analysis needs {required}")
    stamps = series[required[0]].stamps_ns
    for name in required[1:]:
        stamps = np.intersect1d(stamps, series[name].stamps_ns, assume_unique=True)
    if not stamps.size:
        raise AnalysisError(f"{bag_dir}: the topics {required} share no stamp")

    def column(name: str) -> Array:
        """The topic's rows on `stamps`; NaN where it has no message."""
        width = DECODERS[name][1]
        out = np.full((len(stamps), width), math.nan)
        if name in series:
            s = series[name]
            where = np.minimum(np.searchsorted(s.stamps_ns, stamps), len(s.stamps_ns) - 1)
            found = s.stamps_ns[where] == stamps
            out[found] = s.rows[where[found]]
        return out

    return RunData(
        t=stamps.astype(float) * 1e-9,
        gt_odom=column(T.GROUND_TRUTH_ODOM.name),
        odom=column(T.ODOM.name),
        gt_joints=column(T.GROUND_TRUTH_JOINT_STATES.name),
        joints=column(T.JOINT_STATES.name),
        ref_platform=column(T.REFERENCE_PLATFORM.name),
        ref_arm=column(T.REFERENCE_ARM.name),
        V_des=column(T.PLATFORM_DESIRED_VELOCITY.name),
        ee_des=column(T.REFERENCE_END_EFFECTOR.name),
        wheel_effort=column(T.WHEEL_EFFORT.name),
        arm_effort=column(T.ARM_EFFORT.name),
        counts=dict(info.counts),
        info={},
        gain_changes=gain_changes(read[T.DIAGNOSTICS.name]) if T.DIAGNOSTICS.name in read else [],
    )


def format_gain_change(change: Mapping[str, Any]) -> str:
    """One gain change as a line: ``t = 1.234 s  platform_controller  kx: 1.5 -> 2.0``."""
    return f"t = {change['t_s']:.4f} s  {change['node']}  {change['name']}: {change['old']} -> {change['new']}"


def tracking_errors(run: RunData, *, true: bool) -> Array:
    """Per-tick errors [x_r - x, y_r - y, phi_r - phi, q1_des - q1, q2_des - q2, q3_des - q3] (N x 6) [m, rad]."""
    q = run.q(true=true)
    e = np.empty_like(q)
    e[:, :2] = run.ref_platform[:, :2] - q[:, :2]
    e[:, 2] = wrap_angle(run.ref_platform[:, 2] - q[:, 2])
    e[:, 3:] = run.ref_arm[:, :3] - q[:, 3:]
    return e


def _rms(x: Array) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def _table(errors: Array, arm_mask: Array, reducer) -> dict[str, float]:  # noqa: ANN001
    deg = 180.0 / math.pi
    return {
        "x_m": reducer(errors[:, 0]), "y_m": reducer(errors[:, 1]), "phi_rad": reducer(errors[:, 2]),
        "q1_deg": reducer(errors[arm_mask, 3]) * deg, "q2_deg": reducer(errors[arm_mask, 4]) * deg,
        "q3_deg": reducer(errors[arm_mask, 5]) * deg,
    }


def _quadratic_forms(a: Array, A: Array) -> Array:
    """0.5 a_k^T A_k a_k for each k (a: n x m, A: n x m x m), in the order ``0.5 * a @ A @ a`` computes it."""
    return ((0.5 * a)[:, None, :] @ A @ a[:, :, None])[:, 0, 0]


def _projections(model: Any, phi: Array, params: RobotParams) -> tuple[Array, Array]:
    """P (n x 8 x 6, :meth:`mm_description.dynamics.Model.projections_at`) and S (n x 3 x 2, :func:`kinematics.S`)
    at each heading `phi` [rad], all ticks at once.

    Each entry of S is made by the same float operations, in the same order, as that function makes it for one
    tick (cosine and sine by ``math``, as there), so each value is bit for bit the same.
    """
    c = np.fromiter(map(math.cos, phi.tolist()), dtype=float, count=len(phi))
    s = np.fromiter(map(math.sin, phi.tolist()), dtype=float, count=len(phi))
    S = np.zeros((len(phi), 3, 2))
    S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1], S[:, 2, 1] = c, -params.d * s, s, params.d * c, 1.0
    return model.projections_at(phi), S


#: Seconds by which a tick's stamp may precede a gain change's and still count as computed with the new value
#: (both are the same nanosecond stamp, converted to seconds along two paths).
_STAMP_TOLERANCE_S = 1e-9


def lyapunov_gain(controller: str, gains_file: str | None = None, gains: Any = None) -> tuple[Array, str] | None:
    """K of eq. 22 [1/s] (3 x 3) of a run of `controller` and the node whose live changes of it count (the one
    writing the joint efforts), when the controller's registry entry says the paper's V3 applies; else None.

    K from `gains` (validated, by node) or the params file `gains_file` (None: the controller's own); None too
    for a controller this installation does not register (a bag analysed elsewhere)."""
    from mm_control.controller import JOINT_EFFORT  # noqa: PLC0415
    from mm_control.registry import controllers, load_controller_gains  # noqa: PLC0415

    spec = controllers().get(controller)
    if spec is None or spec.lyapunov_K is None:
        return None
    node = next(n.name for n in spec.nodes if JOINT_EFFORT in n.writes)
    values = gains if gains is not None else load_controller_gains(spec, gains_file)
    return np.asarray(values[node][spec.lyapunov_K], dtype=float), node


def arm_K_segments(run: RunData, K: Array, node: str | None = None) -> list[tuple[int, Array]]:
    """The arm's K of eq. 22 in force along the run: (first tick, K [1/s], 3 x 3) per stretch, starting with the
    given `K` (the gains file's) and changing at each change of K on `node` (None: any node) the run recorded."""
    segments = [(0, np.asarray(K, dtype=float))]
    for change in run.gain_changes:
        if (node is None or change["node"] == node) and change["name"] == "K":
            first = int(np.searchsorted(run.t, float(change["t_s"]) - _STAMP_TOLERANCE_S))
            segments.append((first, check_gain("K", change["new"])))
    return segments


def lyapunov_series(run: RunData, *, K: Array, params: RobotParams = PAPER, armature: bool = True,
                    K_node: str | None = None) -> dict[str, Array]:
    """V1, V2, V3 of eq. 38-39 along the run [J], recomputed from the recorded truth (needs V_des).

    z = V - V_des (eq. 20), r = e_dot + K e (eq. 22) with e = q_r_des - q_r; x = [S z; -r] (eq. 38);
    V1 = 1/2 z^T M11_bar z, V2 = 1/2 r^T M22 r, V3 = 1/2 x^T M x. NaN at ticks without z or r.
    `K`: the arm's gain at the start [1/s]; each live change of it on node `K_node` the run recorded applies from
    its tick on (:func:`arm_K_segments`).

    M(q) = P^T M8 P per tick, as :meth:`mm_description.dynamics.Model.terms` computes it (M8:
    Pinocchio's CRBA, P: :meth:`~mm_description.dynamics.Model.projection`); the products of all
    ticks are then taken at once with numpy's stacked matmul, which makes the same BLAS call per
    tick as the 2-D product, so each value is bit for bit the per-tick one (a test checks it).
    M does not depend on velocities, so C and G are not computed.
    """
    import pinocchio as pin  # noqa: PLC0415 - Pinocchio only when asked for

    from mm_description.dynamics import Model  # noqa: PLC0415

    model = Model(params, armature=armature)
    q = run.q(true=True)
    V = run.gt_odom[:, 3:5]
    z = V - run.V_des[:, 3:5]
    e = run.ref_arm[:, :3] - q[:, 3:]
    e_dot = run.ref_arm[:, 3:6] - run.q_r_dot(true=True)
    r = np.empty_like(e)
    segments = arm_K_segments(run, K, K_node)
    for (first, K_seg), (stop, _) in zip(segments, [*segments[1:], (len(e), None)]):
        r[first:stop] = e_dot[first:stop] + e[first:stop] @ K_seg.T
    ticks = np.flatnonzero(np.isfinite(z).all(axis=1) & np.isfinite(r).all(axis=1))
    n_v = model.pin_model.nv
    M8 = np.empty((len(ticks), n_v, n_v))
    for j, k in enumerate(ticks):
        M8[j] = pin.crba(model.pin_model, model.pin_data, model.pin_q(q[k]))
    P, S = _projections(model, q[ticks, 2], params)
    M = P.transpose(0, 2, 1) @ (M8 @ P)
    M11_bar = S.transpose(0, 2, 1) @ M[:, :3, :3] @ S
    z_k, r_k = z[ticks], r[ticks]
    x = np.concatenate([(S @ z_k[:, :, None])[:, :, 0], -r_k], axis=1)
    out = {name: np.full(len(run.t), math.nan) for name in ("V1", "V2", "V3")}
    out["V1"][ticks] = _quadratic_forms(z_k, M11_bar)
    out["V2"][ticks] = _quadratic_forms(r_k, M[:, 3:, 3:])
    out["V3"][ticks] = _quadratic_forms(x, M)
    return out


def compute_metrics(run: RunData, *, info: Mapping[str, Any] | None = None,
                    V3: Array | None = None) -> dict[str, Any]:
    """metrics.json content: the run's RMSE tables (truth and measured), maxima, windows, counts, and the gain
    changes when there are any (`gain_changes`: :func:`gain_changes`)."""
    info = {**run.info, **(info or {})}
    t0, t1 = float(run.t[0]), float(run.t[-1])
    arm_start = t0 + (1.0 - ARM_WINDOW_FRACTION) * (t1 - t0)
    arm_mask = run.t >= arm_start
    e_true, e_meas = tracking_errors(run, true=True), tracking_errors(run, true=False)
    out: dict[str, Any] = {
        "controller": info.get("controller", "unknown"),
        "trajectory": info.get("trajectory", "unknown"),
        "hardware": info.get("hardware", "unknown"),
        "plant": info.get("plant", "unknown"),
        "duration_s": t1 - t0,
        "ticks": len(run.t),
        "rmse_true": _table(e_true, arm_mask, _rms),
        "rmse_measured": _table(e_meas, arm_mask, _rms),
        "max_abs_true": _table(e_true, np.ones_like(arm_mask), lambda x: float(np.nanmax(np.abs(x)))),
        "window": {"platform_s": [t0, t1], "arm_s": [arm_start, t1]},
        "arm_truth_source": "ground_truth" if run.has_ground_truth_joints else "sensors",
        "messages": dict(run.counts),
    }
    if run.gain_changes:
        out["gain_changes"] = [dict(c) for c in run.gain_changes]
    for key in ("robot", "model"):  # the simulated robot and the controllers' model, as the run recorded them
        if key in info:
            out[key] = dict(info[key])
    if V3 is not None and np.isfinite(V3).any():
        finite = V3[np.isfinite(V3)]
        out["lyapunov"] = {"V3_start": float(finite[0]), "V3_end": float(finite[-1]),
                           "V3_max_increase": float(max(0.0, np.max(np.diff(finite))) if finite.size > 1 else 0.0)}
    return out


def write_metrics(metrics: Mapping[str, Any], path: Path) -> None:
    path.write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def format_table(columns: Mapping[str, Mapping[str, float]], *, title: str = "RMSE",
                 marks: Mapping[str, str] | None = None) -> str:
    """A Table II / III style text table: one row per metric key, one column per run; `marks` adds a text
    after the rows it names (e.g. ``uncovered``'s metrics)."""
    names = list(columns)
    width = max(12, *(len(n) for n in names))
    lines = [f"{title:<10s}" + "".join(f"{n:>{width + 2}s}" for n in names)]
    for key in METRIC_KEYS:
        mark = f"  {marks[key]}" if marks and key in marks else ""
        lines.append(f"{key:<10s}" + "".join(f"{columns[n].get(key, math.nan):>{width + 2}.4f}" for n in names)
                     + mark)
    return "\n".join(lines)


def paper_marks(metrics: Mapping[str, Any]) -> tuple[dict[str, str], str]:
    """For a run's metrics.json: the row marks of :func:`format_table` and the line saying why (empty if none)."""
    missing = uncovered(float(metrics["duration_s"]))
    return {k: "(paper's window not covered)" for k in missing}, uncovered_note(missing)


def write_report(metrics: Mapping[str, Any], path: Path, *, figures: Iterable[Path] = (),
                 notes: Iterable[str] = ()) -> None:
    """report.md: the run's tables beside the paper's, and links to the figures; `notes` (the run's checks: the
    real-time verdict, a divergence) after the title."""
    controller = str(metrics.get("controller", "unknown"))
    paper = PAPER_RMSE.get(controller, {})
    cols = {"true": metrics["rmse_true"], "measured": metrics["rmse_measured"]}
    if paper:
        cols[f"paper ({controller})"] = paper
    marks, note = paper_marks(metrics) if paper else ({}, "")
    lines = [
        f"# Run report: {controller}, trajectory {metrics.get('trajectory')}, hardware {metrics.get('hardware')}",
        "",
        *(line for note in notes for line in (note, "")),
        f"Duration {metrics['duration_s']:.3f} s, {metrics['ticks']} control ticks. Platform errors over the "
        f"whole run (Table II); joint errors over the steady-state window {metrics['window']['arm_s'][0]:.1f}–"
        f"{metrics['window']['arm_s'][1]:.1f} s (Table III). 'true' uses physics truth, 'measured' what the "
        f"controllers saw (arm truth source: {metrics.get('arm_truth_source')}).",
        "",
        "```",
        format_table(cols, marks=marks),
        "```",
        *([note] if note else []),
        "",
        "Largest absolute errors over the whole run (truth):",
        "",
        "```",
        format_table({"max |e|": metrics["max_abs_true"]}, title="max"),
        "```",
    ]
    if "lyapunov" in metrics:
        ly = metrics["lyapunov"]
        lines += ["", f"Lyapunov V3 (eq. 38): start {ly['V3_start']:.4g}, end {ly['V3_end']:.4g}, "
                      f"largest increase between ticks {ly['V3_max_increase']:.3g}."]
    if metrics.get("gain_changes"):
        lines += ["", "Gain changes during the run (time of the first tick with the new value, node, gain: "
                      "old -> new):", "", "```", *(format_gain_change(c) for c in metrics["gain_changes"]), "```"]
    figs = list(figures)
    if figs:
        lines += ["", "## Figures", ""] + [f"![{f.stem}](figures/{f.name})" for f in figs]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
