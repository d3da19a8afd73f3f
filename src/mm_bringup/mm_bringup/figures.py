"""The paper's figures from a recorded run (matplotlib's object API, Agg, PNG; no pyplot state).

Decentralized runs: Fig. 5 (platform path), 6 (end-effector path), 7-8 (platform tracking and
errors), 9-10 (joint tracking and errors, with the steady-state zoom). Computed-torque runs: the
same content under the paper's Fig. 11 (platform) and Fig. 12 (arm) names. Plus the Lyapunov
values over time when the bag has the desired velocity.

A 40 s run at 500 Hz has 20 000 samples per curve, far more than the 500-odd pixel columns of an
axes: each curve is drawn through :func:`thin`, which keeps, of every run of consecutive samples,
the first, the last and the extremes of each coordinate (the "M4" rule of line rasterization), so
the drawn line covers the same pixels while the legend placement and the renderer see a tenth of
the points.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from mm_bringup.analysis import RunData, tracking_errors
from mm_description import kinematics as kin
from mm_description.params import PAPER, RobotParams

REAL, DESIRED = "tab:blue", "tab:green"  # the paper's colours: blue real, green desired
#: Resolution of every figure [dots per inch]. Figures are made at it, so that the layout pass and
#: the PNG share one renderer and its text-size cache.
DPI = 110
#: zlib level of the PNGs: the same pixels as the default 6, written several times faster.
PNG_COMPRESS_LEVEL = 1
#: Runs of samples per curve kept by :func:`thin`: about two per pixel column of the widest axes.
THIN_BUCKETS = 1200


def thin_indices(*coords: np.ndarray, buckets: int = THIN_BUCKETS) -> np.ndarray:
    """Indices of the samples to draw of a curve with coordinates `coords` (each (n,)), in order.

    The n samples are cut into `buckets` runs of consecutive samples; of each run the first, the
    last, and those where a coordinate is smallest or largest are kept (a NaN counts as an
    extreme, so gaps stay gaps). A curve of at most 4 * `buckets` samples is kept whole.
    """
    n = len(coords[0])
    if n <= 4 * buckets:
        return np.arange(n)
    size = -(-n // buckets)  # samples per run, rounded up; the last run may be shorter
    starts = np.arange(0, n, size)
    keep = [starts, np.minimum(starts + size, n) - 1]
    full = (n // size) * size
    for c in coords:
        c = np.asarray(c, dtype=float)
        runs = c[:full].reshape(-1, size)
        offsets = np.arange(0, full, size)
        keep += [offsets + runs.argmin(axis=1), offsets + runs.argmax(axis=1)]
        if full < n:
            tail = c[full:]
            keep += [np.array([full + tail.argmin(), full + tail.argmax()])]
    return np.unique(np.concatenate(keep))


def thin(*coords: np.ndarray, buckets: int = THIN_BUCKETS) -> tuple[np.ndarray, ...]:
    """`coords` at :func:`thin_indices`: the points of the curve worth drawing."""
    keep = thin_indices(*coords, buckets=buckets)
    return tuple(np.asarray(c)[keep] for c in coords)


def _save(fig: Figure, path: Path) -> Path:
    """Lay out, write `path` as PNG at the figure's own resolution (:data:`DPI`), close.

    `tight_layout` leaves a placeholder layout engine on the figure, for which `savefig` would draw
    the whole figure once more before drawing it into the file; the layout is done, so it is removed.
    """
    fig.tight_layout()
    fig.set_layout_engine("none")
    fig.savefig(path, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})  # Agg, chosen by the file name
    return path


def write_figures(run: RunData, out_dir: Path, *, controller: str, arm_window_s: tuple[float, float],
                  params: RobotParams = PAPER, lyapunov: dict[str, np.ndarray] | None = None) -> list[Path]:
    """Write the figures into `out_dir`; return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    ct = controller == "computed_torque"
    t = run.t
    q = run.q(true=True)
    e = tracking_errors(run, true=True)
    paths: list[Path] = []

    fig = Figure(figsize=(6, 3.5), dpi=DPI)
    ax = fig.subplots()
    ax.plot(*thin(run.ref_platform[:, 0], run.ref_platform[:, 1]), color=DESIRED, label="desired trajectory")
    ax.plot(*thin(q[:, 0], q[:, 1]), color=REAL, label="real trajectory", linestyle="--")
    ax.set(xlabel="x (m)", ylabel="y (m)", title=f"{controller}: platform in the (X, Y) plane")
    ax.axis("equal")
    ax.legend()
    paths.append(_save(fig, out_dir / ("fig11_platform_path.png" if ct else "fig05_platform_path.png")))

    # the end effector at the samples that thin the whole-body path q (it is a smooth function of q)
    ee_real = np.array([kin.end_effector(q[k], params) for k in thin_indices(*q.T, buckets=THIN_BUCKETS // 4)])
    fig = Figure(figsize=(6, 4.5), dpi=DPI)
    ax3 = fig.add_subplot(projection="3d")
    ax3.plot(*thin(run.ee_des[:, 0], run.ee_des[:, 1], run.ee_des[:, 2]), color=DESIRED, label="Desired")
    ax3.plot(ee_real[:, 0], ee_real[:, 1], ee_real[:, 2], color=REAL, label="Real")
    ax3.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=f"{controller}: end effector in the workspace")
    ax3.legend()
    paths.append(_save(fig, out_dir / ("fig12_end_effector_path.png" if ct else "fig06_end_effector_path.png")))

    labels = ("x-position (m)", "y-position (m)", "phi-position (rad)")
    fig = Figure(figsize=(10 if ct else 6, 7), dpi=DPI)
    axes = fig.subplots(3, 2 if ct else 1, squeeze=False)
    for i in range(3):
        axes[i, 0].plot(*thin(t, run.ref_platform[:, i]), color=DESIRED, label="Desired")
        axes[i, 0].plot(*thin(t, q[:, i]), color=REAL, label="Real", linestyle="--")
        axes[i, 0].set(ylabel=labels[i])
        axes[i, 0].legend(loc="best")
    axes[-1, 0].set(xlabel="time (sec)")
    if ct:
        for i, name in enumerate(("error-x (m)", "error-y (m)", "error phi (rad)")):
            axes[i, 1].plot(*thin(t, e[:, i]), color=REAL)
            axes[i, 1].set(ylabel=name)
        axes[-1, 1].set(xlabel="time (sec)")
        paths.append(_save(fig, out_dir / "fig11_platform_tracking_and_errors.png"))
    else:
        paths.append(_save(fig, out_dir / "fig07_platform_tracking.png"))
        fig = Figure(figsize=(6, 7), dpi=DPI)
        axes1 = fig.subplots(3, 1)
        for i, name in enumerate(("error-x (m)", "error-y (m)", "error phi (rad)")):
            axes1[i].plot(*thin(t, e[:, i]), color=REAL)
            axes1[i].set(ylabel=name)
        axes1[-1].set(xlabel="time (sec)")
        paths.append(_save(fig, out_dir / "fig08_platform_errors.png"))

    deg = 180.0 / np.pi
    window = (t >= arm_window_s[0]) & (t <= arm_window_s[1])
    fig = Figure(figsize=(10 if ct else 6, 7), dpi=DPI)
    axes = fig.subplots(3, 2 if ct else 1, squeeze=False)
    for i in range(3):
        axes[i, 0].plot(*thin(t, run.ref_arm[:, i] * deg), color=DESIRED, label="Desired")
        axes[i, 0].plot(*thin(t, q[:, 3 + i] * deg), color=REAL, label="Real", linestyle="--")
        axes[i, 0].set(ylabel=f"q{i + 1} (deg)")
        axes[i, 0].legend(loc="best")
    axes[-1, 0].set(xlabel="time (sec)")
    err_axes = axes[:, 1] if ct else None
    if not ct:
        paths.append(_save(fig, out_dir / "fig09_joint_tracking.png"))
        fig = Figure(figsize=(6, 7), dpi=DPI)
        err_fig_axes = fig.subplots(3, 1)
        err_axes = err_fig_axes
    for i in range(3):
        ax = err_axes[i]
        ax.plot(*thin(t, e[:, 3 + i] * deg), color=REAL)
        ax.set(ylabel=f"error-q{i + 1} (deg)")
        inset = ax.inset_axes([0.55, 0.5, 0.42, 0.45])
        inset.plot(*thin(t[window], e[window, 3 + i] * deg), color=REAL)
        inset.set_title("steady state", fontsize=7)
        inset.tick_params(labelsize=6)
    err_axes[-1].set(xlabel="time (sec)")
    paths.append(_save(fig, out_dir / ("fig12_joint_tracking_and_errors.png" if ct else "fig10_joint_errors.png")))

    if lyapunov is not None and np.isfinite(lyapunov["V3"]).any():
        fig = Figure(figsize=(6, 3.5), dpi=DPI)
        ax = fig.subplots()
        for name, values in lyapunov.items():
            ax.semilogy(*thin(t, np.maximum(values, 1e-16)), label=name)
        ax.set(xlabel="time (sec)", ylabel="value (J)", title="Lyapunov functions (eq. 38-39)")
        ax.legend()
        paths.append(_save(fig, out_dir / "lyapunov.png"))
    return paths
