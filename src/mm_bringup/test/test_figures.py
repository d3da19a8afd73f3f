"""mm_bringup.figures: thinned curves keep what a pixel column shows; every figure is written, the same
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

from mm_bringup import figures
from mm_bringup.analysis import RunData
from mm_bringup.figures import FigureError, thin, thin_indices, write_figures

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
