"""The paper's figures from a recorded run (matplotlib, Agg backend, PNG).

Decentralized runs: Fig. 5 (platform path), 6 (end-effector path), 7-8 (platform tracking and
errors), 9-10 (joint tracking and errors, with the steady-state zoom). Computed-torque runs: the
same content under the paper's Fig. 11 (platform) and Fig. 12 (arm) names. Plus the Lyapunov
values over time when the bag has the desired velocity.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mm_bringup.analysis import RunData, tracking_errors  # noqa: E402
from mm_description import kinematics as kin  # noqa: E402
from mm_description.params import PAPER, RobotParams  # noqa: E402

REAL, DESIRED = "tab:blue", "tab:green"  # the paper's colours: blue real, green desired


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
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

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(run.ref_platform[:, 0], run.ref_platform[:, 1], color=DESIRED, label="desired trajectory")
    ax.plot(q[:, 0], q[:, 1], color=REAL, label="real trajectory", linestyle="--")
    ax.set(xlabel="x (m)", ylabel="y (m)", title=f"{controller}: platform in the (X, Y) plane")
    ax.axis("equal")
    ax.legend()
    paths.append(_save(fig, out_dir / ("fig11_platform_path.png" if ct else "fig05_platform_path.png")))

    ee_real = np.array([kin.end_effector(row, params) for row in q])
    fig = plt.figure(figsize=(6, 4.5))
    ax3 = fig.add_subplot(projection="3d")
    ax3.plot(run.ee_des[:, 0], run.ee_des[:, 1], run.ee_des[:, 2], color=DESIRED, label="Desired")
    ax3.plot(ee_real[:, 0], ee_real[:, 1], ee_real[:, 2], color=REAL, label="Real")
    ax3.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=f"{controller}: end effector in the workspace")
    ax3.legend()
    paths.append(_save(fig, out_dir / ("fig12_end_effector_path.png" if ct else "fig06_end_effector_path.png")))

    labels = ("x-position (m)", "y-position (m)", "phi-position (rad)")
    fig, axes = plt.subplots(3, 2 if ct else 1, figsize=(10 if ct else 6, 7), squeeze=False)
    for i in range(3):
        axes[i, 0].plot(t, run.ref_platform[:, i], color=DESIRED, label="Desired")
        axes[i, 0].plot(t, q[:, i], color=REAL, label="Real", linestyle="--")
        axes[i, 0].set(ylabel=labels[i])
        axes[i, 0].legend(loc="best")
    axes[-1, 0].set(xlabel="time (sec)")
    if ct:
        for i, name in enumerate(("error-x (m)", "error-y (m)", "error phi (rad)")):
            axes[i, 1].plot(t, e[:, i], color=REAL)
            axes[i, 1].set(ylabel=name)
        axes[-1, 1].set(xlabel="time (sec)")
        paths.append(_save(fig, out_dir / "fig11_platform_tracking_and_errors.png"))
    else:
        paths.append(_save(fig, out_dir / "fig07_platform_tracking.png"))
        fig, axes1 = plt.subplots(3, 1, figsize=(6, 7))
        for i, name in enumerate(("error-x (m)", "error-y (m)", "error phi (rad)")):
            axes1[i].plot(t, e[:, i], color=REAL)
            axes1[i].set(ylabel=name)
        axes1[-1].set(xlabel="time (sec)")
        paths.append(_save(fig, out_dir / "fig08_platform_errors.png"))

    deg = 180.0 / np.pi
    window = (t >= arm_window_s[0]) & (t <= arm_window_s[1])
    fig, axes = plt.subplots(3, 2 if ct else 1, figsize=(10 if ct else 6, 7), squeeze=False)
    for i in range(3):
        axes[i, 0].plot(t, run.ref_arm[:, i] * deg, color=DESIRED, label="Desired")
        axes[i, 0].plot(t, q[:, 3 + i] * deg, color=REAL, label="Real", linestyle="--")
        axes[i, 0].set(ylabel=f"q{i + 1} (deg)")
        axes[i, 0].legend(loc="best")
    axes[-1, 0].set(xlabel="time (sec)")
    err_axes = axes[:, 1] if ct else None
    if not ct:
        paths.append(_save(fig, out_dir / "fig09_joint_tracking.png"))
        fig, err_fig_axes = plt.subplots(3, 1, figsize=(6, 7))
        err_axes = err_fig_axes
    for i in range(3):
        ax = err_axes[i]
        ax.plot(t, e[:, 3 + i] * deg, color=REAL)
        ax.set(ylabel=f"error-q{i + 1} (deg)")
        inset = ax.inset_axes([0.55, 0.5, 0.42, 0.45])
        inset.plot(t[window], e[window, 3 + i] * deg, color=REAL)
        inset.set_title("steady state", fontsize=7)
        inset.tick_params(labelsize=6)
    err_axes[-1].set(xlabel="time (sec)")
    paths.append(_save(fig, out_dir / ("fig12_joint_tracking_and_errors.png" if ct else "fig10_joint_errors.png")))

    if lyapunov is not None and np.isfinite(lyapunov["V3"]).any():
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for name, values in lyapunov.items():
            ax.semilogy(t, np.maximum(values, 1e-16), label=name)
        ax.set(xlabel="time (sec)", ylabel="value (J)", title="Lyapunov functions (eq. 38-39)")
        ax.legend()
        paths.append(_save(fig, out_dir / "lyapunov.png"))
    return paths
