"""The simulated robot and the controllers' model, set apart end to end (`mm run --robot/--model`).

- every parameter a node declares is in mm_bringup.orchestration.graph's list, which `mm run` checks --param against;
- a bad override or an undeclared --param exits 2 before any node starts, naming the nearest key;
- d = 0.05 (eq. 14) in plant, generator and controllers: V3 (eq. 38) from truth never increases on the
  exact-model plant, and params.yaml, run.json and metrics.json record robot and model apart.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from mm_bringup.analysis import tracking
from mm_bringup.orchestration.graph import declared_parameters
from mm_bringup.orchestration.run import execute
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_control.gains import load_gains
from mm_description.params import from_dict
from mm_sim.bridge_config import BridgeConfig

LIST_PARAMETERS = """
import json, rclpy
rclpy.init()
from functools import partial
from mm_control import registry
from mm_control.nodes.controller_node import ControllerHost
from mm_control.nodes.trajectory_generator import TrajectoryGeneratorNode
from mm_sim.nodes.bridge import Bridge
from mm_bringup.nodes.recorder import Recorder
out = {}
hosts = [partial(ControllerHost, spec.name, n) for spec in registry.controllers().values() for n in spec.node_names]
for cls in (*hosts, TrajectoryGeneratorNode, Bridge, Recorder):
    node = cls()
    out[node.get_name()] = sorted(node._parameters)
    node.destroy_node()
rclpy.shutdown()
print("PARAMETERS " + json.dumps(out))
"""


def test_the_list_of_declared_parameters_is_what_the_live_nodes_declare(tmp_path: Path, ros_domain: int) -> None:
    env = {**__import__("os").environ, "ROS_DOMAIN_ID": str(ros_domain)}
    done = subprocess.run([sys.executable, "-c", LIST_PARAMETERS], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    live = json.loads(done.stdout.split("PARAMETERS ", 1)[1])
    from mm_control.registry import controller_nodes

    assert set(live) == {*controller_nodes(), "trajectory_generator", "bridge", "recorder"}
    for node, names in live.items():
        assert set(names) == declared_parameters(node), node


def mm_run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mm_bringup.cli", "run", "--no-progress", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120, check=False)


@pytest.mark.parametrize(("args", "names"), [
    (("--param", "platform_controller.d:=0.05"), ("platform_controller.d", "did you mean 'model.d'")),
    (("--param", "bridge.model.d:=0.05"), ("bridge.model.d", "did you mean 'robot.d'")),
    (("--robot", "mas_scale=1.1"), ("--robot.mas_scale", "did you mean 'mass_scale'")),
    (("--model", "m1=-1"), ("--model.m1", "> 0")),
    (("--model", "mass_scale=0"), ("--model.mass_scale", "a scale > 0")),
    (("--robot", "no_such_file.yaml"), ("--robot", "KEY=VALUE")),
    # Options checked against the ranges the bridge declares, before any node starts.
    (("--control-rate", "0"), ("--control-rate", "[1, 10000]")),
    (("--control-rate", "1e9"), ("--control-rate", "[1, 10000]")),
    (("--seed", "-1"), ("--seed", "[0, 2147483647]")),
    (("--param", "bridge.physics_rate_hz:=700"), ("--param bridge.physics_rate_hz", "whole multiple")),
    (("--param", "platform_controller.kx:=0"), ("--param platform_controller.kx", "> 0")),
])
def test_a_bad_override_exits_2_before_any_node_starts(tmp_path: Path, args: tuple[str, ...],
                                                       names: tuple[str, ...]) -> None:
    done = mm_run(*args, "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert done.returncode == 2, done.stdout + done.stderr
    for name in names:
        assert name in done.stderr
    assert not (tmp_path / "run").exists()


def test_a_robot_file_and_relative_forms_resolve_in_order(tmp_path: Path) -> None:
    (tmp_path / "robot.yaml").write_text("m3: 0.3\npayload_mass: 0.1\n")
    run = prepare(RunOptions(robot=(str(tmp_path / "robot.yaml"), "m3_scale=2"), model=("mass_scale=1.1",),
                             out=tmp_path / "r"))
    assert run.info["robot"]["m3"] == pytest.approx(0.6) and run.info["robot"]["payload_mass"] == 0.1
    assert run.info["model"]["m3"] == pytest.approx(0.22) and run.info["model"]["payload_mass"] == 0.0
    assert run.node_parameters["bridge"]["robot"]["m3"] == pytest.approx(0.6)
    for node in ("trajectory_generator", "platform_controller", "arm_controller"):  # the run's model nodes
        assert run.node_parameters[node]["model"]["m_v"] == pytest.approx(2.2)


def test_d_005_end_to_end_V3_never_increases_on_the_exact_model_plant(tmp_path: Path) -> None:
    """Eq. 14 with C 5 cm ahead of the axle in every node; the exact V_des (eq. 17 and its derivative)."""
    result = execute(prepare(RunOptions(plant="model", hardware="ideal", robot=("d=0.05",), model=("d=0.05",),
                                        duration_s=1.0, out=tmp_path / "run", progress=False)))
    assert not result.failures, result.failures
    params = yaml.safe_load((tmp_path / "run" / "params.yaml").read_text())
    assert params["bridge"]["ros__parameters"]["robot"]["d"] == 0.05
    for node in ("trajectory_generator", "platform_controller", "arm_controller"):
        assert params[node]["ros__parameters"]["model"]["d"] == 0.05
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    for doc in (info, metrics):
        assert doc["robot"]["d"] == doc["model"]["d"] == 0.05
    run = tracking.load_run(tmp_path / "run" / "bag")
    V3 = tracking.lyapunov_series(run, K=load_gains().arm.K, params=from_dict(info["robot"]))["V3"]
    assert np.isfinite(V3).all() and len(V3) == round(1.0 * BridgeConfig.control_rate_hz)
    assert np.all(np.diff(V3) <= 0.0), f"largest increase {np.diff(V3).max():.3g} J"
    assert V3[-1] < 0.1 * V3[0]
