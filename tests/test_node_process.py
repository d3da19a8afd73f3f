"""Every node process stops cleanly on SIGINT and on SIGTERM (mm_description.runtime.process).

The node is started on its own ROS domain and signalled once it is up and idle (no traffic: the
executor waits in C++, where only the signal poll runs Python). Exit status 0, no traceback, within
a failure bound. Each executable's SIGINT is also what every other topic-level test ends with.
A node whose parent dies without stopping it (a killed launch, `ros2 run` or script) stops by itself: ours, and the
example of a user's node (mm_description.runtime.parent.watch_parent); the documented script stops the example.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mm_bringup.testing import STOP_TIMEOUT_S, stack_dump, start_nodes

from mm_bringup.orchestration.processes import find_executable

READY_TIMEOUT_S = 60.0  # a failure bound for start-up, never a timing assertion
#: executable, extra parameters, the log line that says it is up
NODES = {
    "trajectory_generator": ([], "ready:"),
    "computed_torque_controller": ([], "ready:"),
    "bridge": (["plant:=model", "hardware:=ideal", "mode:=lockstep", "duration_s:=600.0"], "bridge: plant"),
}


def _start(name: str, domain: int) -> tuple[subprocess.Popen[str], list[str], threading.Event, threading.Thread]:
    params, ready_text = NODES[name]
    proc = start_nodes({name: params}, domain, params=())[name]
    lines: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if ready_text in line:
                ready.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    return proc, lines, ready, reader


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("name", list(NODES))
def test_an_idle_node_process_exits_0_on_its_stop_signal(name: str, stop_signal: signal.Signals,
                                                          ros_domain: int) -> None:
    proc, lines, ready, reader = _start(name, ros_domain)
    try:
        assert ready.wait(READY_TIMEOUT_S), f"{name} did not start:\n{''.join(lines)}"
        time.sleep(0.5)  # idle: past the first poll periods of the executor
        proc.send_signal(stop_signal)
        try:
            code = proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            dump = stack_dump(proc.pid)
            pytest.fail(f"{name} did not exit {STOP_TIMEOUT_S} s after {stop_signal.name}:\n{''.join(lines)}\n{dump}")
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    reader.join(timeout=10)  # it ends at the end of the output
    output = "".join(lines)
    assert code == 0, f"{name} exited {code} on {stop_signal.name}:\n{output}"
    assert "Traceback" not in output, output


#: A parent that starts the node given as argv[1:] (output to $NODE_LOG), prints its pid and waits: no
#: parent-death signal, as a launch, `ros2 run` or a shell starts a node. By kind: a Python process, a script.
PARENTS = {
    "python": [sys.executable, "-c", """
import os, subprocess, sys, time
with open(os.environ["NODE_LOG"], "w") as log:
    node = subprocess.Popen(sys.argv[1:], stdout=log, stderr=subprocess.STDOUT)
print(node.pid, flush=True)
time.sleep(600)
"""],
    "script": ["bash", "-c", '"$@" > "$NODE_LOG" 2>&1 & echo $!; wait', "bash"],
}
#: Our node, and the example of a user's node (docs/extending.md), each with the log line that says it is up.
ORPHANS = {"trajectory_generator": "ready:", "pd_arm_controller": "ready:"}


@pytest.mark.parametrize("kind", list(PARENTS))
@pytest.mark.parametrize("name", list(ORPHANS))
def test_a_node_whose_parent_is_killed_stops_by_itself(name: str, kind: str, ros_domain: int, tmp_path: Path) -> None:
    log = tmp_path / "node.log"
    log.touch()
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), NODE_LOG=str(log))
    parent = subprocess.Popen([*PARENTS[kind], find_executable(name), "--ros-args"], env=env,
                              stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    pid = int(parent.stdout.readline())
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while ORPHANS[name] not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert ORPHANS[name] in log.read_text(), log.read_text()
        parent.kill()  # SIGKILL: the node is re-parented and nobody signals it
        parent.wait()
        deadline = time.monotonic() + STOP_TIMEOUT_S
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(pid), f"the node still runs {STOP_TIMEOUT_S} s after its parent's death:\n{stack_dump(pid)}"
    finally:
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()
    output = log.read_text()
    assert "exited: stopping" in output and "Traceback" not in output, output


#: docs/extending.md's script: the example node in the background, stopped by its pid with SIGTERM once the run
#: is over (here: once it is up). Prints the node's exit status.
SCRIPT = """
set -eu
pd_arm_controller > "$NODE_LOG" 2>&1 &
pd=$!
trap 'kill -TERM "$pd" 2>/dev/null || true' EXIT
until grep -q "ready:" "$NODE_LOG"; do sleep 0.05; done
kill -TERM "$pd"; wait "$pd" && echo "exit $?"
"""


def test_the_documented_script_stops_the_example_node_with_status_0(ros_domain: int, tmp_path: Path) -> None:
    log = tmp_path / "node.log"
    log.touch()
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), NODE_LOG=str(log))
    script = subprocess.run(["bash", "-c", SCRIPT], env=env, capture_output=True, text=True,
                            timeout=READY_TIMEOUT_S + STOP_TIMEOUT_S)
    assert (script.returncode, script.stdout) == (0, "exit 0\n"), (script.stdout, script.stderr, log.read_text())
    assert "Traceback" not in log.read_text(), log.read_text()


def _alive(pid: int) -> bool:
    """Whether process `pid` runs (not a zombie waiting for its new parent to reap it)."""
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
