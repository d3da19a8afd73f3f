"""``experiment.launch.py`` run with launch's Python API (what ``ros2 launch`` does), on its own domain.

Skipped where `launch_ros` is not importable (it is not on PyPI; docs/graph.md, "ros2 launch", says
how these were run here). Each launch runs in a subprocess (LaunchService wants the main thread and
installs its own signal handlers) and is checked by its exit status, its log and its bag:
the end of the run ends the launch with the bag finalized; a killed node, a recorder that cannot
record or a bad argument fail it naming the cause; a killed launch leaves no node running.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("launch_ros")

from launch.launch_description_sources import get_launch_description_from_python_launch_file

from mm_bringup.bag import bag_info
from mm_bringup.orchestration.graph import node_names
from mm_bringup.orchestration.launch_args import CONTROLLERS, PLANTS, REPLACEABLE, trajectory_names
from mm_bringup.orchestration.run_checks import check_counts
from mm_bringup.testing.launches import LAUNCH_FILE, LAUNCH_TIMEOUT_S, finish, start_launch
from mm_sim.bridge_config import BridgeConfig
from mm_sim.config import PRESET_NAMES

DECENTRALIZED = set(node_names("decentralized"))
#: The nodes' stop [s] (a failure bound, never a timing assertion).
GONE_TIMEOUT_S = 20.0


def domain_nodes(domain: int) -> dict[str, int]:
    """{node name: pid} of the live node processes (``__node:=`` remapping) on ROS domain `domain`."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().decode(errors="ignore").split("\0")
            env = (entry / "environ").read_bytes().decode(errors="ignore").split("\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        names = [a.split(":=", 1)[1] for a in argv if a.startswith("__node:=")]
        if names and f"ROS_DOMAIN_ID={domain}" in env and state != "Z":
            found[names[0]] = int(entry.name)
    return found


def wait_until_ticking(bag: Path, proc: subprocess.Popen[str], *, size: int = 300_000) -> None:
    """Until the bag's first file holds `size` bytes (the bridge is stepping); fails if the launch ends first."""
    deadline = time.monotonic() + LAUNCH_TIMEOUT_S
    while time.monotonic() < deadline and proc.poll() is None:
        files = list(bag.glob("*_0.mcap"))
        if files and files[0].stat().st_size > size:
            return
        time.sleep(0.05)
    pytest.fail(f"the run was not recording (launch status {proc.poll()})")


def test_the_help_of_every_argument_lists_its_allowed_values() -> None:
    arguments = {a.name: a.description for a in get_launch_description_from_python_launch_file(
        str(LAUNCH_FILE)).get_launch_arguments()}
    for name, allowed in (("controller", CONTROLLERS), ("hardware", PRESET_NAMES), ("plant", PLANTS),
                          ("trajectory", trajectory_names()), ("record", ("true", "false"))):
        assert all(value in arguments[name] for value in allowed), (name, arguments[name])
    assert "paper_no_coulomb" in arguments["hardware"]
    assert all(node in arguments["without"] for node in REPLACEABLE) and "65535" in arguments["foxglove"]


def test_the_launch_ends_with_the_run_and_its_bag_finalized(ros_domain: int, tmp_path: Path) -> None:
    proc = start_launch(ros_domain, tmp_path, "duration_s:=0.5", "hardware:=ideal", "plant:=model",
                        f"bag:={tmp_path / 'bag'}")
    code, log = finish(proc, tmp_path)
    assert code == 0, log
    assert "run complete" in log
    ticks = round(0.5 * BridgeConfig.control_rate_hz)
    assert bag_info(tmp_path / "bag").counts["/clock"] == ticks  # finalized (metadata.yaml), every tick
    assert check_counts(tmp_path / "bag", "decentralized") == []
    assert domain_nodes(ros_domain) == {}


def test_without_the_recorder_the_bridge_ends_the_launch(ros_domain: int, tmp_path: Path) -> None:
    proc = start_launch(ros_domain, tmp_path, "duration_s:=0.5", "hardware:=ideal", "plant:=model",
                        "record:=false", "controller:=computed_torque")
    code, log = finish(proc, tmp_path)
    assert code == 0, log
    assert "run complete" in log and "[recorder" not in log


def test_a_killed_node_fails_the_launch_naming_it(ros_domain: int, tmp_path: Path) -> None:
    proc = start_launch(ros_domain, tmp_path, "duration_s:=6", "hardware:=ideal", f"bag:={tmp_path / 'bag'}")
    wait_until_ticking(tmp_path / "bag", proc)
    os.kill(domain_nodes(ros_domain)["platform_controller"], signal.SIGKILL)
    code, log = finish(proc, tmp_path)
    assert code == 1, log
    assert "node platform_controller exited with code -9 (killed by SIGKILL) before the end of the run" in log
    assert bag_info(tmp_path / "bag").counts["/clock"] > 0  # the others stopped cleanly: the bag is finalized


def test_a_recorder_that_cannot_record_fails_the_launch(ros_domain: int, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "keep.txt").write_text("not a bag")
    code, log = finish(start_launch(ros_domain, tmp_path, "hardware:=ideal", f"bag:={bag}"), tmp_path)
    assert code == 1, log
    assert "node recorder exited with code 2 before the end of the run" in log
    assert "exists and is not empty" in log
    assert sorted(p.name for p in bag.iterdir()) == ["keep.txt"]


@pytest.mark.parametrize(("argument", "allowed"), [
    ("controller:=pid", "allowed: " + " | ".join(CONTROLLERS)),
    ("hardware:=papr", "allowed: " + " | ".join(PRESET_NAMES)),
    ("seed:=x", "allowed: an integer in [0, 2147483647]"),
    ("without:=bridge", "allowed: one of platform_controller, arm_controller"),
    ("foxglove:=70000", "allowed: a TCP port in [1, 65535]"),
])
def test_a_bad_argument_fails_the_launch_before_any_node_starts(argument: str, allowed: str, ros_domain: int,
                                                                 tmp_path: Path) -> None:
    code, log = finish(start_launch(ros_domain, tmp_path, argument, f"bag:={tmp_path / 'bag'}"), tmp_path)
    assert code == 1, log
    assert allowed in log
    assert "process started" not in log and not (tmp_path / "bag").exists()


def test_a_killed_launch_leaves_no_node_running_and_the_bag_finalized(ros_domain: int, tmp_path: Path) -> None:
    proc = start_launch(ros_domain, tmp_path, "duration_s:=6", "hardware:=ideal", f"bag:={tmp_path / 'bag'}")
    try:
        wait_until_ticking(tmp_path / "bag", proc)
        assert set(domain_nodes(ros_domain)) == DECENTRALIZED
        proc.kill()  # SIGKILL: launch stops nothing; each node sees its parent gone
        proc.wait()
        deadline = time.monotonic() + GONE_TIMEOUT_S
        while domain_nodes(ros_domain) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert domain_nodes(ros_domain) == {}
        assert bag_info(tmp_path / "bag").counts["/clock"] > 0  # finalized: the recorder stopped as on SIGTERM
    finally:
        for pid in domain_nodes(ros_domain).values():
            os.kill(pid, signal.SIGKILL)


#: A node outside the run: a writer on the wheel effort topic, held until the process is stopped.
STRAY = """
import rclpy, time
from sensor_msgs.msg import JointState
from mm_description import topics
rclpy.init()
node = rclpy.create_node('stray_writer')
node.create_publisher(JointState, topics.WHEEL_EFFORT.name, 10)
while True:
    time.sleep(1.0)
"""


def test_a_stray_writer_on_a_command_topic_fails_the_launch_naming_the_topic(ros_domain: int, tmp_path: Path) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    stray = subprocess.Popen([sys.executable, "-c", STRAY], env=env)
    try:
        code, log = finish(start_launch(ros_domain, tmp_path, "duration_s:=0.5", "hardware:=ideal", "plant:=model",
                                        f"bag:={tmp_path / 'bag'}"), tmp_path)
    finally:
        stray.kill()
        stray.wait(timeout=30)
    assert code == 1, log
    assert "FAILED: 2 publishers on /mm/platform/wheel_effort, the run's graph has 1" in log
    assert "run complete" not in log


VERDICT = re.compile(r"real-time verdict \(\w+\): (?P<status>within budget|degraded|failed): "
                     r"stale commands [\d.]+ % \((?P<stale>\d+) of (?P<ticks>\d+) ticks\), "
                     r"missed deadlines [\d.]+ % \((?P<missed>\d+)\)")


@pytest.mark.parametrize("budget", ["on", "off"])
def test_a_realtime_launch_ends_with_the_verdict_of_its_counts_and_its_exit_status(budget: str, ros_domain: int,
                                                                                  tmp_path: Path) -> None:
    from mm_bringup.orchestration.run_checks import FAILED, RealtimeVerdict, bridge_report

    code, log = finish(start_launch(ros_domain, tmp_path, "duration_s:=1", "plant:=model", "realtime:=true",
                                    f"realtime_budget:={budget}", f"bag:={tmp_path / 'bag'}"), tmp_path)
    report = bridge_report(tmp_path / "bag")
    verdict = RealtimeVerdict("", int(report["rt.stepped_ticks"]), int(report["rt.stale_ticks"]),
                              int(report["rt.missed_ticks"]))
    found = VERDICT.search(log)
    assert found is not None, log
    assert (found["status"], int(found["stale"]), int(found["missed"])) == (verdict.status, verdict.stale,
                                                                           verdict.missed), log
    diverged = "the run diverged" in log
    assert code == (1 if diverged or (budget == "on" and verdict.status == FAILED) else 0), log
