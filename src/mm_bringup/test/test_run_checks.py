"""The end-of-run checks shared by `mm run` and the launch file (mm_bringup.orchestration.run_checks), on bags written
here."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mm_bringup.orchestration.inprocess import ROW_COLUMNS, rows_run_data, run_data_rows
from mm_bringup.orchestration.launch_args import LaunchPlan, end_of_run
from mm_bringup.orchestration.run_checks import (BUDGET_SHARE, DEGRADED, FAILED, FAILING_SHARE, PUBLISHED, WITHIN,
                                                 RealtimeVerdict, check_run, divergence, extra_publishers, parse_budget)
from mm_description import topics as T
from mm_description.errors import ConfigError

TICKS = 1000
BRIDGE_TOPICS = (T.CLOCK.name, T.JOINT_STATES.name, T.ODOM.name, T.GROUND_TRUTH_ODOM.name,
                 T.GROUND_TRUTH_JOINT_STATES.name)


def _bag(path: Path, *, stale: int = 0, missed: int = 0, writers: int = 1, realtime: bool = True) -> Path:
    """A bag of TICKS - `missed` /clock messages, the bridge's final report (real time: `stale` and `missed` of
    TICKS periods) and a recorder status that matched `writers` writers on the arm's effort topic."""
    from rosbags.typesys import Stores, get_typestore

    from mm_bringup.bag import BagWriter, QosProfile

    store = get_typestore(Stores.ROS2_JAZZY)
    Time, Clock = store.types["builtin_interfaces/msg/Time"], store.types["rosgraph_msgs/msg/Clock"]
    Header, KeyValue = store.types["std_msgs/msg/Header"], store.types["diagnostic_msgs/msg/KeyValue"]
    Status = store.types["diagnostic_msgs/msg/DiagnosticStatus"]
    Array = store.types["diagnostic_msgs/msg/DiagnosticArray"]
    published = TICKS - missed
    writer = BagWriter(str(path))
    for topic in (T.CLOCK, T.DIAGNOSTICS):
        writer.add_topic(topic.name, topic.type, offered_qos_profiles=[QosProfile.from_topic(topic)])
    for k in range(published):
        writer.write(T.CLOCK.name, T.CLOCK.type,
                     bytes(store.serialize_cdr(Clock(clock=Time(sec=0, nanosec=k * 2_000_000)), T.CLOCK.type)),
                     k * 2_000_000)
    report: dict[str, object] = {"finished": 1, "ticks": TICKS, **{PUBLISHED + t: published for t in BRIDGE_TOPICS}}
    if realtime:
        report.update({"rt.stepped_ticks": TICKS, "rt.stale_ticks": stale, "rt.missed_ticks": missed,
                       "rt.published_ticks": published, "rt.sim_over_wall": 1.0})
    statuses = [("recorder", {f"{T.MATCHED_PUBLISHERS}{T.ARM_EFFORT.name}": writers}), ("bridge", report)]
    array = Array(header=Header(stamp=Time(sec=2, nanosec=0), frame_id=""),
                  status=[Status(level=0, name=name, message="", hardware_id="",
                                 values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
                          for name, values in statuses])
    writer.write(T.DIAGNOSTICS.name, T.DIAGNOSTICS.type, bytes(store.serialize_cdr(array, T.DIAGNOSTICS.type)),
                 2 * 10**9)
    writer.close()
    return path


@pytest.mark.parametrize(("stale", "missed", "status"), [
    (0, 0, WITHIN), (50, 0, WITHIN), (51, 0, DEGRADED), (0, 250, DEGRADED), (251, 0, FAILED), (0, 251, FAILED),
    (978, 420, FAILED),
])
def test_the_verdict_compares_each_share_with_the_budget_and_the_failing_bound(stale: int, missed: int,
                                                                            status: str) -> None:
    verdict = RealtimeVerdict("decentralized", TICKS, stale, missed)
    assert BUDGET_SHARE == 0.05 and FAILING_SHARE == 0.25
    assert verdict.status == status
    line = verdict.line()
    assert line.startswith(f"real-time verdict (decentralized): {status}: ")
    assert f"stale commands {100 * stale / TICKS:.1f} % ({stale} of {TICKS} ticks)" in line
    assert f"missed deadlines {100 * missed / TICKS:.1f} % ({missed})" in line
    if status == FAILED:
        assert "above the failing bound of 25 %" in line


def test_a_budget_that_is_neither_on_nor_off_is_refused_naming_the_field() -> None:
    assert parse_budget("--realtime-budget", "OFF") is False and parse_budget("x", "on") is True
    with pytest.raises(ConfigError) as info:
        parse_budget("realtime_budget", "lenient")
    assert info.value.field == "realtime_budget" and info.value.allowed == "on | off"


def test_a_realtime_run_past_the_failing_bound_fails_unless_the_budget_is_off(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "bag", stale=978, missed=210)
    on = check_run(bag, "decentralized", realtime=True, control_rate_hz=500.0)
    assert on.verdict is not None and on.verdict.status == FAILED
    assert [f for f in on.failures if f.startswith("real-time verdict")] == [on.verdict.line()]
    assert "stale commands 97.8 %" in on.verdict.line() and "25 %" in on.verdict.line()
    assert on.realtime["stale_share"] == 0.978 and on.realtime["verdict"] == FAILED
    off = check_run(bag, "decentralized", realtime=True, control_rate_hz=500.0, budget=False)
    assert not any(f.startswith("real-time verdict") for f in off.failures)
    assert off.verdict is not None and off.verdict.line() in off.warnings
    assert "not enforced: the real-time budget is off" in off.verdict.line()


def test_a_degraded_realtime_run_warns_with_its_shares_and_a_clean_one_says_within_budget(tmp_path: Path) -> None:
    degraded = check_run(_bag(tmp_path / "degraded", stale=120, missed=30), "decentralized", realtime=True,
                         control_rate_hz=500.0)
    assert degraded.verdict is not None and degraded.verdict.status == DEGRADED
    assert degraded.verdict.line() in degraded.warnings and degraded.failures == []
    assert "stale commands 12.0 % (120 of 1000 ticks)" in degraded.verdict.line()
    clean = check_run(_bag(tmp_path / "clean", stale=3), "decentralized", realtime=True, control_rate_hz=500.0)
    assert clean.verdict is not None and clean.verdict.status == WITHIN and clean.failures == []
    assert clean.notes == [clean.verdict.line()]  # what report.md states


def test_a_second_writer_on_a_command_topic_fails_the_run_naming_the_topic(tmp_path: Path) -> None:
    checks = check_run(_bag(tmp_path / "bag", writers=2), "decentralized", realtime=True, control_rate_hz=500.0)
    assert checks.failures == [f"2 publishers on {T.ARM_EFFORT.name}, the run's graph has 1: a node outside the run "
                               "publishes on it (seen by recorder)"]
    # One writer per topic also with a node left out for the user's (its topics: any one node).
    statuses = [("bridge", {f"{T.MATCHED_PUBLISHERS}{T.WHEEL_EFFORT.name}": "1"})]
    assert extra_publishers(statuses, "decentralized", "platform_controller") == []


def _rows(ticks: int = 50) -> np.ndarray:
    """Rows (ROW_COLUMNS order) of a robot exactly on its reference, at rest, at 500 Hz."""
    rows = np.zeros((ticks, sum(w for _, w in ROW_COLUMNS)))
    rows[:, 0] = np.arange(ticks) * 2_000_000
    return rows


def test_a_bags_run_diverges_by_the_study_engines_rules_in_lockstep_too(tmp_path: Path) -> None:
    rows = _rows()
    assert np.array_equal(run_data_rows(rows_run_data(rows)), rows)  # the inverse of rows_run_data
    assert divergence(rows_run_data(rows), 500.0) == ""
    rows[30:, 1] = 1.5  # the platform 1.5 m off its reference in x from t = 0.060 s
    reason = divergence(rows_run_data(rows), 500.0)
    assert reason == "platform error above 1.0 m at t = 0.060 s"
    rows[10:20, -5:] = math.nan  # commands missing (not answered in time): the bridge applied none of them
    rows[10:20, 11:26] = math.nan  # ground-truth joint states lost: the measured ones stand in
    assert divergence(rows_run_data(rows), 500.0) == reason
    rows[20, 3] = math.nan  # the plant's heading non-finite, earlier
    assert divergence(rows_run_data(rows), 500.0) == "non-finite state or command at t = 0.040 s"
    checks = check_run(_bag(tmp_path / "bag", realtime=False), "decentralized", realtime=False,
                       control_rate_hz=500.0, run=rows_run_data(rows))
    assert checks.diverged and f"the run diverged: {checks.diverged} (the study engine's rule)" in checks.failures


def _plan(bag: Path, *, realtime: bool = True, budget: bool = True, record: bool = True) -> LaunchPlan:
    return LaunchPlan(nodes=(), record=record, bag=str(bag), duration_s=2.0, controller="decentralized",
                      realtime=realtime, control_rate_hz=500.0, budget=budget)


def test_the_launch_ends_with_exit_1_naming_what_failed_and_run_complete_otherwise(tmp_path: Path) -> None:
    ok, message = end_of_run(_plan(_bag(tmp_path / "clean", stale=2)))
    assert ok and message.splitlines()[0] == f"run complete: bag {tmp_path / 'clean'} finalized"
    assert "real-time verdict (decentralized): within budget" in message
    ok, message = end_of_run(_plan(_bag(tmp_path / "late", stale=978)))
    assert not ok and message.startswith("run failed")
    assert "FAILED: real-time verdict (decentralized): failed" in message
    ok, message = end_of_run(_plan(tmp_path / "late", budget=False))  # realtime_budget:=off
    assert ok and "WARNING: real-time verdict (decentralized): failed" in message
    ok, message = end_of_run(_plan(_bag(tmp_path / "stray", writers=3)))
    assert not ok and f"FAILED: 3 publishers on {T.ARM_EFFORT.name}" in message
    ok, message = end_of_run(_plan(tmp_path / "none", record=False))
    assert ok and "not checked" in message
