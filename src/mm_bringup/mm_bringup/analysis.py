"""Bag analysis: the paper's Tables II-III (RMSE) and Figs. 5-12 from any bag of this graph.

Works with no simulation running. Messages are decoded with the `rosbags` type store (an
independent CDR implementation, no ROS import); every per-tick topic is aligned on its header
stamp t_k. Errors follow the paper: platform errors x_r - x, y_r - y, phi_r - phi in `odom` over the
whole run (Table II, Figs. 7-8), joint errors q_r_des - q over the steady-state window (Table III,
Figs. 9-10, and their zooms).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from mm_bringup.bag import bag_info, read_messages
from mm_description import kinematics as kin
from mm_description import topics as T
from mm_description.errors import MmError
from mm_description.params import PAPER, RobotParams

Array = NDArray[np.float64]

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: Steady-state window of the arm errors (Table III), as a fraction of the run: its second half.
#: The paper zooms on 28-32 s of a 40 s run and calls it the steady-state stage.
ARM_WINDOW_FRACTION = 0.5

#: The paper's published RMSE (Tables II and III), the reference column of `mm compare`.
PAPER_RMSE: dict[str, dict[str, float]] = {
    "decentralized": {"x_m": 0.0096, "y_m": 0.0027, "phi_rad": 0.0112,
                      "q1_deg": 0.3416, "q2_deg": 0.4963, "q3_deg": 0.574},
    "computed_torque": {"x_m": 0.0127, "y_m": 0.0331, "phi_rad": 0.0361,
                        "q1_deg": 0.7498, "q2_deg": 0.8393, "q3_deg": 0.9379},
}
METRIC_KEYS = ("x_m", "y_m", "phi_rad", "q1_deg", "q2_deg", "q3_deg")


class AnalysisError(MmError, ValueError):
    """The bag lacks what the analysis needs (a topic, or any common stamp)."""


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _yaw(qz: float, qw: float, qx: float = 0.0, qy: float = 0.0) -> float:
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _odom(msg: Any) -> list[float]:
    p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return [p.x, p.y, _yaw(o.z, o.w, o.x, o.y), tw.linear.x, tw.angular.z]


def _joints(names: Iterable[str]):  # noqa: ANN202 - returns a decoder
    wanted = tuple(names)

    def decode(msg: Any) -> list[float]:
        index = {n: i for i, n in enumerate(msg.name)}
        pos, vel, eff = msg.position, msg.velocity, msg.effort
        out = []
        for n in wanted:
            i = index[n]
            out += [pos[i] if len(pos) > i else math.nan, vel[i] if len(vel) > i else math.nan,
                    eff[i] if len(eff) > i else math.nan]
        return out

    return decode


def _effort(msg: Any) -> list[float]:
    return [float(v) for v in msg.effort]


def _multidof(msg: Any) -> list[float]:
    pt = msg.points[0]
    tr, ve, ac = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
    r = tr.rotation
    return [tr.translation.x, tr.translation.y, _yaw(r.z, r.w, r.x, r.y),
            ve.linear.x, ve.angular.z, ac.linear.x, ac.angular.z]


def _arm_ref(msg: Any) -> list[float]:
    pt = msg.points[0]
    return [*pt.positions, *pt.velocities, *pt.accelerations]


def _point(msg: Any) -> list[float]:
    return [msg.point.x, msg.point.y, msg.point.z]


_DECODERS = {
    T.GROUND_TRUTH_ODOM.name: _odom,
    T.ODOM.name: _odom,
    T.JOINT_STATES.name: _joints(T.WHEEL_JOINTS + T.ARM_JOINTS),
    T.GROUND_TRUTH_JOINT_STATES.name: _joints(T.WHEEL_JOINTS + T.ARM_JOINTS),
    T.REFERENCE_PLATFORM.name: _multidof,
    T.REFERENCE_ARM.name: _arm_ref,
    T.REFERENCE_END_EFFECTOR.name: _point,
    T.PLATFORM_DESIRED_VELOCITY.name: _multidof,
    T.WHEEL_EFFORT.name: _effort,
    T.ARM_EFFORT.name: _effort,
}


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


def load_run(bag_dir: str | Path) -> RunData:
    """Decode a bag into per-tick arrays aligned on the stamps of `/ground_truth/odom`."""
    bag_dir = Path(bag_dir)
    series: dict[str, dict[int, list[float]]] = {name: {} for name in _DECODERS}
    types = {}
    for topic, type_name, _log_ns, data in read_messages(bag_dir, topics=list(_DECODERS)):
        msg = _TYPESTORE.deserialize_cdr(data, type_name)
        types[topic] = type_name
        stamp = _stamp_ns(msg.header)
        try:
            series[topic][stamp] = _DECODERS[topic](msg)
        except (KeyError, IndexError) as exc:
            raise AnalysisError(f"{bag_dir}: malformed {topic} message at stamp {stamp} ns: {exc!r}") from exc
    if not series[T.GROUND_TRUTH_ODOM.name]:
        raise AnalysisError(f"{bag_dir}: no {T.GROUND_TRUTH_ODOM.name} messages; not a bag of this graph")
    required = (T.GROUND_TRUTH_ODOM.name, T.ODOM.name, T.JOINT_STATES.name, T.REFERENCE_PLATFORM.name,
                T.REFERENCE_ARM.name)
    for name in required:
        if not series[name]:
            raise AnalysisError(f"{bag_dir}: topic {name} is missing or empty; the analysis needs {required}")
    stamps = sorted(set.intersection(*(set(series[n]) for n in required)))
    if not stamps:
        raise AnalysisError(f"{bag_dir}: the topics {required} share no stamp")

    def column(name: str, width: int) -> Array:
        rows = series[name]
        nan = [math.nan] * width
        return np.array([rows.get(s, nan) for s in stamps], dtype=float).reshape(len(stamps), width)

    info = bag_info(bag_dir)
    return RunData(
        t=np.array(stamps, dtype=float) * 1e-9,
        gt_odom=column(T.GROUND_TRUTH_ODOM.name, 5),
        odom=column(T.ODOM.name, 5),
        gt_joints=column(T.GROUND_TRUTH_JOINT_STATES.name, 15),
        joints=column(T.JOINT_STATES.name, 15),
        ref_platform=column(T.REFERENCE_PLATFORM.name, 7),
        ref_arm=column(T.REFERENCE_ARM.name, 9),
        V_des=column(T.PLATFORM_DESIRED_VELOCITY.name, 7),
        ee_des=column(T.REFERENCE_END_EFFECTOR.name, 3),
        wheel_effort=column(T.WHEEL_EFFORT.name, 2),
        arm_effort=column(T.ARM_EFFORT.name, 3),
        counts=dict(info.counts) if hasattr(info, "counts") else {},
        info=dict(getattr(info, "custom_data", {}) or {}),
    )


def wrap_angle(a: Array) -> Array:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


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


def lyapunov_series(run: RunData, *, K: Array, params: RobotParams = PAPER, armature: bool = True) -> dict[str, Array]:
    """V1, V2, V3 of eq. 38-39 along the run, recomputed from the recorded truth (needs V_des).

    z = V - V_des (eq. 20), r = e_dot + K e (eq. 22) with e = q_r_des - q_r.
    """
    from mm_description.dynamics import Model  # Pinocchio: only when asked for

    model = Model(params, armature=armature)
    q = run.q(true=True)
    V = run.gt_odom[:, 3:5]
    z = V - run.V_des[:, 3:5]
    e = run.ref_arm[:, :3] - q[:, 3:]
    e_dot = run.ref_arm[:, 3:6] - run.q_r_dot(true=True)
    r = e_dot + e @ np.asarray(K).T
    V1, V2, V3 = (np.full(len(run.t), math.nan) for _ in range(3))
    for k in range(len(run.t)):
        if not (np.isfinite(z[k]).all() and np.isfinite(r[k]).all()):
            continue
        q_dot = np.concatenate([kin.S(q[k, 2], params.d) @ V[k], run.q_r_dot(true=True)[k]])
        t = model.terms(q[k], q_dot)
        x = np.concatenate([t.S @ z[k], -r[k]])
        V1[k] = 0.5 * z[k] @ t.M11_bar @ z[k]
        V2[k] = 0.5 * r[k] @ t.M22 @ r[k]
        V3[k] = 0.5 * x @ t.M @ x
    return {"V1": V1, "V2": V2, "V3": V3}


def compute_metrics(run: RunData, *, info: Mapping[str, Any] | None = None,
                    V3: Array | None = None) -> dict[str, Any]:
    """metrics.json content: the run's RMSE tables (truth and measured), maxima, windows, counts."""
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
    if V3 is not None and np.isfinite(V3).any():
        finite = V3[np.isfinite(V3)]
        out["lyapunov"] = {"V3_start": float(finite[0]), "V3_end": float(finite[-1]),
                           "V3_max_increase": float(max(0.0, np.max(np.diff(finite))) if finite.size > 1 else 0.0)}
    return out


def write_metrics(metrics: Mapping[str, Any], path: Path) -> None:
    path.write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def format_table(columns: Mapping[str, Mapping[str, float]], *, title: str = "RMSE") -> str:
    """A Table II / III style text table: one row per metric key, one column per run."""
    names = list(columns)
    width = max(12, *(len(n) for n in names))
    lines = [f"{title:<10s}" + "".join(f"{n:>{width + 2}s}" for n in names)]
    for key in METRIC_KEYS:
        lines.append(f"{key:<10s}" + "".join(f"{columns[n].get(key, math.nan):>{width + 2}.4f}" for n in names))
    return "\n".join(lines)


def write_report(metrics: Mapping[str, Any], path: Path, *, figures: Iterable[Path] = ()) -> None:
    """report.md: the run's tables beside the paper's, and links to the figures."""
    controller = str(metrics.get("controller", "unknown"))
    paper = PAPER_RMSE.get(controller, {})
    cols = {"true": metrics["rmse_true"], "measured": metrics["rmse_measured"]}
    if paper:
        cols[f"paper ({controller})"] = paper
    lines = [
        f"# Run report: {controller}, trajectory {metrics.get('trajectory')}, hardware {metrics.get('hardware')}",
        "",
        f"Duration {metrics['duration_s']:.3f} s, {metrics['ticks']} control ticks. Platform errors over the "
        f"whole run (Table II); joint errors over the steady-state window {metrics['window']['arm_s'][0]:.1f}–"
        f"{metrics['window']['arm_s'][1]:.1f} s (Table III). 'true' uses physics truth, 'measured' what the "
        f"controllers saw (arm truth source: {metrics.get('arm_truth_source')}).",
        "",
        "```",
        format_table(cols),
        "```",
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
    figs = list(figures)
    if figs:
        lines += ["", "## Figures", ""] + [f"![{f.stem}](figures/{f.name})" for f in figs]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
