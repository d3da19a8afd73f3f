"""Fault matrix 6 (issue 6): soak. A long lockstep run keeps every process's resident memory flat.

The run follows the circle trajectory (periodic: 60 s lap, its arm motion repeats every 60 s) for
``MM_SOAK_S`` seconds of sim time: 20 s by default, the CI soak (about a minute of wall time here:
the graph runs at ~0.3-0.5x real time on 2 cores). The issue's full hour is run by hand with
``MM_SOAK_S=3600 ./mm.sh test -s tests/test_faults_soak.py`` (about 1.7 h of wall time here, 50 min
with ``MM_SOAK_COMPOSE=1``; a 1.2 GB bag in the pytest temporary directory). ``MM_SOAK_COMPOSE=1`` soaks the single-process graph
(``mm run --compose``) instead: one ``container`` process holds every node.

Every ``SAMPLE_S`` seconds of wall time a thread reads VmRSS from /proc of every node process of the
run and of this process (the `mm run` supervisor lives here). After a warm-up (the first third of
the samples: imports, first allocations, DDS discovery, the first MCAP chunks), each process's RSS
may grow by at most GROWTH_BOUND_KB over the rest of the run.
"""

from __future__ import annotations

import os
import threading
import time
from collections import defaultdict
from pathlib import Path

import yaml

from mm_bringup.processes import run_processes
from mm_bringup.run import RunOptions, execute, prepare

SOAK_S = float(os.environ.get("MM_SOAK_S", "20"))
COMPOSE = os.environ.get("MM_SOAK_COMPOSE", "0") == "1"
SAMPLE_S = 2.0
#: The stated bound: RSS growth after warm-up, per process [kB]. Over the CI soak's ~13 s of sim after
#: the warm-up it catches a leak of about 300 bytes per tick (500 Hz); over the hour, one of 1 byte per tick.
#: Measured here: over 20 s, recorder +436 kB, every other process <= 32 kB; over the composed hour
#: (MM_SOAK_S=3600 MM_SOAK_COMPOSE=1, 49 min wall, 12 bag files), container +464 kB, supervisor +80 kB.
#: The recorder's bag splitting (every 300 s of sim) is what bounds it: an unsplit MCAP file's chunk
#: index grows by about 1.2 kB per wall second.
GROWTH_BOUND_KB = 2 * 1024
TRAJECTORIES = Path(__file__).resolve().parents[1] / "src" / "mm_control" / "mm_control" / "trajectories"


def rss_kb(pid: int) -> int | None:
    """VmRSS of `pid` [kB], None once it has exited."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def test_every_process_keeps_its_resident_memory_flat_over_a_long_lockstep_run(tmp_path: Path) -> None:
    doc = yaml.safe_load((TRAJECTORIES / "circle.yaml").read_text(encoding="utf-8"))
    doc["duration"] = SOAK_S
    trajectory = tmp_path / "soak.yaml"
    trajectory.write_text(yaml.safe_dump(doc), encoding="utf-8")
    out = tmp_path / "soak"
    samples: dict[str, list[int]] = defaultdict(list)
    done = threading.Event()
    processes = ({"container"} if COMPOSE else
                 {"bridge", "trajectory_generator", "platform_controller", "arm_controller", "recorder"})

    def sample() -> None:
        pids: dict[str, int] = {}
        while not done.wait(SAMPLE_S):
            if len(pids) < len(processes):
                pids = run_processes(out / "params.yaml")  # the decentralized graph's node processes
            if len(pids) < len(processes):
                continue
            for name, pid in [*pids.items(), ("supervisor", os.getpid())]:
                kb = rss_kb(pid)
                if kb is not None:
                    samples[name].append(kb)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        result = execute(prepare(RunOptions(trajectory=str(trajectory), duration_s=SOAK_S, out=out, progress=False,
                                            analyse=False,
                                            compose=COMPOSE)))
    finally:
        done.set()
        sampler.join()
    assert set(result.exit_codes.values()) == {0}, result.failures
    assert not any(" died " in f for f in result.failures), result.failures
    assert set(samples) == processes | {"supervisor"}
    report = {}
    for name, series in samples.items():
        assert len(series) >= 6, (name, series)  # enough samples after the warm-up to mean something
        warm = series[len(series) // 3]
        growth = max(series[len(series) // 3:]) - warm
        report[name] = (warm, growth)
    print("RSS after warm-up [kB] and growth [kB]:", report)
    for name, series in samples.items():  # the curve, about 12 points a process: flat, steps or a slope
        print(f"RSS of {name} [kB], every {SAMPLE_S * max(1, len(series) // 12):g} s:", series[::max(1, len(series) // 12)])
    for name, (_warm, growth) in report.items():
        assert growth <= GROWTH_BOUND_KB, (name, report)
