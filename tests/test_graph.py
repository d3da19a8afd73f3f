"""The whole graph in lockstep, as `mm run` starts it: every node its own process, on its own domain.

Short runs (a few seconds of sim time) of the paper's trajectory; the assertions are the issue's:
the bag holds every contract topic with one message per tick, the tracking errors stay below the
bounds stated here, `mm analyze` on the bag reproduces the run's metrics, and an independent reader
(rosbags) opens the bag.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from mm_bringup.bag import bag_info
from mm_bringup.orchestration.graph import per_tick_topics
from mm_bringup.orchestration.processes import run_processes
from mm_bringup.orchestration.run import PHASES, analyse_bag, execute, main_run, summarize
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_description import topics as T
from mm_sim.bridge_config import BridgeConfig

DURATION_S = 3.0
TICKS = round(DURATION_S * BridgeConfig.control_rate_hz)


def _run(tmp: Path, controller: str, **kw: object):  # noqa: ANN202
    options = RunOptions(controller=controller, duration_s=DURATION_S, out=tmp / controller,
                         progress=False, **kw)  # type: ignore[arg-type]
    return execute(prepare(options))


@pytest.fixture(scope="module")
def decentralized_run(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    return _run(tmp_path_factory.mktemp("graph"), "decentralized", hardware="paper_no_coulomb")


def test_the_decentralized_run_completes_cleanly(decentralized_run) -> None:  # noqa: ANN001
    assert decentralized_run.failures == []
    assert set(decentralized_run.exit_codes.values()) == {0}, decentralized_run.exit_codes


def test_the_bag_holds_every_contract_topic_once_per_tick(decentralized_run) -> None:  # noqa: ANN001
    counts = bag_info(decentralized_run.out / "bag").counts
    for topic in per_tick_topics("decentralized"):
        assert counts[topic] == TICKS, topic
    assert counts[T.ROBOT_DESCRIPTION.name] == 1
    assert counts[T.DIAGNOSTICS.name] > 0


def test_tracking_errors_stay_within_bounds(decentralized_run) -> None:  # noqa: ANN001
    # Bounds for the first 3 s of the paper run from the paper's initial arm error (-8, -8, -15) deg,
    # PyBullet contacts, encoders, servo quantization, one tick of radio delay, viscous friction:
    # the arm converges within about a second; the platform is kicked by the arm (S^T M12 r_dot).
    # Measured here: x 0.039 m, y 0.023 m, phi 0.22 rad (the arm's kick on the heading), joints 0.01-0.02 deg.
    m = decentralized_run.metrics
    assert m["rmse_true"]["x_m"] < 0.06
    assert m["rmse_true"]["y_m"] < 0.04
    assert m["rmse_true"]["phi_rad"] < 0.35
    for q in ("q1_deg", "q2_deg", "q3_deg"):
        assert m["rmse_true"][q] < 1.0, q  # steady-state window 1.5-3 s
    assert m["lyapunov"]["V3_end"] < 0.2 * m["lyapunov"]["V3_start"]


def test_run_json_records_the_wall_time_of_every_phase(decentralized_run) -> None:  # noqa: ANN001
    phases = json.loads((decentralized_run.out / "run.json").read_text())["phases_s"]
    assert list(phases) == [*PHASES, "total"]
    assert all(value >= 0.0 for value in phases.values()), phases
    # consecutive phases: they add up to the total (each rounded to 1 ms)
    assert abs(sum(phases[name] for name in PHASES) - phases["total"]) < 0.01, phases
    # a clean run reaches its start-up, loop and analysis, each of which takes some time
    assert all(phases[name] > 0.0 for name in ("start-up", "run", "analysis")), phases
    assert decentralized_run.phases_s == phases
    assert f"wall time {phases['total']:.1f} s: prepare " in summarize(decentralized_run)


def test_analyze_on_the_bag_reproduces_the_runs_metrics(decentralized_run, tmp_path: Path) -> None:  # noqa: ANN001
    again = analyse_bag(decentralized_run.out / "bag", tmp_path)
    recorded = json.loads((decentralized_run.out / "metrics.json").read_text())
    for table in ("rmse_true", "rmse_measured", "max_abs_true"):
        assert again[table] == recorded[table]
    assert (tmp_path / "report.md").exists()
    assert {p.name for p in (tmp_path / "figures").iterdir()} >= {"fig05_platform_path.png", "fig10_joint_errors.png"}


def test_an_independent_reader_opens_the_bag(decentralized_run) -> None:  # noqa: ANN001
    with AnyReader([decentralized_run.out / "bag"]) as reader:
        odom = [c for c in reader.connections if c.topic == T.GROUND_TRUTH_ODOM.name]
        stamps = []
        for conn, _t, raw in reader.messages(connections=odom):
            stamps.append(reader.deserialize(raw, conn.msgtype).header.stamp.nanosec)
    assert len(stamps) == TICKS
    dt_ns = round(1e9 / BridgeConfig.control_rate_hz)
    assert stamps[:3] == [0, dt_ns, 2 * dt_ns]


def test_the_computed_torque_graph_runs_and_records_both_efforts(tmp_path: Path) -> None:
    result = _run(tmp_path, "computed_torque", hardware="ideal", plant="model")
    assert result.failures == []
    counts = bag_info(result.out / "bag").counts
    assert counts[T.WHEEL_EFFORT.name] == counts[T.ARM_EFFORT.name] == TICKS
    assert T.PLATFORM_DESIRED_VELOCITY.name not in counts or counts[T.PLATFORM_DESIRED_VELOCITY.name] == 0
    assert result.metrics["controller"] == "computed_torque"


def test_a_killed_recorder_is_reported_and_its_bag_recovered(tmp_path: Path) -> None:
    # 20 s of sim (a 1.6 MB bag at 125 Hz): the kill at 200 kB lands early in the run, before the bridge ends it
    options = RunOptions(duration_s=20.0, out=tmp_path / "killed", progress=False,
                         hardware="ideal")
    prepared = prepare(options)

    def kill_recorder_when_recording() -> None:
        deadline = time.monotonic() + 60
        mcap = tmp_path / "killed" / "bag" / "bag_0.mcap"
        while time.monotonic() < deadline:
            if mcap.exists() and mcap.stat().st_size > 200_000:
                for pid in os.popen("pgrep -f 'bin/recorder --ros-args'").read().split():
                    cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="ignore")
                    if str(prepared.out) in cmdline:  # this run's recorder only
                        os.kill(int(pid), signal.SIGKILL)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_recorder_when_recording)
    killer.start()
    result = execute(prepared)
    killer.join()
    assert any(f.startswith("node recorder died with exit code -9") for f in result.failures), result.failures
    # no other process hangs: each exits 0 on the SIGINT that ends the run, in bounded time
    assert {n: c for n, c in result.exit_codes.items() if n != "recorder"} == dict.fromkeys(
        set(result.exit_codes) - {"recorder"}, 0), result.exit_codes
    assert result.wall_s < 150.0
    assert any("recovered" in f for f in result.failures), result.failures
    counts = bag_info(result.out / "bag").counts
    assert 0 < counts[T.CLOCK.name] < 3000  # what reached complete chunks, not the whole run
    assert result.metrics is not None  # and the recovered bag was analysed


def test_a_bad_configuration_exits_2_before_starting_any_node(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: -3\n")
    code = main_run(RunOptions(trajectory=str(bad), out=tmp_path / "never", progress=False))
    assert code == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "duration" in err
    assert not (tmp_path / "never").exists()


def _flushed_clock_messages(path: Path) -> int:
    """/clock messages in the complete records of an MCAP file still being written (a streaming read)."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    clock, count = set(), 0
    with open(path, "rb") as stream:
        records = StreamReader(stream).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception:  # noqa: BLE001 - the record the recorder is writing: the end of what is readable
                break
            if isinstance(record, Channel) and record.topic == T.CLOCK.name:
                clock.add(record.id)
            elif isinstance(record, Message) and record.channel_id in clock:
                count += 1
    return count


def test_sigterm_to_mm_run_stops_every_node_it_started(tmp_path: Path) -> None:
    """A terminated `mm run` (SIGTERM, as a CI runner or a process manager sends) leaves no node behind."""
    out = tmp_path / "terminated"
    mm = Path(sys.executable).with_name("mm")
    proc = subprocess.Popen([str(mm), "run", "--duration", "30", "--hardware", "ideal", "--out", str(out),
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60.0
        def running() -> bool:  # every node up, the recorder writing
            return len(run_processes(out / "params.yaml")) == 5 and (out / "bag" / "bag_0.mcap").exists()

        while not running() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert running(), "the graph never started"
        bag = out / "bag" / "bag_0.mcap"
        while _flushed_clock_messages(bag) == 0 and time.monotonic() < deadline + 60.0:
            time.sleep(0.2)  # until the recorder has flushed its first ticks: the run is under way
        assert _flushed_clock_messages(bag) > 0, "no tick was recorded"
        proc.send_signal(signal.SIGTERM)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, text
    assert "interrupted" in text, text
    assert run_processes(out / "params.yaml") == {}
    assert bag_info(out / "bag").counts.get(T.CLOCK.name, 0) > 0  # finalized, or recovered, and readable
