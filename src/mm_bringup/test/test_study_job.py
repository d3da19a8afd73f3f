"""What a study's Ray job carries: the copies of the files a study names, the controllers by entry point, the code
folders; a prepared study folder that moves still resolves its files. No Ray here (tests/test_study_cluster.py runs
a cluster)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml

from mm_bringup.study import job
from mm_bringup.study.cli import resources
from mm_bringup.study.engine import SampleConfig, located, run_sample
from mm_bringup.study.runner import load_prepared, prepare, run_task
from mm_bringup.study.spec import load_study
from mm_control import registry
from mm_control.gains import default_gains_path
from mm_control.trajectory_file import trajectories_dir
from mm_description.errors import ConfigError

ROOT = Path(__file__).resolve().parents[3]


def _study(tmp: Path) -> Path:
    """A study naming a trajectory, a hardware and a gains file in `tmp`/files."""
    files = tmp / "files"
    files.mkdir()
    shutil.copy(trajectories_dir() / "paper.yaml", files / "traj.yaml")
    shutil.copy(default_gains_path(), files / "gains.yaml")
    (files / "hw.yaml").write_text("extends: paper_no_coulomb\nlink: {command_latency_s: 0.002}\n")
    doc = {"name": "files", "seed": 2, "samples": 2,
           "base": {"trajectory": str(files / "traj.yaml"), "hardware": str(files / "hw.yaml"),
                    "gains": str(files / "gains.yaml"), "plant": "model", "duration": 0.08},
           "controllers": ["decentralized"],
           "vary": {"model.mass_scale": {"uniform": [0.9, 1.1]},
                    "hardware.sensors.servo_counts_per_rev": {"values": [2048, 4096]},
                    "gains.platform_controller.K_dv[0]": {"uniform": [0.5, 1.0]}}}
    path = tmp / "study.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_a_prepared_study_holds_its_files_and_names_them_relative_to_its_folder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    prepare(load_study(_study(tmp_path)), out)
    assert sorted(job.read_inputs(out)) == ["inputs/gains/gains.yaml", "inputs/hardware/hw.yaml",
                                            "inputs/trajectory/traj.yaml"]
    doc = yaml.safe_load((out / "study.yaml").read_text())
    assert doc["study"]["base"]["hardware"] == "inputs/hardware/hw.yaml"
    assert len(doc["inputs"]["gains"]["sha256"]) == 64
    for sample in ("0000", "0001"):
        cfg = json.loads((out / "samples" / sample / "decentralized" / "config.json").read_text())
        assert (cfg["trajectory"], cfg["hardware"], cfg["gains"]) == (
            "inputs/trajectory/traj.yaml", "inputs/hardware/hw.yaml", "inputs/gains/gains.yaml")
        command = (out / "samples" / sample / "decentralized" / "command.txt").read_text()
        assert str(tmp_path) not in command and f"--hardware samples/{sample}/hardware.yaml" in command


def test_a_moved_study_folder_resolves_its_own_copies(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "worker_tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "worker_tmp"))  # where a worker unpacks
    out = tmp_path / "out"
    prepare(load_study(_study(tmp_path)), out)
    shutil.rmtree(tmp_path / "files")
    moved = tmp_path / "elsewhere" / "moved"
    moved.parent.mkdir()
    out.rename(moved)
    spec, samples = load_prepared(moved)
    cfg = samples[1]["configs"]["decentralized"]
    metrics = run_sample(cfg, root=moved)
    assert not metrics["diverged"], metrics["reason"]
    assert metrics["hardware"] == "inputs/hardware/hw.yaml" and metrics["ticks"] == 10
    assert located(cfg, moved).hardware == str(moved / "inputs/hardware/hw.yaml")
    # What a worker receives gives the same metrics from its own copy of the files.
    shipped = job.bundle(moved, spec.controllers)
    again = run_task(cfg.as_dict(), shipped)
    assert {k: again[k] for k in ("rmse_true", "ticks")} == {k: metrics[k] for k in ("rmse_true", "ticks")}
    assert job.prepare_worker(shipped) == job.unpack(shipped["files"])  # written once per content
    assert job.prepare_worker(shipped).parent.parent == tmp_path / "worker_tmp"
    assert job.prepare_worker(job.bundle(moved, spec.controllers, local=True)) == moved  # a local run's workers


def test_a_missing_file_is_refused_before_the_folder_is_made(tmp_path: Path) -> None:
    spec = load_study(_study(tmp_path))
    (tmp_path / "files" / "traj.yaml").unlink()
    with pytest.raises(ConfigError) as err:
        prepare(spec, tmp_path / "out")
    assert "trajectory" in str(err.value)
    assert not (tmp_path / "out").exists()


def test_shipped_names_stay_names() -> None:
    cfg = SampleConfig(trajectory="paper", hardware="paper_no_coulomb")
    assert located(cfg, "/somewhere") == cfg
    assert job.input_file("trajectory", "paper") is None and job.input_file("hardware", "paper") is None


def test_unpack_refuses_a_path_outside_its_folder(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="relative path"):
        job.unpack({"../x.yaml": b""}, base=tmp_path)
    root = job.unpack({"inputs/a.yaml": b"a: 1\n"}, base=tmp_path)
    assert (root / "inputs/a.yaml").read_bytes() == b"a: 1\n"
    assert job.unpack({"inputs/a.yaml": b"a: 1\n"}, base=tmp_path) == root


def test_a_worker_without_the_distributions_metadata_registers_the_drivers_controllers(
        monkeypatch: pytest.MonkeyPatch) -> None:
    values = registry.entry_point_values()
    assert values["decentralized"] == "mm_control.decentralized:CONTROLLER"
    monkeypatch.setattr(registry, "entry_points", lambda group: [])  # a worker given the code only
    monkeypatch.setattr(registry, "_GIVEN", {})
    registry.controllers.cache_clear()
    try:
        assert registry.names() == ()
        registry.register(values)
        assert registry.names() == tuple(sorted(values))
        assert registry.get("pd_example").name == "pd_example"
    finally:
        registry.controllers.cache_clear()


def test_the_job_ships_the_workspace_packages_and_an_outside_controllers_package() -> None:
    folders = [Path(p) for p in job.code_modules(["decentralized", "pd_example"])]
    assert [p.name for p in folders] == [*job.WORKSPACE_PACKAGES, "mm_example_controller"]
    assert folders[-1] == ROOT / "examples" / "mm_example_controller" / "mm_example_controller"
    env = job.runtime_env(["decentralized"], ship_code=True)
    assert "__pycache__/" in env["excludes"] and env["env_vars"]["OMP_NUM_THREADS"] == "1"
    from ray._private.runtime_env.packaging import _get_excludes  # how Ray applies `excludes`

    for folder in folders:  # every source and data file of the packages is shipped
        excluded = _get_excludes(folder, env["excludes"])
        shipped = [p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
        assert shipped and not [p for p in shipped if excluded(p)], folder
        assert excluded(folder / "__pycache__" / "x.cpython-311.pyc")
    assert "py_modules" not in job.runtime_env(["decentralized"], ship_code=False)


def test_a_task_resource_is_a_custom_name_and_a_positive_amount() -> None:
    assert resources(["worker_only=1", "big"]) == {"worker_only": 1.0, "big": 1.0}
    for bad in ("CPU=1", "=2", "x=0", "x=-1", "x=abc", "x=nan"):
        with pytest.raises(ConfigError) as err:
            resources([bad])
        assert err.value.field == "--resource"


def test_the_worker_requirements_are_pinned_as_the_constraints() -> None:
    pins = {line.split("==")[0].lower(): line for line in (ROOT / "constraints.txt").read_text().splitlines()
            if "==" in line}
    lines = [ln for ln in (ROOT / "requirements-worker.txt").read_text().splitlines() if ln and not ln.startswith("#")]
    assert lines and all(pins.get(ln.split("==")[0].lower()) == ln for ln in lines), lines
    assert not [ln for ln in lines if ln.lower().startswith(("ros-", "rclpy")) or "_msgs" in ln]  # no ROS
