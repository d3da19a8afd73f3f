"""mm_bringup.analysis.figures: thinned curves keep what a pixel column shows; every figure is written, the same
pixels whether drawn in worker processes or in this one; a worker's failure reaches the caller."""

from __future__ import annotations

import math
import multiprocessing as mp
import os
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from mm_bringup.analysis import figures
from mm_bringup.analysis.tracking import RunData
from mm_bringup.analysis.figures import FigureError, thin, thin_indices, write_figures

needs_fork = pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="no fork on this platform")


def test_thinning_keeps_the_ends_and_every_runs_extremes() -> None:
    rng = np.random.default_rng(3)
    n, buckets = 20_003, 100
    t = np.arange(n) * 0.002
    y = np.sin(t) + 0.01 * rng.standard_normal(n)
    y[777] = 5.0  # a spike must survive
    y[12_345] = math.nan  # so must a gap
    keep = thin_indices(t, y, buckets=buckets)
    assert keep[0] == 0 and keep[-1] == n - 1 and np.all(np.diff(keep) > 0)
    assert len(keep) <= 4 * (buckets + 1) < n / 10
    assert 777 in keep and 12_345 in keep
    size = -(-n // buckets)
    for start in range(0, n, size):
        run = y[start:start + size]
        if np.isfinite(run).all():
            assert {start + int(run.argmin()), start + int(run.argmax())} <= set(keep.tolist())
    t_kept, y_kept = thin(t, y, buckets=buckets)
    assert np.array_equal(t_kept, t[keep]) and np.array_equal(y_kept, y[keep], equal_nan=True)


def test_short_curves_are_kept_whole() -> None:
    x = np.linspace(0.0, 1.0, 40)
    assert list(thin_indices(x, x * x, buckets=10)) == list(range(40))


def _run(n: int = 3000) -> RunData:
    t = np.arange(n) * 0.002
    wave = np.sin(t)[:, None]
    joints = np.tile(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.8, 0.0, 0.0, 0.6, 0.0, 0.0]), (n, 1))
    odom = np.column_stack([0.1 * t, 0.02 * t, 0.1 + 0.0 * t, 0.1 + 0.0 * t, 0.0 * t])
    ref_arm = np.column_stack([np.tile([0.5, 0.8, 0.6], (n, 1)) + 0.01 * wave, np.zeros((n, 6))])
    ref_platform = np.column_stack([odom[:, :3] + 0.01, np.zeros((n, 4))])
    return RunData(t=t, gt_odom=odom, odom=odom, gt_joints=joints, joints=joints, ref_platform=ref_platform,
                   ref_arm=ref_arm, V_des=ref_platform, ee_des=np.column_stack([0.1 * t, 0.0 * t, 0.5 + 0.0 * t]),
                   wheel_effort=np.zeros((n, 2)), arm_effort=np.zeros((n, 3)))


@pytest.mark.parametrize(("controller", "names"), [
    ("decentralized", ["fig05_platform_path", "fig06_end_effector_path", "fig07_platform_tracking",
                       "fig08_platform_errors", "fig09_joint_tracking", "fig10_joint_errors", "lyapunov"]),
    ("computed_torque", ["fig11_platform_path", "fig12_end_effector_path", "fig11_platform_tracking_and_errors",
                         "fig12_joint_tracking_and_errors", "lyapunov"]),
])
def test_every_figure_of_the_paper_is_written(tmp_path: Path, controller: str, names: list[str]) -> None:
    run = _run()
    lyapunov = {name: np.linspace(1.0, 0.1, len(run.t)) for name in ("V1", "V2", "V3")}
    paths = write_figures(run, tmp_path, controller=controller, arm_window_s=(3.0, 6.0), lyapunov=lyapunov)
    assert [p.stem for p in paths] == names
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


def _lyapunov(run: RunData) -> dict[str, np.ndarray]:
    return {name: np.linspace(1.0, 0.1, len(run.t)) for name in ("V1", "V2", "V3")}


@needs_fork
@pytest.mark.parametrize("controller", ["decentralized", "computed_torque"])
def test_figures_drawn_by_workers_equal_those_drawn_in_process(tmp_path: Path, controller: str) -> None:
    run = _run()
    kwargs = {"controller": controller, "arm_window_s": (3.0, 6.0), "lyapunov": _lyapunov(run)}
    alone = write_figures(run, tmp_path / "alone", workers=1, **kwargs)
    pooled = write_figures(run, tmp_path / "pooled", workers=3, **kwargs)
    assert [p.name for p in pooled] == [p.name for p in alone]
    assert pooled == [tmp_path / "pooled" / p.name for p in alone]
    for a, b in zip(alone, pooled):
        assert np.array_equal(imread(a), imread(b)), a.name
    assert not mp.active_children()


def _no_ink(plots: object) -> Path:
    raise ValueError("the plotter ran out of ink")


@needs_fork
def test_a_failing_figure_raises_with_the_workers_traceback(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(figures, "_joint_errors", _no_ink)  # inherited by the forked workers
    run = _run()
    with pytest.raises(FigureError) as caught:
        write_figures(run, tmp_path, controller="decentralized", arm_window_s=(3.0, 6.0), workers=2)
    text = str(caught.value)
    assert "_no_ink" in text and "Traceback" in text and "ValueError: the plotter ran out of ink" in text
    assert not mp.active_children()


def _dies(plots: object) -> Path:
    os._exit(3)


@needs_fork
def test_a_worker_that_dies_raises_instead_of_hanging(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(figures, "_platform_errors", _dies)
    with pytest.raises(BrokenProcessPool):
        write_figures(_run(), tmp_path, controller="decentralized", arm_window_s=(3.0, 6.0), workers=2)
    assert not mp.active_children()


def test_one_worker_draws_in_process_and_raises_the_error_itself(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(figures, "_joint_errors", _no_ink)
    with pytest.raises(ValueError, match="out of ink"):
        write_figures(_run(), tmp_path, controller="decentralized", arm_window_s=(3.0, 6.0), workers=1)


@pytest.mark.parametrize(("cpus", "figures_", "workers"), [
    (2, 7, 2),  # both cores
    (8, 5, 5),  # at most one per figure
    (1, 7, 1),  # one core: in process
])
def test_default_workers_one_per_core_and_figure(monkeypatch: pytest.MonkeyPatch, cpus: int, figures_: int,
                                                 workers: int) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: set(range(cpus)))
    assert figures.default_workers(figures_) == workers


DATA = Path(__file__).parent / "data"


def _default_run_plots(controller: str, tmp_path: Path) -> figures._Plots:
    """The figure inputs of a default 40 s run's joint errors (test/data, recorded by `mm run`)."""
    table = np.loadtxt(DATA / f"default_joint_errors_{controller}.csv", delimiter=",", comments="#", skiprows=3)
    t, e = table[:, 0], np.zeros((len(table), 6))
    e[:, 3:] = np.deg2rad(table[:, 1:])
    run = type("Run", (), {"t": t})()
    return figures._Plots(run=run, out_dir=tmp_path, controller=controller, arm_window_s=(20.0, 40.0),
                          params=figures.PAPER, lyapunov=None, q=np.zeros_like(e), e=e)


def _joint_error_axes(controller: str, tmp_path: Path) -> tuple[object, list[object]]:
    """Fig. 10 (decentralized) or Fig. 12's error column (computed torque), laid out and drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    wide = controller == "computed_torque"
    fig = Figure(figsize=(10, 7) if wide else (6, 7), dpi=figures.DPI)
    FigureCanvasAgg(fig)
    grid = fig.subplots(3, 2 if wide else 1)
    axes = list(grid[:, 1] if wide else grid)
    figures._draw_joint_errors(_default_run_plots(controller, tmp_path), np.array(axes))
    fig.tight_layout()
    fig.canvas.draw()
    return fig, axes


def _hidden_samples(ax: object, box: object) -> int:
    """Points of `ax`'s main curve, its samples and the line between them every 1/4000 of the x range, that
    lie inside `box` (a Bbox in display coordinates)."""
    (x0, y0), (x1, y1) = ax.transData.inverted().transform(box.get_points())
    x, y = ax.lines[0].get_xydata().T
    grid = np.linspace(x.min(), x.max(), 4001)
    xs, ys = np.concatenate([x, grid]), np.concatenate([y, np.interp(grid, x, y)])
    return int(np.count_nonzero((xs >= min(x0, x1)) & (xs <= max(x0, x1)) & (ys >= min(y0, y1))
                                & (ys <= max(y0, y1))))


@pytest.mark.parametrize("controller", ["decentralized", "computed_torque"])
def test_steady_state_insets_hide_none_of_the_curve_of_a_default_run(tmp_path: Path, controller: str) -> None:
    fig, axes = _joint_error_axes(controller, tmp_path)
    renderer = fig.canvas.get_renderer()
    for i, ax in enumerate(axes):
        (inset,) = ax.child_axes
        assert _hidden_samples(ax, inset.get_window_extent()) == 0, f"q{i + 1}: the inset's box"
        assert _hidden_samples(ax, inset.get_tightbbox(renderer)) == 0, f"q{i + 1}: its labels and title"
        assert fig.bbox.contains(*inset.get_tightbbox(renderer).p0) and fig.bbox.contains(
            *inset.get_tightbbox(renderer).p1), f"q{i + 1}: inside the figure"
        t, _ = inset.lines[0].get_xydata().T
        assert t.min() >= 20.0 and t.max() <= 40.0


def test_an_inset_at_a_fixed_place_is_seen_hiding_the_curve(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(figures, "inset_bounds", lambda ax, x, y: (0.55, 0.5, 0.42, 0.45))
    _fig, axes = _joint_error_axes("decentralized", tmp_path)
    assert _hidden_samples(axes[2], axes[2].child_axes[0].get_window_extent()) > 0


def test_an_inset_goes_beside_the_axes_when_no_spot_inside_is_free() -> None:
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    t = np.linspace(0.0, 40.0, 2001)
    zigzag = np.where(np.arange(t.size) % 2 == 0, -1.0, 1.0)  # fills the whole axes
    ax.plot(t, zigzag)
    assert figures.inset_bounds(ax, t, zigzag) == figures.INSET_BESIDE
    assert figures.hides_curve(ax, (0.0, 0.0, 1.0, 1.0), t, zigzag)
    ax2 = Figure().subplots()
    settling = 1.0 - 2.0 * np.exp(-t)  # from -1 up to 1 within a few seconds: the lower right is free
    ax2.plot(t, settling)
    assert figures.inset_bounds(ax2, t, settling) == figures.INSET_SPOTS[0]
    assert not figures.hides_curve(ax2, (0.3, 0.0, 1.0, 0.8), t, settling)
    assert figures.hides_curve(ax2, (0.3, 0.0, 1.0, 0.99), t, settling)
