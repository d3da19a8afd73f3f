"""`mm study` end to end on Ray: a tiny study, its report, determinism, resume after SIGKILL, a worker killed
mid-task on a cluster made with `ray start`, and each row replayed as the full graph (`mm study rerun`).

Every Ray here is started by the test (or by `mm study` itself) on loopback, with usage reporting off, and
stopped again.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from mm_bringup.study.report import METRICS
from mm_sim.bridge_config import BridgeConfig

#: Four samples of both controllers, 0.5 s each: sample 1's model cannot reach the trajectory (the sample
#: raises), sample 2's robot holds a payload its servos cannot lift (the sample diverges).
TINY = {
    "name": "tiny", "seed": 3, "samples": 4, "sampler": "random",
    "base": {"trajectory": "paper", "hardware": "paper_no_coulomb", "plant": "pybullet", "duration": 0.5},
    "controllers": ["decentralized", "computed_torque"],
    "vary": {"model.mass_scale": {"uniform": [0.9, 1.1]},
             "model.L2_scale": {"values": [1.0, 0.3, 1.0, 1.0]},
             "robot.payload_mass": {"values": [0.0, 0.0, 20.0, 0.0]}},
}
ENV = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "MM_PROGRESS": "0"}


def mm_study(*args: str, timeout: float = 600.0, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mm_bringup.cli", "study", *args], capture_output=True, text=True,
                          timeout=timeout, env=ENV, check=False, **kw)  # type: ignore[call-overload]


def write_study(path: Path, **changes: object) -> Path:
    doc = json.loads(json.dumps(TINY))
    doc.update(changes)
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def metric_table(folder: Path) -> dict[tuple[int, str], tuple[float, ...]]:
    rows = pq.read_table(folder / "results.parquet").to_pylist()
    keys = [(r["sample"], r["controller"]) for r in rows]
    assert len(keys) == len(set(keys)), "a sample is in the table twice"
    return {(r["sample"], r["controller"]): tuple(r[m] for m in METRICS) for r in rows}


def same(a: dict, b: dict) -> bool:
    """Equal bit for bit, NaN equal to NaN (the failed sample's metrics)."""
    return a.keys() == b.keys() and all(
        all((x == y) or (x != x and y != y) for x, y in zip(a[k], b[k])) for k in a)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("study")
    done = mm_study(str(write_study(tmp / "tiny.yaml")), "--out", str(tmp / "out"))
    assert done.returncode == 0, done.stderr[-3000:]
    return tmp / "out"


def test_a_tiny_study_writes_one_row_per_sample_and_controller_with_its_reason(tiny: Path) -> None:
    rows = {(r["sample"], r["controller"]): r for r in pq.read_table(tiny / "results.parquet").to_pylist()}
    assert sorted(rows) == [(s, c) for s in range(4) for c in ("computed_torque", "decentralized")]
    for c in ("decentralized", "computed_torque"):
        assert rows[(1, c)]["reason"].startswith("error: ") and "reach" in rows[(1, c)]["reason"]
        assert rows[(1, c)]["diverged"]
        assert rows[(2, c)]["diverged"] and " at t = " in rows[(2, c)]["reason"], rows[(2, c)]["reason"]
        assert rows[(2, c)]["rmse_true.q2_deg"] > 10.0  # metrics up to the divergence
        for s in (0, 3):
            r = rows[(s, c)]
            assert not r["diverged"] and r["reason"] == ""
            assert r["ticks"] == round(0.5 * BridgeConfig.control_rate_hz)
            assert 0.0 < r["rmse_true.x_m"] < 0.1 and 0.9 <= r["model.mass_scale"] <= 1.1
    # The paired samples: both controllers ran on the same sampled values.
    assert rows[(0, "decentralized")]["model.mass_scale"] == rows[(0, "computed_torque")]["model.mass_scale"]
    csv_lines = (tiny / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 9 and "rmse_measured.q3_deg" in csv_lines[0]
    resolved = yaml.safe_load((tiny / "study.yaml").read_text())
    assert [s["values"]["robot.payload_mass"] for s in resolved["samples"]] == [0.0, 0.0, 20.0, 0.0]
    summary = (tiny / "summary.md").read_text()
    assert "| rmse_true.x_m |" in summary and "0.0096" in summary and "Paired comparison" in summary
    for name in ("distributions", "sensitivity", "paired"):
        assert (tiny / "figures" / f"{name}.png").stat().st_size > 10_000


def test_the_report_is_rebuilt_from_the_table_alone(tiny: Path) -> None:
    before = (tiny / "summary.md").read_text()
    (tiny / "summary.md").unlink()
    for f in (tiny / "samples").glob("*/*/metrics.json"):  # the table alone: no per-sample file is read
        f.rename(f.with_suffix(".json.away"))
    try:
        done = mm_study("report", str(tiny))
        assert done.returncode == 0, done.stderr
        assert (tiny / "summary.md").read_text() == before
    finally:
        for f in (tiny / "samples").glob("*/*/metrics.json.away"):
            f.rename(f.with_suffix(""))


def test_the_same_file_and_seed_give_the_same_table_bit_for_bit(tiny: Path, tmp_path: Path) -> None:
    done = mm_study(str(tiny.parent / "tiny.yaml"), "--out", str(tmp_path / "again"), "--workers", "1")
    assert done.returncode == 0, done.stderr[-3000:]
    assert same(metric_table(tmp_path / "again"), metric_table(tiny))


@pytest.mark.parametrize("controller", ["decentralized", "computed_torque"])
def test_a_row_replayed_as_the_full_graph_gives_the_same_metrics(tiny: Path, controller: str) -> None:
    """`mm study rerun` runs sample 0 as every node in its own process, with its bag: metrics.json equals the row."""
    done = mm_study("rerun", str(tiny), "0", "--controller", controller, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "equals the study's row" in done.stdout
    run = tiny / "samples" / "0000" / controller / "run"
    assert (run / "bag" / "metadata.yaml").exists()
    command = (tiny / "samples" / "0000" / controller / "command.txt").read_text()
    assert command.startswith(f"mm run --controller {controller} ") and "--model mass_scale=" in command


def test_a_study_killed_with_sigkill_resumes_without_recomputing_finished_samples(tmp_path: Path) -> None:
    study = write_study(tmp_path / "long.yaml", samples=10, vary={"model.mass_scale": {"uniform": [0.9, 1.1]}},
                        base={**TINY["base"], "duration": 1.0})
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "mm_bringup.cli", "study", str(study), "--out", str(out)],
                            env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list(out.glob("samples/*/*/metrics.json"))) < 2:
            assert proc.poll() is None, "the study ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and the local Ray it started
        proc.wait()
    finished = {p: p.stat().st_mtime_ns for p in out.glob("samples/*/*/metrics.json")}
    assert 2 <= len(finished) < 20
    assert not (out / "results.parquet").exists()
    done = mm_study("resume", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    assert {p: p.stat().st_mtime_ns for p in finished} == finished  # not recomputed
    assert len(metric_table(out)) == 20


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def ray_head(tmp_path: Path) -> Iterator[str]:
    """A one-machine Ray cluster made with `ray start --head` on loopback, stopped with its process group."""
    port = _free_port()
    ray = Path(sys.executable).with_name("ray")
    proc = subprocess.Popen([str(ray), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
                             "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"],
                            env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            status = subprocess.run([str(ray), "status", f"--address={address}"], capture_output=True, text=True,
                                    env=ENV, check=False)
            if status.returncode == 0:
                break
            assert proc.poll() is None, "ray start --head ended"
            assert time.monotonic() < deadline, status.stderr[-2000:]
            time.sleep(1.0)
        yield address
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _task_workers(session_root: int) -> list[int]:
    """Pids of Ray workers running a study task (process title ``ray::run_task``) in the head's session."""
    out = []
    for status in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            cmd = status.read_bytes()
            if cmd.startswith(b"ray::run_task") and os.getsid(int(status.parent.name)) == session_root:
                out.append(int(status.parent.name))
        except (OSError, ProcessLookupError):
            continue
    return out


def test_a_study_joins_a_ray_start_cluster_and_survives_a_worker_killed_mid_task(ray_head: str, tmp_path: Path) -> None:
    study = write_study(tmp_path / "cluster.yaml", samples=6, vary={"model.mass_scale": {"uniform": [0.9, 1.1]}},
                        base={**TINY["base"], "duration": 2.0})
    out = tmp_path / "out"
    head_session = os.getsid(int(subprocess.run(["pgrep", "-f", f"gcs_server.*{ray_head.split(':')[1]}"],
                                                capture_output=True, text=True, check=False).stdout.split()[0]))
    proc = subprocess.Popen([sys.executable, "-m", "mm_bringup.cli", "study", str(study), "--out", str(out),
                             "--address", ray_head], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.monotonic() + 300
    while killed is None and proc.poll() is None and time.monotonic() < deadline:
        workers = _task_workers(head_session)
        if workers and len(list(out.glob("samples/*/*/metrics.json"))) >= 1:
            killed = workers[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    stdout, stderr = proc.communicate(timeout=600)
    assert killed is not None, "no task was running to be killed"
    assert proc.returncode == 0, stderr[-3000:]
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert sorted((r["sample"], r["controller"]) for r in rows) == [
        (s, c) for s in range(6) for c in ("computed_torque", "decentralized")]
    assert not any(r["diverged"] for r in rows), [r["reason"] for r in rows if r["diverged"]]


def test_a_fit_searches_the_study_ranges_and_predicts_the_held_out_controller(tmp_path: Path) -> None:
    """`mm study fit` on a two-sample study over the paper preset's ranges: two TPE trials, computed torque at
    the best, and a fitted hardware file whose every value lies inside its range."""
    from mm_sim.config import load_hardware_file, load_preset

    study = write_study(tmp_path / "box.yaml", samples=2, sampler="lhs", vary={},
                        base={**TINY["base"], "hardware": "paper"})
    doc = yaml.safe_load(study.read_text())
    doc["ranges"] = "paper"
    study.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    assert mm_study(str(study), "--out", str(out)).returncode == 0
    done = mm_study("fit", str(out), "--trials", "2", "--batch", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    fit = json.loads((out / "fit" / "fit.json").read_text())
    assert fit["evaluated"] == 4 and len(list((out / "fit" / "trials").glob("*.json"))) == 2
    assert fit["held_out"]["controller"] == "computed_torque" and "rmse_true.q3_deg" in fit["held_out"]["row"]
    assert "Held out: computed_torque" in (out / "fit" / "fit.md").read_text()
    fitted = load_hardware_file(out / "fit" / "paper_fitted.yaml")
    for r in load_preset("paper").ranges:
        value = fitted.value_of(r.key)
        assert (r.low <= value <= r.high) if not r.choices else value in r.choices, r.key


def test_a_study_folder_moved_elsewhere_is_rerun_and_reported_from_itself(tmp_path: Path) -> None:
    """A study naming a trajectory and a hardware file in a folder deleted afterwards; the study folder moved to
    another directory: `mm study report` rebuilds the summary and `mm study rerun` replays a row bit for bit."""
    files = tmp_path / "files"
    files.mkdir()
    (files / "path.yaml").write_bytes(
        (Path(__file__).resolve().parents[1] / "src/mm_control/mm_control/trajectories/paper.yaml").read_bytes())
    (files / "bench.yaml").write_text("extends: paper_no_coulomb\nlink: {command_latency_s: 0.002}\n")
    study = write_study(tmp_path / "moved.yaml", samples=1, vary={"model.mass_scale": {"uniform": [0.9, 1.1]}},
                        controllers=["decentralized"],
                        base={**TINY["base"], "trajectory": str(files / "path.yaml"),
                              "hardware": str(files / "bench.yaml")})
    out = tmp_path / "out"
    done = mm_study(str(study), "--out", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = (out / "summary.md").read_text()
    for path in [files, study]:
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    moved = tmp_path / "elsewhere" / "moved"
    moved.parent.mkdir()
    out.rename(moved)
    assert not [p for p in moved.rglob("*") if p.is_file() and p.suffix in (".json", ".txt")
                and str(tmp_path) in p.read_text()], "a sample's files name an absolute path"
    (moved / "summary.md").unlink()
    done = mm_study("report", str(moved), cwd=moved.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (moved / "summary.md").read_text() == summary
    done = mm_study("rerun", str(moved), "0", cwd=moved.parent, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "equals the study's row" in done.stdout


def test_a_calibration_searches_its_family_on_the_batched_engine_and_confirms_the_best_on_pybullet(
        tmp_path: Path) -> None:
    """`mm study calibrate` on a two-value family (0.1 s runs): the evaluations, the best point as a hardware file
    `mm run` takes, the held-out baseline with both gain sets, and the best point again on PyBullet."""
    from mm_sim.config import Drive, load_hardware_file

    family = write_study(tmp_path / "family.yaml", samples=2, sampler="lhs",
                         base={"trajectory": "paper", "hardware": "paper", "plant": "model", "duration": 0.1},
                         vary={"hardware.actuators.wheel_command_scale": {"loguniform": [0.5, 2.0]},
                               "hardware.actuators.servo_drive": {"choice": ["torque", "voltage"]}})
    out = tmp_path / "cal"
    done = mm_study("calibrate", str(family), "--out", str(out), "--evaluations", "6", "--population", "3",
                    "--workers", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    lines = (out / "evaluations.jsonl").read_text().splitlines()
    assert len(lines) == 6
    result = json.loads((out / "calibration.json").read_text())
    best = result["best"]
    assert best["score"] == min(json.loads(line)["score"] for line in lines)
    hw = load_hardware_file(out / "best_hardware.yaml")
    assert hw.actuators.wheel_command_scale == best["values"]["hardware.actuators.wheel_command_scale"]
    assert hw.actuators.servo is Drive(best["values"]["hardware.actuators.servo_drive"])
    held = result["model"]["held_out"]
    assert set(held) == {"paper gains", "well-damped gains (not the paper's)"}
    assert held["paper gains"] != held["well-damped gains (not the paper's)"]
    assert len(result["pybullet"]["twelve"]) == 12 and not result["pybullet"]["proposed"]["diverged"]
    assert f"--hardware {out / 'best_hardware.yaml'}" in result["mm_run"]
    assert "| decentralized | x_m |" in done.stdout
    again = mm_study("calibrate", str(family), "--out", str(out))
    assert again.returncode == 2 and "does not exist yet" in again.stderr
    table = mm_study("selection", str(out))
    assert table.returncode == 0 and f"| tiny | 2 | 6 | {best['score']:.3g} |" in table.stdout, table.stdout
    assert mm_study("selection", str(tmp_path)).returncode == 2
