"""`mm study --address` as a cluster runs it, on one machine: a head node started from the project's venv and a
second node started from a venv holding requirements-worker.txt alone (no workspace package, no ROS), in a folder
without a checkout. The study's tasks need a custom resource only the second node has, so they all run there,
on the code and the files the job ships.

The worker venv takes about a minute to build from the local package mirror; it is built once and kept under
``$MM_TEST_CACHE`` (default ``~/.cache/mm``) in a folder named by the hash of requirements-worker.txt,
constraints.txt and the Python version. Both Ray nodes run on 127.0.0.1 with usage reporting off, each in its own
temporary directory and process session, and every process of those sessions is killed at the end.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "MM_PROGRESS": "0"}
RESOURCE = "worker_only"
#: Three samples of a controller of the workspace and one from outside its packages (examples/), on the exact
#: model: samples 0 and 1 on the batched engine, sample 2 (a lossy radio) on the scalar one.
STUDY = {
    "name": "cluster", "seed": 5, "samples": 3, "sampler": "random",
    "base": {"plant": "model", "duration": 0.4},
    "controllers": ["decentralized", "pd_example"],
    "vary": {"model.mass_scale": {"uniform": [0.9, 1.1]},
             "hardware.link.command_latency_s": {"values": [0.0, 0.008, 0.016]},
             "hardware.link.sensor_loss": {"values": [0.0, 0.0, 0.05]}},
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _worker_venv() -> Path:
    """A venv with requirements-worker.txt (pinned by constraints.txt), built once per content of those files."""
    key = hashlib.sha256((ROOT / "requirements-worker.txt").read_bytes() + (ROOT / "constraints.txt").read_bytes()
                         + sys.version.encode()).hexdigest()[:16]
    cache = Path(os.environ.get("MM_TEST_CACHE", Path.home() / ".cache" / "mm"))
    venv = cache / f"worker-venv-{key}"
    cache.mkdir(parents=True, exist_ok=True)
    with open(cache / f"worker-venv-{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one build at a time; the others wait and reuse it
        if (venv / ".complete").exists():
            return venv
        shutil.rmtree(venv, ignore_errors=True)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
        done = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", "-r",
                               str(ROOT / "requirements-worker.txt"), "-c", str(ROOT / "constraints.txt")],
                              capture_output=True, text=True, timeout=1500, check=False)
        assert done.returncode == 0, done.stderr[-3000:]
        (venv / ".complete").write_text(key)
    return venv


def _kill_session(sid: int) -> None:
    """SIGKILL every process of session `sid` (a session this test started)."""
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            if os.getsid(int(entry.name)) == sid:
                os.kill(int(entry.name), signal.SIGKILL)
        except (OSError, ProcessLookupError):
            continue


def _stop(proc: subprocess.Popen[bytes]) -> None:
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass
    _kill_session(proc.pid)  # what the node left (its raylet, workers) in the session it was started in
    proc.wait()


class Cluster:
    """The two nodes: `address` (host:port of the head), `worker_tmp` (the second node's TMPDIR)."""

    def __init__(self, address: str, worker_tmp: Path) -> None:
        self.address, self.worker_tmp = address, worker_tmp


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    venv = _worker_venv()
    base = Path(tempfile.mkdtemp(prefix="mmray-", dir="/tmp"))  # short: Ray's socket paths must fit 107 bytes
    home, worker_tmp = base / "w", base / "t"
    home.mkdir()
    worker_tmp.mkdir()
    port = _free_port()
    address = f"127.0.0.1:{port}"
    ray = Path(sys.executable).with_name("ray")
    procs = []
    try:
        procs.append(subprocess.Popen(
            [str(ray), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1", "--num-cpus=1",
             "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={base / 'h'}"],
            env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        _wait_for(ray, address, "node", procs)
        # The second node: its own venv first on PATH, nothing of the project's environment, no checkout around it.
        # The machine's OpenBLAS settings pass (OPENBLAS_CORETYPE picks the kernels: another kernel set rounds
        # the scalar engine's last bits differently, as another CPU model would).
        worker_env = {k: v for k, v in os.environ.items() if k in ("HOME", "LANG") or k.startswith("OPENBLAS_")}
        worker_env.update({"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "VIRTUAL_ENV": str(venv), "TMPDIR": str(worker_tmp),
                           "RAY_USAGE_STATS_ENABLED": "0"})
        procs.append(subprocess.Popen(
            [str(venv / "bin" / "ray"), "start", "--block", f"--address={address}", "--node-ip-address=127.0.0.1",
             "--num-cpus=2", f"--resources={json.dumps({RESOURCE: 4})}", "--disable-usage-stats",
             f"--temp-dir={base / 'n'}"],
            env=worker_env, cwd=home, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        _wait_for(ray, address, RESOURCE, procs)
        yield Cluster(address, worker_tmp)
    finally:
        for proc in reversed(procs):
            _stop(proc)
        shutil.rmtree(base, ignore_errors=True)


def _wait_for(ray: Path, address: str, text: str, procs: list[subprocess.Popen[bytes]]) -> None:
    """Until `ray status` shows `text` (a node, a resource)."""
    deadline = time.monotonic() + 180
    while True:
        status = subprocess.run([str(ray), "status", f"--address={address}"], capture_output=True, text=True,
                                env=ENV, check=False)
        if status.returncode == 0 and text in status.stdout:
            return
        assert all(p.poll() is None for p in procs), "a ray start ended"
        assert time.monotonic() < deadline, status.stdout[-2000:] + status.stderr[-2000:]
        time.sleep(1.0)


def _rows(folder: Path) -> dict[tuple[int, str], dict]:
    """The table's rows by (sample, controller), without the wall time."""
    rows = pq.read_table(folder / "results.parquet").to_pylist()
    return {(r["sample"], r["controller"]): {k: v for k, v in r.items() if k != "wall_s"} for r in rows}


def _same(a: dict, b: dict) -> bool:
    """Equal bit for bit, NaN equal to NaN."""
    return a.keys() == b.keys() and all(
        a[k].keys() == b[k].keys() and all(x == y or (x != x and y != y) for x, y in
                                           ((a[k][c], b[k][c]) for c in a[k])) for k in a)


def test_the_worker_venv_holds_no_workspace_package_and_no_ros(tmp_path: Path) -> None:
    venv = _worker_venv()
    code = ("import importlib.util as u; print([m for m in ('mm_description', 'mm_control', 'mm_sim', 'mm_bringup', "
            "'mm_example_controller', 'rclpy') if u.find_spec(m)])")
    done = subprocess.run([str(venv / "bin" / "python"), "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          env={"PATH": "/usr/bin:/bin"}, check=True, timeout=120)
    assert done.stdout.strip() == "[]"


def test_a_study_on_a_node_without_the_workspace_gives_the_local_table(cluster: Cluster, tmp_path: Path) -> None:
    """Its hardware and trajectory files lie in a folder deleted once the study is submitted."""
    files = tmp_path / "files"
    files.mkdir()
    shutil.copy(ROOT / "src/mm_control/mm_control/trajectories/paper.yaml", files / "path.yaml")
    (files / "bench.yaml").write_text("extends: paper_no_coulomb\nactuators: {coulomb_velocity_scale: 0.08}\n")
    doc = json.loads(json.dumps(STUDY))
    doc["base"].update(trajectory=str(files / "path.yaml"), hardware=str(files / "bench.yaml"))
    study = tmp_path / "cluster.yaml"
    study.write_text(yaml.safe_dump(doc, sort_keys=False))

    cmd = [sys.executable, "-m", "mm_bringup.cli", "study", str(study)]
    local = subprocess.run([*cmd, "--out", str(tmp_path / "local"), "--workers", "2"], capture_output=True, text=True,
                           env=ENV, cwd=tmp_path, timeout=600, check=False)
    assert local.returncode == 0, local.stderr[-3000:]

    out = tmp_path / "remote"
    proc = subprocess.Popen([*cmd, "--out", str(out), "--address", cluster.address, "--resource", f"{RESOURCE}=1"],
                            env=ENV, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "study.yaml").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    shutil.rmtree(files)  # submitted: the study runs from what it carries
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr[-3000:]

    remote = _rows(out)
    assert sorted(remote) == [(s, c) for s in range(3) for c in ("decentralized", "pd_example")]
    assert not any(r["diverged"] for r in remote.values()), [r["reason"] for r in remote.values()]
    assert _same(remote, _rows(tmp_path / "local"))
    # The tasks ran on the second node, from its own copy of the shipped files.
    unpacked = list(cluster.worker_tmp.glob("mm-study-inputs/*/inputs/hardware/bench.yaml"))
    assert unpacked and unpacked[0].read_text().startswith("extends: paper_no_coulomb")
    metrics = json.loads((out / "samples/0000/pd_example/metrics.json").read_text())
    assert metrics["hardware"] == "inputs/hardware/bench.yaml"
