"""Real-time mode under load (`mm run --realtime` with busy-loop processes hogging the CPU).

Claims: the verdict on the stale-command and missed-deadline shares states the measured shares and sets the exit
status (mm_bringup.orchestration.run_checks), on a fast machine as on a slow one; the plant follows the wall clock, it
never waits for a late loop (it falls behind only by what computing it costs beyond real time, on a CPU too slow for
it); every tick is either published or counted as missed; every message the bridge published is in the bag or counted as
lost (metrics.json ``lost``). Behaviour, not speed: how many ticks are late depends on the machine, the consistency of
the counts does not.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from mm_bringup.bag import bag_info
from mm_bringup.orchestration.run import execute
from mm_bringup.orchestration.run_checks import DEGRADED, FAILED, PUBLISHED, WITHIN, RealtimeVerdict, bridge_report
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_control.registry import DEFAULT
from mm_description import topics as T

DURATION_S, RATE_HZ = 3.0, 500.0
BRIDGE_TOPICS = (T.CLOCK.name, T.JOINT_STATES.name, T.ODOM.name, T.GROUND_TRUTH_ODOM.name,
                 T.GROUND_TRUTH_JOINT_STATES.name)


@pytest.fixture
def cpu_hog() -> Iterator[None]:
    """Two busy-loop processes for the duration of the test, stopped (by their own ids) after it."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait(timeout=30)


def test_a_realtime_run_under_load_keeps_to_the_wall_clock_and_counts_every_loss(tmp_path: Path,
                                                                                  cpu_hog: None) -> None:
    # The budget off: this test is about the counts; the verdict and a divergence have their own test below.
    result = execute(prepare(RunOptions(duration_s=DURATION_S, control_rate_hz=RATE_HZ, realtime=True,
                                        out=tmp_path / "run", progress=False, realtime_budget=False)))
    assert [f for f in result.failures if not f.startswith("the run diverged: ")] == [], result.failures
    bag = result.out / "bag"
    report = bridge_report(bag)
    ticks = round(DURATION_S * RATE_HZ)
    # The plant stepped every period of the run, not one per (late) wake-up.
    assert int(report["rt.stepped_ticks"]) == int(report["ticks"]) == ticks, report
    sim, wall, stepping = (float(report[k]) for k in ("rt.sim_s", "rt.wall_s", "rt.step_wall_s"))
    # The bridge never waits while behind: the wall time beyond the sim time is time spent computing the plant
    # (a CPU that cannot compute it in real time), not time lost to the schedule.
    assert wall <= sim + stepping + 0.1 * sim, report
    if stepping < 0.5 * sim:  # the plant computed at least twice as fast as real time: it kept to the clock
        assert 0.9 <= float(report["rt.sim_over_wall"]) <= 1.1, report
    published, missed = int(report["rt.published_ticks"]), int(report["rt.missed_ticks"])
    assert published + missed == ticks, report
    assert 0 <= int(report["rt.stale_ticks"]) <= ticks
    assert int(report["loop.missed_deadlines"]) == missed
    # Each bridge topic: every published message is in the bag or counted as lost.
    counts = bag_info(bag).counts
    metrics = json.loads((result.out / "metrics.json").read_text())
    for topic in BRIDGE_TOPICS:
        assert int(report[PUBLISHED + topic]) == published, topic
        assert counts.get(topic, 0) + metrics["lost"][topic] == published, (topic, counts, metrics["lost"])
    assert metrics["realtime"]["stepped_ticks"] == ticks
    assert metrics["realtime"]["sim_over_wall"] == float(report["rt.sim_over_wall"])
    lost = {t: n for t, n in metrics["lost"].items() if n}
    assert all(any(t in w and "lost" in w for w in result.warnings) for t in lost), (lost, result.warnings)


def _bag(path: Path, *, clock: int, joint_states: int, published: int) -> Path:
    """A bag of `clock` /clock and `joint_states` /joint_states messages and the bridge's final report
    saying it published `published` of each."""
    from rosbags.typesys import Stores, get_typestore

    from mm_bringup.bag import BagWriter, QosProfile

    store = get_typestore(Stores.ROS2_JAZZY)
    Time, Clock = store.types["builtin_interfaces/msg/Time"], store.types["rosgraph_msgs/msg/Clock"]
    Header, JointState = store.types["std_msgs/msg/Header"], store.types["sensor_msgs/msg/JointState"]
    KeyValue, Status = store.types["diagnostic_msgs/msg/KeyValue"], store.types["diagnostic_msgs/msg/DiagnosticStatus"]
    Array = store.types["diagnostic_msgs/msg/DiagnosticArray"]
    writer = BagWriter(str(path))
    for topic in (T.CLOCK, T.JOINT_STATES, T.DIAGNOSTICS):
        writer.add_topic(topic.name, topic.type, offered_qos_profiles=[QosProfile.from_topic(topic)])
    for k in range(max(clock, joint_states)):
        stamp = Time(sec=0, nanosec=k * 2_000_000)
        if k < clock:
            writer.write(T.CLOCK.name, T.CLOCK.type, bytes(store.serialize_cdr(Clock(clock=stamp), T.CLOCK.type)),
                         k * 2_000_000)
        if k < joint_states:
            msg = JointState(header=Header(stamp=stamp, frame_id=""), name=[], position=np.zeros(0),
                             velocity=np.zeros(0), effort=np.zeros(0))
            writer.write(T.JOINT_STATES.name, T.JOINT_STATES.type,
                         bytes(store.serialize_cdr(msg, T.JOINT_STATES.type)), k * 2_000_000)
    values = [KeyValue(key=key, value=str(value)) for key, value in
              {"finished": 1, "ticks": published, f"{PUBLISHED}{T.CLOCK.name}": published,
               f"{PUBLISHED}{T.JOINT_STATES.name}": published}.items()]
    report = Array(header=Header(stamp=Time(sec=1, nanosec=0), frame_id=""),
                   status=[Status(level=0, name="bridge", message="ok", hardware_id="", values=values)])
    writer.write(T.DIAGNOSTICS.name, T.DIAGNOSTICS.type, bytes(store.serialize_cdr(report, T.DIAGNOSTICS.type)),
                 10**9)
    writer.close()
    return path


def test_messages_the_recorder_lost_are_counted_per_topic_and_fail_a_lockstep_run(tmp_path: Path) -> None:
    from mm_bringup.orchestration.run_checks import check_counts, losses

    bag = _bag(tmp_path / "bag", clock=10, joint_states=7, published=10)
    report = bridge_report(bag)
    assert losses(bag, report) == {T.CLOCK.name: 0, T.JOINT_STATES.name: 3}
    lockstep = check_counts(bag, "decentralized", report=report)
    on = f" on {T.JOINT_STATES.name},"
    assert any(on in p for p in lockstep), lockstep
    realtime = check_counts(bag, "decentralized", realtime=True, report=report)
    assert not any(on in p for p in realtime), realtime  # counted as lost, not a failure there


VERDICT = re.compile(r"real-time verdict \((?P<controller>[^)]+)\): (?P<status>within budget|degraded|failed): "
                     r"stale commands [\d.]+ % \((?P<stale>\d+) of (?P<ticks>\d+) ticks\), "
                     r"missed deadlines [\d.]+ % \((?P<missed>\d+)\)")


def _mm_run(out: Path, *extra: str) -> tuple[int, str]:
    """`mm run --realtime --duration 2 --plant model` (exit status, stdout and stderr)."""
    mm = Path(sys.executable).with_name("mm")
    proc = subprocess.run([str(mm), "run", "--realtime", "--duration", "2", "--plant", "model", "--no-progress",
                           "--out", str(out), *extra], capture_output=True, text=True, timeout=600)
    return proc.returncode, proc.stdout + proc.stderr


def _honest_verdict(out: Path, text: str) -> tuple[RealtimeVerdict, str, str]:
    """The verdict the bridge's counts give, the console line that states it (checked against the counts) and the
    bag's divergence ('' if none)."""
    report = bridge_report(out / "bag")
    verdict = RealtimeVerdict(DEFAULT, int(report["rt.stepped_ticks"]), int(report["rt.stale_ticks"]),
                              int(report["rt.missed_ticks"]))
    found = [m for m in VERDICT.finditer(text)]
    assert len(found) == 1, text  # said once on the console
    m = found[0]
    assert (m["controller"], m["status"], int(m["stale"]), int(m["ticks"]), int(m["missed"])) == (
        DEFAULT, verdict.status, verdict.stale, verdict.ticks, verdict.missed), text
    report_md = (out / "report.md").read_text()
    assert VERDICT.search(report_md) and VERDICT.search(report_md)["status"] == verdict.status
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["realtime"]["verdict"] == verdict.status
    assert metrics["realtime"]["stale_share"] == round(verdict.stale_share, 6)
    return verdict, m.group(0), str(metrics.get("diverged", ""))


def test_under_a_cpu_hog_the_realtime_verdict_states_the_measured_shares_and_sets_the_exit_status(
        tmp_path: Path, cpu_hog: None) -> None:
    code, text = _mm_run(tmp_path / "on")
    verdict, line, diverged = _honest_verdict(tmp_path / "on", text)
    # Whatever the machine's speed: the status follows the shares, the exit status the status.
    prefix = {FAILED: "FAILED: ", DEGRADED: "WARNING: ", WITHIN: ""}[verdict.status]
    assert any(row.startswith(prefix + "real-time verdict") for row in text.splitlines()), text
    assert code == (1 if verdict.status == FAILED or diverged else 0), text
    if diverged:
        assert f"FAILED: the run diverged: {diverged}" in text
    code, text = _mm_run(tmp_path / "off", "--realtime-budget", "off")
    verdict, line, diverged = _honest_verdict(tmp_path / "off", text)
    assert code == (1 if diverged else 0), text  # the verdict is printed, it does not fail the run
    if verdict.status == FAILED:
        assert "not enforced: the real-time budget is off" in text
