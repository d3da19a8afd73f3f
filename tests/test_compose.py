"""The single-process composition mode (`mm run --compose`, the ``container`` executable).

Claim: hosting every node in one process changes the transport, nothing else. So a composed run
records the same payloads, message for message, as the process-per-node graph with the same
seed (the radio link at 20 % loss, so that its seeded generator is exercised), ends by itself
with the bridge, and keeps the bridge's final loop statistics in the bag; a container stops on
SIGINT with its recorder's bag finalized; a bad ``--nodes`` exits 2 naming the node.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import yaml

from mm_bringup.bag import bag_info
from mm_bringup.bench import bridge_loop_stats
from mm_bringup.orchestration.processes import find_executable, ros_environment
from mm_bringup.orchestration.run import execute
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_bringup.testing import bag_payloads
from mm_description import topics as T
from mm_sim.bridge_config import BridgeConfig

DURATION_S = 2.0


def _run(tmp_path: Path, name: str, *, compose: bool) -> Path:
    preset = tmp_path / "lossy.yaml"
    preset.write_text(yaml.safe_dump({"extends": "paper", "link": {"command_loss": 0.2, "sensor_loss": 0.2}}))
    result = execute(prepare(RunOptions(hardware=str(preset), duration_s=DURATION_S, seed=7, out=tmp_path / name,
                                        progress=False,
                                        analyse=False, compose=compose)))
    assert result.failures == [], result.failures
    expected_processes = {"container"} if compose else {"bridge", "recorder", "trajectory_generator"}
    assert expected_processes <= set(result.exit_codes), result.exit_codes
    return result.out / "bag"


def test_a_composed_run_records_the_payloads_of_the_process_graph(tmp_path: Path) -> None:
    composed, separate = _run(tmp_path, "composed", compose=True), _run(tmp_path, "separate", compose=False)
    a, b = bag_payloads(composed), bag_payloads(separate)
    assert set(a) == set(b)
    ticks = round(DURATION_S * BridgeConfig.control_rate_hz)
    for topic in sorted(set(a) - {T.DIAGNOSTICS.name, T.ROBOT_DESCRIPTION.name}):
        assert len(a[topic]) == len(b[topic]) == ticks, topic
        first = next((i for i, (x, y) in enumerate(zip(a[topic], b[topic])) if x != y), None)
        assert first is None, f"{topic}: message {first} differs"
    # Across processes Fast DDS pads a payload to a multiple of 4 bytes (README, "Where this differs").
    (ua,), (ub,) = a[T.ROBOT_DESCRIPTION.name], b[T.ROBOT_DESCRIPTION.name]
    assert ua == ub[:len(ua)] and not ub[len(ua):].strip(b"\0")
    stats = bridge_loop_stats(composed)
    assert stats["loop.ticks"] == ticks, stats


def _container(args: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen([find_executable("container"), *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def test_a_container_stops_on_sigint_with_its_bag_finalized(tmp_path: Path, ros_domain: int) -> None:
    env = ros_environment(domain_id=ros_domain)
    bag = tmp_path / "bag"
    proc = _container(["--nodes", "recorder", "--ros-args", "-p", f"output:={bag}", "-p", "diagnostics_period:=0.1"],
                      env)
    try:
        deadline = time.monotonic() + 30.0
        while not list(bag.glob("*.mcap")) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()[0]
        time.sleep(0.5)  # a few of its own /diagnostics reach the bag
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert (bag / "metadata.yaml").exists(), out
    assert bag_info(bag).counts.get(T.DIAGNOSTICS.name, 0) >= 1


def test_an_unknown_node_exits_2_and_names_it(tmp_path: Path, ros_domain: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = _container(["--nodes", "bridge,planner"], env)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2, out
    assert "'planner'" in out and "trajectory_generator" in out, out
