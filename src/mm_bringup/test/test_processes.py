"""Process orchestration: start, detect a death, stop with escalating signals."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mm_description.runtime.dds import FASTDDS_PROFILES, PROFILES_VARIABLE
from mm_bringup.orchestration.processes import (NodeSpec, ProcessError, ProcessGroup, parent_death_signal,
                                                ros_environment, run_processes)


def _script(tmp_path: Path, name: str, body: str) -> str:
    path = tmp_path / name
    path.write_text(f"#!{sys.executable}\n{body}\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


def test_environment_isolates_the_run() -> None:
    env = ros_environment(domain_id=77, base={"PATH": "/bin"})
    assert env["ROS_DOMAIN_ID"] == "77"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert sys.prefix in env["AMENT_PREFIX_PATH"].split(os.pathsep)
    assert env[PROFILES_VARIABLE] == str(FASTDDS_PROFILES)
    assert ros_environment(domain_id=77, base={PROFILES_VARIABLE: "/mine.xml"})[PROFILES_VARIABLE] == "/mine.xml"
    with pytest.raises(ProcessError, match="0..232"):
        ros_environment(domain_id=300)


def test_a_dying_node_is_reported_with_its_log(tmp_path: Path) -> None:
    exe = _script(tmp_path, "dies", "import sys; print('about to fail', flush=True); sys.exit(3)")
    with ProcessGroup(env=dict(os.environ), log_dir=tmp_path / "logs") as group:
        node = group.start(NodeSpec(name="dies", executable=exe))
        deadline = time.monotonic() + 10
        died = []
        while not died and time.monotonic() < deadline:
            died = group.poll()
            time.sleep(0.02)
        assert [n.spec.name for n in died] == ["dies"]
        assert node.returncode == 3
        assert "about to fail" in node.tail()
        # the command line carries the ROS arguments a `ros2 run` user would pass
        assert "__node:=dies" in " ".join(node.process.args)


def test_stop_escalates_to_sigterm_when_sigint_is_ignored(tmp_path: Path) -> None:
    body = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nprint('ready', flush=True)\n"
            "time.sleep(60)")
    exe = _script(tmp_path, "stubborn", body)
    group = ProcessGroup(env=dict(os.environ), log_dir=tmp_path / "logs")
    node = group.start(NodeSpec(name="stubborn", executable=exe))
    deadline = time.monotonic() + 10
    while "ready" not in node.tail() and time.monotonic() < deadline:
        time.sleep(0.02)
    codes = group.stop(timeout_s=1.0)
    assert codes == {"stubborn": -signal.SIGTERM}
    assert group.poll() == []  # asked to stop: not a death


def test_unknown_executable_is_a_clear_error(tmp_path: Path) -> None:
    group = ProcessGroup(env=dict(os.environ), log_dir=tmp_path)
    with pytest.raises(ProcessError, match="not found"):
        group.start(NodeSpec(name="x", executable="no-such-executable-mm"))


def test_run_processes_names_each_process_of_a_run_by_its_node(tmp_path: Path) -> None:
    sleeper = _script(tmp_path, "sleeper", "import time\ntime.sleep(30)")
    params = tmp_path / "params.yaml"
    group = ProcessGroup(env=dict(os.environ), log_dir=tmp_path / "logs")
    with group:
        group.start(NodeSpec(name="arm_controller", executable=sleeper, ros_args=("--params-file", str(params))))
        group.start(NodeSpec(name="container", executable=sleeper, args=("--nodes", "bridge,recorder"),
                             ros_args=("--params-file", str(params)), rename=False))
        group.start(NodeSpec(name="elsewhere", executable=sleeper, ros_args=("--params-file", str(tmp_path / "x"))))
        found = run_processes(params)
        assert found == {"arm_controller": group.nodes["arm_controller"].process.pid,
                         "container": group.nodes["container"].process.pid}
    assert run_processes(params) == {}


def test_a_node_gets_sigterm_when_its_supervisor_is_killed(tmp_path: Path) -> None:
    child = _script(tmp_path, "child", "import signal, sys, time\n"
                    "signal.signal(signal.SIGTERM, lambda *_: (print('got SIGTERM', flush=True), sys.exit(0)))\n"
                    "print('ready', flush=True)\ntime.sleep(60)")
    supervisor = _script(tmp_path, "supervisor", "import os, sys, time\nfrom pathlib import Path\n"
                         "from mm_bringup.orchestration.processes import NodeSpec, ProcessGroup\n"
                         "group = ProcessGroup(env=dict(os.environ), log_dir=Path(sys.argv[2]))\n"
                         "group.start(NodeSpec(name='child', executable=sys.argv[1]))\ntime.sleep(60)")
    log = tmp_path / "logs" / "child.log"
    proc = subprocess.Popen([supervisor, child, str(tmp_path / "logs")])
    try:
        deadline = time.monotonic() + 30  # failure bounds, not timings
        while "ready" not in (log.read_text() if log.exists() else "") and time.monotonic() < deadline:
            time.sleep(0.02)
        proc.kill()  # SIGKILL: the supervisor stops nothing itself
        while "got SIGTERM" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert "got SIGTERM" in log.read_text()
    finally:
        proc.kill()
        proc.wait()


def test_only_a_group_started_from_the_main_thread_sets_the_parent_death_signal() -> None:
    assert parent_death_signal() is not None
    from_thread: list[object] = []
    thread = threading.Thread(target=lambda: from_thread.append(parent_death_signal()))
    thread.start()
    thread.join()
    assert from_thread == [None]  # it would fire when that thread ends (prctl(2))


def test_the_wait_for_the_bag_lasts_while_the_recorder_progresses_and_ends_when_it_stalls() -> None:
    from mm_description.runtime.hosted import done_or_stalled

    now, count = [0.0], [0]
    check = done_or_stalled(lambda: count[0] >= 1000, lambda: count[0], idle_s=3.0, clock=lambda: now[0])
    for _ in range(20):  # 10 s of a slow recorder: 5 messages every 0.5 s, never idle for 3 s
        now[0] += 0.5
        count[0] += 5
        assert not check()
    now[0] += 2.9
    assert not check()
    now[0] += 0.2  # 3.1 s without progress
    assert check()
    count[0] = 100
    assert done_or_stalled(lambda: count[0] >= 100, lambda: count[0], idle_s=3.0, clock=lambda: now[0])()
