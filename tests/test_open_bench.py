"""A user's controller, registered from its own package, runs everywhere the paper's laws run: `mm controllers`,
`mm run` (a process per node, and composed), `mm study` paired with the paper's law (the paper's law on the
batched engine; this one has no batched step, so the scalar engine runs it) and `mm compare`.

The package is written to a temporary folder as pip would install it (a module, its gains file, a
``.dist-info`` with its ``mm.controllers`` entry point) and put on PYTHONPATH of the commands alone: nothing of
it stays in the environment after the test.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from mm_sim.bridge_config import BridgeConfig

LAW = '''
"""bench_pd: the paper's platform node and a PD arm node with gravity compensation, tau = G(q) + Kp e + Kd e_dot."""
from pathlib import Path

import numpy as np
from mm_control.controller import ARM_REFERENCE, JOINT_EFFORT, ControllerNode, ControllerSpec, NodeOutput
from mm_control.decentralized import CONTROLLER as PAPER
from mm_control.decentralized import PLATFORM_NODE
from mm_control.gains import GainSpec


class GravityPD:
    def __init__(self, model, gains):
        self.model, self.kp, self.kd = model, np.diag(gains["Kp"]), np.diag(gains["Kd"])

    def step(self, x, shared=None):
        G = np.asarray(self.model.terms_nu(x.q, x.nu).G_bar)[2:]
        e, e_dot = x.arm_ref.q_r_des - x.q[3:], x.arm_ref.q_r_des_dot - x.nu[2:]
        return NodeOutput(tau_r=G + self.kp * e + self.kd * e_dot)

    def describe(self):
        return f"Kp={self.kp.tolist()}, Kd={self.kd.tolist()}"


CONTROLLER = ControllerSpec(
    name="bench_pd", summary="paper platform + gravity-compensated PD arm (a test's package)",
    nodes=(PAPER.node(PLATFORM_NODE),
           ControllerNode("bench_arm", reads=(ARM_REFERENCE,), writes=(JOINT_EFFORT,), gains=("Kp", "Kd"),
                          build=GravityPD)),
    gain_schema={**{n: PAPER.gain_schema[n] for n in PAPER.node(PLATFORM_NODE).gains},
                 "Kp": GainSpec("Kp", 3, "N m/rad", 1000.0, "proportional gain"),
                 "Kd": GainSpec("Kd", 3, "N m s/rad", 100.0, "derivative gain")},
    gains_file=Path(__file__).with_name("bench_pd_gains.yaml"))
'''
GAINS = {"platform_controller": {"ros__parameters": {"kx": 1.5, "k1": 6.5, "k2": 1.2, "K_dv": [3.9, 0.09],
                                                     "K": [17.5, 25.0, 15.2]}},
         "bench_arm": {"ros__parameters": {"Kp": [40.0, 40.0, 20.0], "Kd": [4.0, 4.0, 2.0]}}}


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    site = tmp_path_factory.mktemp("site")
    (site / "bench_pd_law.py").write_text(LAW, encoding="utf-8")
    (site / "bench_pd_gains.yaml").write_text(yaml.safe_dump(GAINS), encoding="utf-8")
    info = site / "bench_pd_law-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: bench-pd-law\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text("[mm.controllers]\nbench_pd = bench_pd_law:CONTROLLER\n", encoding="utf-8")
    path = os.pathsep.join(filter(None, (str(site), os.environ.get("PYTHONPATH"))))
    return {**os.environ, "PYTHONPATH": path, "RAY_USAGE_STATS_ENABLED": "0", "MM_PROGRESS": "0"}


def mm(env: dict[str, str], *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mm_bringup.cli", *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=600, check=False)


def test_the_users_controller_is_listed_with_its_nodes(env: dict[str, str], tmp_path: Path) -> None:
    done = mm(env, "controllers", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "bench_pd: paper platform + gravity-compensated PD arm" in done.stdout
    assert "bench_arm: reads odom, joint_states, arm_reference; writes joint_effort; gains Kp, Kd" in done.stdout


@pytest.mark.parametrize("compose", [False, True], ids=["node_processes", "composed"])
def test_the_users_controller_runs_the_graph(env: dict[str, str], tmp_path: Path, ros_domain: int,
                                             compose: bool) -> None:
    out = tmp_path / "run"
    done = mm(env, "run", "--controller", "bench_pd", "--plant", "model", "--duration", "0.4", "--no-progress",
              "--domain-id", str(ros_domain), "--out", str(out), *(["--compose"] if compose else []), cwd=tmp_path)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["controller"] == "bench_pd" and metrics["ticks"] == round(0.4 * BridgeConfig.control_rate_hz)
    log = (out / "logs" / ("container.log" if compose else "bench_arm.log")).read_text(encoding="utf-8")
    assert "ready: Kp=[40.0, 40.0, 20.0], Kd=[4.0, 4.0, 2.0], armature=True (controller bench_pd)" in log
    compared = mm(env, "compare", str(out), cwd=tmp_path)
    assert compared.returncode == 0, compared.stderr
    assert "bench_pd" in compared.stdout


def test_a_study_pairs_the_users_controller_with_the_papers(env: dict[str, str], tmp_path: Path) -> None:
    study = {"name": "open", "seed": 1, "samples": 2, "controllers": ["decentralized", "bench_pd"],
             "base": {"plant": "model", "hardware": "paper_no_coulomb", "duration": 0.5},
             "vary": {"model.mass_scale": {"uniform": [0.95, 1.05]}, "gains.bench_arm.Kp[2]": {"uniform": [10, 30]}}}
    path = tmp_path / "open.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False), encoding="utf-8")
    done = mm(env, "study", str(path), "--out", str(tmp_path / "out"), "--workers", "1", cwd=tmp_path)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert sorted((r["sample"], r["controller"]) for r in rows) == [
        (0, "bench_pd"), (0, "decentralized"), (1, "bench_pd"), (1, "decentralized")]
    assert not any(r["diverged"] for r in rows)
    summary = (tmp_path / "out" / "summary.md").read_text(encoding="utf-8")
    assert "## Paired comparison: decentralized and bench_pd" in summary
    # the varied gain is the user's node's, in the sample's own gains file
    gains = yaml.safe_load((tmp_path / "out" / "samples" / "0001" / "bench_pd" / "gains.yaml").read_text())
    assert 10.0 <= gains["bench_arm"]["ros__parameters"]["Kp"][2] <= 30.0
    # the in-process sample is the graph's run of it, bit for bit
    rerun = mm(env, "study", "rerun", str(tmp_path / "out"), "1", "--controller", "bench_pd", cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stdout[-2000:] + rerun.stderr[-3000:]
    assert "metrics.json equals the study's row for sample 1 / bench_pd" in rerun.stdout


def test_the_launch_file_runs_the_users_controller(env: dict[str, str], tmp_path: Path, ros_domain: int) -> None:
    """``controller:=bench_pd``: the launch file takes the user's law, starts its nodes and ends with the run, the
    bag holding one command of each of its nodes per tick (needs launch and launch_ros)."""
    pytest.importorskip("launch_ros")
    from mm_bringup.bag import bag_info
    from mm_bringup.testing.launches import finish, start_launch

    proc = start_launch(ros_domain, tmp_path, "controller:=bench_pd", "duration_s:=0.4", "plant:=model",
                        f"bag:={tmp_path / 'bag'}", env=env)
    code, log = finish(proc, tmp_path)
    assert code == 0, log
    assert "run complete" in log and "bench_arm" in log
    counts = bag_info(tmp_path / "bag").counts
    ticks = round(0.4 * BridgeConfig.control_rate_hz)
    assert counts["/clock"] == counts["/mm/arm/joint_effort"] == counts["/mm/platform/wheel_effort"] == ticks

