"""Fault matrix 1: SIGKILL each node of the graph in turn, mid-run, on its own domain.

The policy (mm_bringup.orchestration.run, "death policy"): any node's death ends the run with status 1 and a
message naming the node, its exit code and the tail of its log; no other process may hang (each
exits 0 on the SIGINT that ends the run). When a controller or the trajectory generator dies, the
run goes on for twice the bridge's ``lockstep_timeout_s`` + DEATH_GRACE_S of wall time, so the bag shows
the bridge's watchdog zeroing the missing torques on the first tick without a command; a dead
bridge stops the run at once. The killed recorder (its bag recovered up to the last complete chunk)
is tested in tests/test_graph.py.

The supervisor's own death (SIGKILL of `mm run`, per node or composed) stops every node it started:
each gets SIGTERM from the kernel (parent-death signal, mm_bringup.orchestration.processes) and also sees its parent
gone (mm_description.runtime.process), stops as on a SIGTERM, and the recorder finalizes its bag.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from mm_bringup.bag import bag_info
from mm_bringup.orchestration.graph import node_names, per_tick_topics
from mm_bringup.orchestration.processes import find_executable, run_processes
from mm_bringup.orchestration.run import main_run
from mm_bringup.orchestration.run_config import RunOptions
from mm_description import topics as T
from mm_sim.bridge_config import BridgeConfig

DT_NS = round(1e9 / BridgeConfig.control_rate_hz)  # one tick at the default rate
#: A generous bound on the wall time of a killed run (start-up, 1 s of sim at ~0.3x, grace, stop): no hang.
NO_HANG_S = 150.0
#: A failure bound [s] on the nodes' stop after their supervisor's death (never a timing assertion).
ORPHAN_STOP_S = 20.0
#: Sim seconds of a run that is killed: its bag grows to about 1.6 MB at 125 Hz (80 kB per sim second), so a kill
#: at KILL_AT_BYTES lands in its first fifth, well before the bridge's last tick, however the recorder's
#: flushes (every second of wall time) fall; the run ends on the kill, not on its duration.
RUN_S = 20.0
KILL_AT_BYTES = 300_000


def kill_when_running(name: str, out: Path, *, bag_bytes: int = KILL_AT_BYTES) -> threading.Thread:
    """A thread that SIGKILLs node `name` once the run's bag holds `bag_bytes` (the run is ticking)."""
    def kill() -> None:
        deadline = time.monotonic() + NO_HANG_S
        mcap = out / "bag" / "bag_0.mcap"
        while time.monotonic() < deadline:
            if mcap.exists() and mcap.stat().st_size > bag_bytes:
                pid = run_processes(out / "params.yaml").get(name)
                if pid is not None:
                    os.kill(pid, signal.SIGKILL)
                    return
            time.sleep(0.05)

    thread = threading.Thread(target=kill, daemon=True)
    thread.start()
    return thread


def _run_and_kill(victim: str, options: RunOptions, capsys: pytest.CaptureFixture[str]) -> tuple[int, float, str]:
    """`mm run` with `options` while `victim` is SIGKILLed once it runs: (exit code, wall time [s], its output)."""
    killer = kill_when_running(victim, options.out)  # type: ignore[arg-type]
    start = time.monotonic()
    code = main_run(options)
    wall = time.monotonic() - start
    killer.join(timeout=5)
    return code, wall, capsys.readouterr().out


def _efforts(bag: Path) -> tuple[dict[int, list[float]], dict[str, list[int]]]:
    """(applied effort [N m] by stamp from /ground_truth/joint_states, command stamps by effort topic)."""
    applied: dict[int, list[float]] = {}
    commands: dict[str, list[int]] = {T.WHEEL_EFFORT.name: [], T.ARM_EFFORT.name: []}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in (T.GROUND_TRUTH_JOINT_STATES.name, *commands)]
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if conn.topic == T.GROUND_TRUTH_JOINT_STATES.name:
                applied[stamp] = [float(v) for v in msg.effort]
            else:
                commands[conn.topic].append(stamp)
    return applied, commands


# (killed node, controller, sides whose torque the bridge must zero: indices in WHEEL_JOINTS + ARM_JOINTS)
WHEELS, ARM = [0, 1], [2, 3, 4]
CASES = [
    ("platform_controller", "decentralized", WHEELS + ARM),  # the arm law needs V_des too
    ("arm_controller", "decentralized", ARM),
    ("trajectory_generator", "decentralized", WHEELS + ARM),
    ("computed_torque_controller", "computed_torque", WHEELS + ARM),
]


@pytest.mark.parametrize(("victim", "controller", "zeroed"), CASES, ids=[c[0] for c in CASES])
def test_a_killed_controller_ends_the_run_after_the_watchdog_zeroed_its_torques(
        victim: str, controller: str, zeroed: list[int], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / victim
    options = RunOptions(controller=controller, duration_s=RUN_S, out=out, progress=False,
                         hardware="ideal", analyse=False)
    code, wall, text = _run_and_kill(victim, options, capsys)
    assert code == 1
    assert f"FAILED: node {victim} died with exit code -9" in text, text
    assert wall < NO_HANG_S
    assert json_exit_codes(text) == {}  # every other node exited 0 on the SIGINT that ended the run
    applied, commands = _efforts(out / "bag")
    assert applied, "the bag holds no /ground_truth/joint_states"
    # The watchdog, per dead side: the tick after its last command applies that command, every later tick
    # applies zero torque there. A SIGKILL loses the samples still in flight to some readers and not to
    # others: the bag may miss the last command or two the bridge received, or hold one the bridge did not.
    for topic, joints in ((T.WHEEL_EFFORT.name, WHEELS), (T.ARM_EFFORT.name, ARM)):
        if not set(joints) <= set(zeroed):
            continue
        last = max(commands[topic])  # the last command the bag holds
        zero_from = None  # the first tick of the run's all-zero tail on these joints
        for stamp in sorted(applied, reverse=True):
            if any(applied[stamp][i] != 0.0 for i in joints):
                break
            zero_from = stamp
        assert zero_from is not None, (f"the run stopped before the bridge's watchdog acted on {topic}; the run's "
                                       f"output:\n{text}\nthe bridge's log, last lines:\n{_log_tail(out, 'bridge')}")
        # Zero from the second tick after the last recorded command on (the first applies it); one tick earlier
        # if the bridge never received that command, one or two ticks later if the bag missed commands.
        assert last + DT_NS <= zero_from <= last + 4 * DT_NS, (topic, last, zero_from)
    if zeroed == ARM:  # the surviving platform controller's wheel torques still reach the motors
        last = max(commands[T.ARM_EFFORT.name])
        assert any(applied[s][0] != 0.0 for s in applied if s > last + DT_NS)


def _log_tail(out: Path, node: str, lines: int = 40) -> str:
    """The last `lines` lines of `node`'s log in the run folder `out` (what a failure leaves in the test's output)."""
    try:
        return "\n".join((out / "logs" / f"{node}.log").read_text(errors="replace").splitlines()[-lines:])
    except OSError as err:
        return f"(no log: {err})"


def json_exit_codes(summary: str) -> dict[str, str]:
    """Nodes other than the killed one that the summary reports as exiting non-zero."""
    bad = {}
    for line in summary.splitlines():
        if line.startswith("FAILED: node ") and " exited with code " in line:
            bad[line.split()[2]] = line
    return bad


def test_a_killed_bridge_ends_the_run_at_once_and_the_bag_is_still_analysed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bridge"
    options = RunOptions(duration_s=RUN_S, out=out, progress=False, hardware="ideal")
    code, wall, text = _run_and_kill("bridge", options, capsys)
    assert code == 1
    assert "FAILED: node bridge died with exit code -9" in text, text
    assert json_exit_codes(text) == {}
    assert wall < NO_HANG_S
    assert (out / "metrics.json").exists()  # the recorder finalized the bag; it was analysed


def _alive(pid: int) -> bool:
    """Whether process `pid` runs (a zombie, dead but not yet reaped by its new parent, does not)."""
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("compose", [False, True], ids=["per_node", "composed"])
def test_a_killed_supervisor_leaves_no_node_running_and_the_bag_finalized(compose: bool, ros_domain: int,
                                                                          tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [find_executable("mm"), "run", "--duration", str(RUN_S), "--hardware", "ideal", "--out", str(out),
           "--domain-id", str(ros_domain), "--no-progress", *(["--compose"] if compose else [])]
    expected = {"container"} if compose else set(node_names("decentralized"))
    with (tmp_path / "mm.log").open("w") as log:
        mm = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    pids: dict[str, int] = {}
    try:
        deadline = time.monotonic() + NO_HANG_S
        mcap = out / "bag" / "bag_0.mcap"
        while time.monotonic() < deadline and mm.poll() is None:
            if mcap.exists() and mcap.stat().st_size > KILL_AT_BYTES:  # the bridge is stepping
                pids = run_processes(out / "params.yaml")
                break
            time.sleep(0.05)
        assert set(pids) == expected, (pids, (tmp_path / "mm.log").read_text())
        mm.kill()  # SIGKILL: `mm run` stops nothing itself
        mm.wait()
        deadline = time.monotonic() + ORPHAN_STOP_S
        while any(_alive(p) for p in pids.values()) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert {n for n, p in pids.items() if _alive(p)} == set()
        # Finalized, not only recoverable: the recorder got SIGTERM and closed the bag (metadata.yaml).
        counts = bag_info(out / "bag").counts
        assert all(counts.get(topic, 0) > 0 for topic in per_tick_topics("decentralized")), counts
    finally:
        if mm.poll() is None:
            mm.kill()
        for pid in pids.values():
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)

