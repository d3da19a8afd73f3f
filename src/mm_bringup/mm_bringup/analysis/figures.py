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

Each figure is one function of the run (:func:`figure_functions`); :func:`write_figures` draws them
in worker processes forked after matplotlib is imported, one per core, or one after the other.
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from mm_bringup.analysis.tracking import RunData, tracking_errors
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
_DEG = 180.0 / np.pi
#: Where a steady-state inset may go inside its axes, in the order tried [axes fraction: x0, y0, width, height].
INSET_SPOTS = ((0.55, 0.16, 0.42, 0.4), (0.55, 0.5, 0.42, 0.4), (0.08, 0.16, 0.42, 0.4), (0.08, 0.5, 0.42, 0.4),
               (0.3, 0.16, 0.42, 0.4), (0.3, 0.5, 0.42, 0.4))
#: The inset beside its axes, on their right, where no spot inside is free [axes fraction].
INSET_BESIDE = (1.03, 0.12, 0.3, 0.76)
#: Room kept free around an inset for its tick labels and title [axes fraction: left, bottom, right, top].
INSET_PAD = (0.08, 0.14, 0.01, 0.1)

#: A function drawing one figure from the shared series and writing it; returns the file's path.
FigureFunction = Callable[["_Plots"], Path]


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

    `tight_layout` leaves a placeholder layout engine on the figure (``set_layout_engine("none")``
    keeps that placeholder), for which `savefig` would draw the whole figure once more before
    drawing it into the file; the layout is done, so the engine is removed (``None``).
    """
    fig.tight_layout()
    fig.set_layout_engine(None)
    fig.savefig(path, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})  # Agg, chosen by the file name
    return path


@dataclass(frozen=True)
class _Plots:
    """What every figure function draws from: the run, and the series several figures share."""

    run: RunData
    out_dir: Path
    controller: str
    arm_window_s: tuple[float, float]
    params: RobotParams
    lyapunov: dict[str, np.ndarray] | None
    q: np.ndarray  #: whole-body configuration from the truth, (n, 6)
    e: np.ndarray  #: tracking errors from the truth, (n, 6)

    @property
    def ct(self) -> bool:
        """Whether the run gets the baseline's figures (Figs. 11-12) rather than Figs. 5-10."""
        return figure_set(self.controller) == "baseline"

    @property
    def t(self) -> np.ndarray:
        return self.run.t


def _platform_path(p: _Plots) -> Path:
    """Fig. 5 (Fig. 11 for computed torque): the platform in the (X, Y) plane."""
    run, q = p.run, p.q
    fig = Figure(figsize=(6, 3.5), dpi=DPI)
    ax = fig.subplots()
    ax.plot(*thin(run.ref_platform[:, 0], run.ref_platform[:, 1]), color=DESIRED, label="desired trajectory")
    ax.plot(*thin(q[:, 0], q[:, 1]), color=REAL, label="real trajectory", linestyle="--")
    ax.set(xlabel="x (m)", ylabel="y (m)", title=f"{p.controller}: platform in the (X, Y) plane")
    ax.axis("equal")
    ax.legend()
    return _save(fig, p.out_dir / ("fig11_platform_path.png" if p.ct else "fig05_platform_path.png"))


def _end_effector_path(p: _Plots) -> Path:
    """Fig. 6 (Fig. 12): the end effector in the workspace, desired and real."""
    run, q = p.run, p.q
    # the end effector at the samples that thin the whole-body path q (it is a smooth function of q)
    ee_real = np.array([kin.end_effector(q[k], p.params) for k in thin_indices(*q.T, buckets=THIN_BUCKETS // 4)])
    fig = Figure(figsize=(6, 4.5), dpi=DPI)
    ax3 = fig.add_subplot(projection="3d")
    ax3.plot(*thin(run.ee_des[:, 0], run.ee_des[:, 1], run.ee_des[:, 2]), color=DESIRED, label="Desired")
    ax3.plot(ee_real[:, 0], ee_real[:, 1], ee_real[:, 2], color=REAL, label="Real")
    ax3.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title=f"{p.controller}: end effector in the workspace")
    ax3.legend()
    return _save(fig, p.out_dir / ("fig12_end_effector_path.png" if p.ct else "fig06_end_effector_path.png"))


def _draw_platform_tracking(p: _Plots, axes: np.ndarray) -> None:
    """x, y, phi desired and real over time into the column `axes` (3,)."""
    run, t, q = p.run, p.t, p.q
    for i, label in enumerate(("x-position (m)", "y-position (m)", "phi-position (rad)")):
        axes[i].plot(*thin(t, run.ref_platform[:, i]), color=DESIRED, label="Desired")
        axes[i].plot(*thin(t, q[:, i]), color=REAL, label="Real", linestyle="--")
        axes[i].set(ylabel=label)
        axes[i].legend(loc="best")
    axes[-1].set(xlabel="time (sec)")


def _draw_platform_errors(p: _Plots, axes: np.ndarray) -> None:
    """The x, y, phi tracking errors over time into the column `axes` (3,)."""
    for i, name in enumerate(("error-x (m)", "error-y (m)", "error phi (rad)")):
        axes[i].plot(*thin(p.t, p.e[:, i]), color=REAL)
        axes[i].set(ylabel=name)
    axes[-1].set(xlabel="time (sec)")


def _draw_joint_tracking(p: _Plots, axes: np.ndarray) -> None:
    """q1..q3 desired and real over time [deg] into the column `axes` (3,)."""
    run, t, q = p.run, p.t, p.q
    for i in range(3):
        axes[i].plot(*thin(t, run.ref_arm[:, i] * _DEG), color=DESIRED, label="Desired")
        axes[i].plot(*thin(t, q[:, 3 + i] * _DEG), color=REAL, label="Real", linestyle="--")
        axes[i].set(ylabel=f"q{i + 1} (deg)")
        axes[i].legend(loc="best")
    axes[-1].set(xlabel="time (sec)")


def hides_curve(ax: Axes, box: tuple[float, float, float, float], x: np.ndarray, y: np.ndarray) -> bool:
    """Whether the rectangle `box` (x0, y0, x1, y1 in `ax`'s axes fraction, at its current limits) covers a part
    of the polyline (`x`, `y`) in `ax`'s data coordinates; NaN samples break the line."""
    ax.get_xlim(), ax.get_ylim()  # the limits autoscaled to what is drawn, before transData is used
    to_data = ax.transAxes + ax.transData.inverted()
    (bx0, by0), (bx1, by1) = to_data.transform([(box[0], box[1]), (box[2], box[3])])
    bx0, bx1, by0, by1 = min(bx0, bx1), max(bx0, bx1), min(by0, by1), max(by0, by1)
    xa, ya, xb, yb = x[:-1], y[:-1], x[1:], y[1:]
    if len(x) == 1:
        xa, ya, xb, yb = x, y, x, y
    lo, hi = np.maximum(np.minimum(xa, xb), bx0), np.minimum(np.maximum(xa, xb), bx1)
    dx = xb - xa
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(dx != 0, (yb - ya) / np.where(dx != 0, dx, 1.0), 0.0)
    y_lo = np.where(dx != 0, ya + (lo - xa) * slope, ya)  # the segment's y over its part in [bx0, bx1]
    y_hi = np.where(dx != 0, ya + (hi - xa) * slope, yb)
    hit = (lo <= hi) & (np.maximum(y_lo, y_hi) >= by0) & (np.minimum(y_lo, y_hi) <= by1)
    return bool(np.any(hit & np.isfinite(ya) & np.isfinite(yb) & np.isfinite(xa) & np.isfinite(xb)))


def inset_bounds(ax: Axes, x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """Where the steady-state inset of the curve (`x`, `y`) drawn in `ax` goes [axes fraction: x0, y0, width,
    height]: the first of :data:`INSET_SPOTS` whose box, with the room of its labels (:data:`INSET_PAD`),
    hides none of the curve; else :data:`INSET_BESIDE`."""
    left, bottom, right, top = INSET_PAD
    for x0, y0, w, h in INSET_SPOTS:
        if not hides_curve(ax, (x0 - left, y0 - bottom, x0 + w + right, y0 + h + top), x, y):
            return x0, y0, w, h
    return INSET_BESIDE


def _draw_joint_errors(p: _Plots, axes: np.ndarray) -> None:
    """The joint errors over time [deg] into the column `axes` (3,), each with its steady-state zoom placed
    where it hides none of the curve (:func:`inset_bounds`)."""
    t, e = p.t, p.e
    window = (t >= p.arm_window_s[0]) & (t <= p.arm_window_s[1])
    for i in range(3):
        ax = axes[i]
        curve = thin(t, e[:, 3 + i] * _DEG)
        ax.plot(*curve, color=REAL)
        ax.set(ylabel=f"error-q{i + 1} (deg)")
        bounds = inset_bounds(ax, *curve)
        inset = ax.inset_axes(bounds)
        if bounds == INSET_BESIDE:  # its tick labels away from the axes it is beside
            inset.yaxis.tick_right()
        inset.plot(*thin(t[window], e[window, 3 + i] * _DEG), color=REAL)
        inset.set_title("steady state", fontsize=7)
        inset.tick_params(labelsize=6)
    axes[-1].set(xlabel="time (sec)")


def _platform_tracking(p: _Plots) -> Path:
    """Fig. 7: platform tracking."""
    fig = Figure(figsize=(6, 7), dpi=DPI)
    _draw_platform_tracking(p, fig.subplots(3, 1))
    return _save(fig, p.out_dir / "fig07_platform_tracking.png")


def _platform_errors(p: _Plots) -> Path:
    """Fig. 8: platform errors."""
    fig = Figure(figsize=(6, 7), dpi=DPI)
    _draw_platform_errors(p, fig.subplots(3, 1))
    return _save(fig, p.out_dir / "fig08_platform_errors.png")


def _platform_tracking_and_errors(p: _Plots) -> Path:
    """Fig. 11 (computed torque): platform tracking beside its errors."""
    fig = Figure(figsize=(10, 7), dpi=DPI)
    axes = fig.subplots(3, 2)
    _draw_platform_tracking(p, axes[:, 0])
    _draw_platform_errors(p, axes[:, 1])
    return _save(fig, p.out_dir / "fig11_platform_tracking_and_errors.png")


def _joint_tracking(p: _Plots) -> Path:
    """Fig. 9: joint tracking."""
    fig = Figure(figsize=(6, 7), dpi=DPI)
    _draw_joint_tracking(p, fig.subplots(3, 1))
    return _save(fig, p.out_dir / "fig09_joint_tracking.png")


def _joint_errors(p: _Plots) -> Path:
    """Fig. 10: joint errors with the steady-state zoom."""
    fig = Figure(figsize=(6, 7), dpi=DPI)
    _draw_joint_errors(p, fig.subplots(3, 1))
    return _save(fig, p.out_dir / "fig10_joint_errors.png")


def _joint_tracking_and_errors(p: _Plots) -> Path:
    """Fig. 12 (computed torque): joint tracking beside its errors."""
    fig = Figure(figsize=(10, 7), dpi=DPI)
    axes = fig.subplots(3, 2)
    _draw_joint_tracking(p, axes[:, 0])
    _draw_joint_errors(p, axes[:, 1])
    return _save(fig, p.out_dir / "fig12_joint_tracking_and_errors.png")


def _lyapunov(p: _Plots) -> Path:
    """The Lyapunov functions (eq. 38-39) over time, log scale."""
    assert p.lyapunov is not None
    fig = Figure(figsize=(6, 3.5), dpi=DPI)
    ax = fig.subplots()
    for name, values in p.lyapunov.items():
        ax.semilogy(*thin(p.t, np.maximum(values, 1e-16)), label=name)
    ax.set(xlabel="time (sec)", ylabel="value (J)", title="Lyapunov functions (eq. 38-39)")
    ax.legend()
    return _save(fig, p.out_dir / "lyapunov.png")


def figure_set(controller: str) -> str:
    """``paper`` (Figs. 5-10) or ``baseline`` (Figs. 11-12) for a run of `controller`: the registered controller's
    ControllerSpec.figures; ``paper`` for a name no longer registered (a bag recorded elsewhere)."""
    from mm_control.registry import controllers  # noqa: PLC0415

    spec = controllers().get(controller)
    return spec.figures if spec is not None else "paper"


def figure_functions(controller: str, *, lyapunov: dict[str, np.ndarray] | None = None) -> list[FigureFunction]:
    """The functions drawing the figures of a `controller` run, in the order of the returned paths."""
    if figure_set(controller) == "baseline":
        funcs = [_platform_path, _end_effector_path, _platform_tracking_and_errors, _joint_tracking_and_errors]
    else:
        funcs = [_platform_path, _end_effector_path, _platform_tracking, _platform_errors, _joint_tracking,
                 _joint_errors]
    if lyapunov is not None and np.isfinite(lyapunov["V3"]).any():
        funcs.append(_lyapunov)
    return funcs


#: Drawing time of each figure relative to Fig. 5 (profiled on a 10 s run), to hand the longest out first.
_RELATIVE_COST: dict[FigureFunction, float] = {
    _joint_errors: 2.3, _lyapunov: 2.3, _joint_tracking_and_errors: 3.5, _platform_tracking_and_errors: 3.0,
    _platform_tracking: 1.9, _joint_tracking: 2.1, _platform_errors: 1.5, _end_effector_path: 1.5,
    _platform_path: 1.0,
}


def default_workers(figures: int) -> int:
    """Worker processes for `figures` figures: one per core this process may run on, at most one per figure.

    Not fewer on a busy machine: the 1-minute load average lags by minutes and counts this machine's own
    earlier work (after `mm bench`'s graph runs it chose one worker on an idle machine, where two drew a
    40 s run's analysis in 2.1-2.5 s against 2.7 s in process). With another job holding a core, two
    workers were slower (1.4 s against 1.0 s for the figures): pass ``workers=1`` there.
    """
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity on this platform
        cpus = os.cpu_count() or 1
    return max(1, min(figures, cpus))


class FigureError(RuntimeError):
    """A figure failed in a worker process; the message carries the worker's traceback."""


#: The figure set of the running pool, inherited by its forked workers (never pickled).
_FORKED: _Plots | None = None


def _draw_in_worker(func: FigureFunction) -> tuple[Path | None, str]:
    """In a worker: draw `func` from the inherited :data:`_FORKED`; (path, "") or (None, traceback text)."""
    try:
        assert _FORKED is not None, "not a worker forked by write_figures"
        return func(_FORKED), ""
    except Exception:  # noqa: BLE001 - goes back to the parent as text (a KeyboardInterrupt goes back as itself)
        return None, traceback.format_exc()


def write_figures(run: RunData, out_dir: Path, *, controller: str, arm_window_s: tuple[float, float],
                  params: RobotParams = PAPER, lyapunov: dict[str, np.ndarray] | None = None,
                  workers: int | None = None) -> list[Path]:
    """Write the figures into `out_dir`; return their paths (in the order of :func:`figure_functions`).

    The figures are independent: they are drawn by `workers` processes (default:
    :func:`default_workers`, one per core) forked from this one, so that they inherit
    matplotlib, already imported with its font caches, and the run's arrays; a worker sends back
    only the path. ``workers=1``, or a platform without ``fork``, draws them one after the other in
    this process; the files are the same either way. A figure that fails raises
    :class:`FigureError` with the worker's traceback.
    """
    global _FORKED  # the hand-over to forked workers
    out_dir.mkdir(parents=True, exist_ok=True)
    plots = _Plots(run=run, out_dir=out_dir, controller=controller, arm_window_s=arm_window_s, params=params,
                   lyapunov=lyapunov, q=run.q(true=True), e=tracking_errors(run, true=True))
    funcs = figure_functions(controller, lyapunov=lyapunov)
    if workers is None:
        workers = default_workers(len(funcs))
    if workers <= 1 or len(funcs) <= 1 or "fork" not in mp.get_all_start_methods():
        return [f(plots) for f in funcs]
    _FORKED = plots
    # the workers' collector leaves the inherited objects alone: it would copy their pages (half the
    # workers' page faults on a 40 s run)
    gc.freeze()
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
            # the longest figures first, so that no worker is left with a long one at the end
            order = sorted(range(len(funcs)), key=lambda i: -_RELATIVE_COST.get(funcs[i], 1.0))
            futures = {i: pool.submit(_draw_in_worker, funcs[i]) for i in order}
            try:
                results = [futures[i].result() for i in range(len(funcs))]
            except BaseException:  # a worker died, or Ctrl-C: drop the figures not started; the exit joins
                pool.shutdown(cancel_futures=True)
                raise
    finally:
        gc.unfreeze()
        _FORKED = None
    failed = [(f, tb) for f, (_, tb) in zip(funcs, results) if tb]
    if failed:
        raise FigureError("\n".join(f"figure {f.__name__} failed in a worker process:\n{tb}" for f, tb in failed))
    return [path for path, _ in results if path is not None]
