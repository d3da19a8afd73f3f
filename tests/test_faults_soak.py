"""Fault matrix 6: soak. A long lockstep run keeps every process's resident memory flat.

The run follows the circle trajectory (periodic: 60 s lap, its arm motion repeats every 60 s) for
``MM_SOAK_S`` seconds of sim time: 40 s by default, the CI soak. The full hour is run by hand with
``MM_SOAK_S=3600 ./mm.sh test -s tests/test_faults_soak.py`` (a 1.2 GB bag in the pytest temporary
directory). ``MM_SOAK_COMPOSE=1`` soaks the single-process graph (``mm run --compose``) instead: one
``container`` process holds every node.

Every ``SAMPLE_S`` seconds of wall time a thread reads VmRSS from /proc of every node process of the
run and of this process (the `mm run` supervisor lives here), with the sim time the bridge has reported
(``execute``'s ``on_progress``). Warm-up and window are counted in sim time, so that neither depends on
the machine's speed: the samples from ``WARMUP_SIM_S`` (imports, DDS discovery, first allocations, the
first MCAP chunks) to ``END_MARGIN_SIM_S`` before the end (not the drain after the bridge's last tick nor
the bag's finalization, which raise the recorder's RSS by a few MB that are no leak). Over that window
each process's RSS may grow by at most GROWTH_BOUND_KB: the lowest of its last ``END_SAMPLES`` samples
minus the lowest of its first ones. Each end spans several of the recorder's ``flush_period`` (1 s of wall
time), over which its RSS swings by the MCAP chunk in progress (up to ``chunk_size``, 4 MiB) and falls
back once the chunk is written; a leak lifts that floor, a single high sample does not count (one
sample of the bridge 1.7 MB above its flat level was seen in a 900 s and in a 20 s soak).
"""

from __future__ import annotations

import os
import threading
from collections import defaultdict
from pathlib import Path

import yaml

from mm_bringup.orchestration.processes import run_processes
from mm_bringup.orchestration.run import execute
from mm_bringup.orchestration.run_config import RunOptions, prepare

SOAK_S = float(os.environ.get("MM_SOAK_S", "40"))
COMPOSE = os.environ.get("MM_SOAK_COMPOSE", "0") == "1"
#: ``node.name:=value`` overrides for the run (``mm run --param``), space-separated: a knob to probe what
#: a process's growth depends on, e.g. ``MM_SOAK_PARAMS="recorder.queue_depth:=10"``.
PARAMS = tuple(os.environ.get("MM_SOAK_PARAMS", "").split())
SAMPLE_S = 0.5
#: Sim seconds of warm-up: in the probes of docs/reliability.md ("Soak"), every RSS is at its level by 5 s of sim.
WARMUP_SIM_S = 10.0
#: Sim seconds before the end left out: the last periodic report of the bridge comes up to 1 s before its final
#: one (diagnostics_period_ticks at the default rate); after the final one the recorder drains and finalizes.
END_MARGIN_SIM_S = 1.5
#: Samples at least in the window, and how many at each of its ends give its start and end level (4 s of wall).
MIN_SAMPLES, END_SAMPLES = 16, 8
#: The stated bound: RSS growth over the window, per process [kB]. Over the CI soak's 29 s of sim it
#: catches a leak of about 145 bytes per tick (500 Hz); over the hour, one of about 1 byte per tick.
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
    assert SOAK_S - END_MARGIN_SIM_S - WARMUP_SIM_S >= 10.0, f"MM_SOAK_S = {SOAK_S:g} s is too short; allowed: >= 21 s"
    doc = yaml.safe_load((TRAJECTORIES / "circle.yaml").read_text(encoding="utf-8"))
    doc["duration"] = SOAK_S
    trajectory = tmp_path / "soak.yaml"
    trajectory.write_text(yaml.safe_dump(doc), encoding="utf-8")
    out = tmp_path / "soak"
    sim_s = [0.0]  # the sim time the bridge has reported, set from the supervisor's thread
    samples: dict[str, list[tuple[float, int]]] = defaultdict(list)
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
            now = sim_s[0]
            row = {name: rss_kb(pid) for name, pid in [*pids.items(), ("supervisor", os.getpid())]}
            if None in row.values():  # a process has exited: the bridge's end, the run's shutdown follows
                return
            if WARMUP_SIM_S <= now <= SOAK_S - END_MARGIN_SIM_S:
                for name, kb in row.items():
                    samples[name].append((now, kb))  # type: ignore[arg-type]

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        result = execute(prepare(RunOptions(trajectory=str(trajectory), duration_s=SOAK_S, out=out, progress=False,
                                            analyse=False, compose=COMPOSE, overrides=PARAMS)),
                         on_progress=lambda s: sim_s.__setitem__(0, s))
    finally:
        done.set()
        sampler.join()
    assert set(result.exit_codes.values()) == {0}, result.failures
    assert not any(" died " in f for f in result.failures), result.failures
    assert set(samples) == processes | {"supervisor"}, "no sample in the window"
    report = {}
    for name, series in samples.items():
        kb = [k for _, k in series]
        assert len(kb) >= MIN_SAMPLES, f"{name}: {len(kb)} samples from {WARMUP_SIM_S:g} to {SOAK_S:g} s of sim"
        start, end = min(kb[:END_SAMPLES]), min(kb[-END_SAMPLES:])
        report[name] = (int(start), int(end - start), max(kb) - int(start))
    window = samples["supervisor"][0][0], samples["supervisor"][-1][0]
    print(f"RSS at {window[0]:.1f} s of sim, growth to {window[1]:.1f} s, and peak above the start [kB], "
          f"{len(samples['supervisor'])} samples:", report)
    for name, series in samples.items():  # the curve, about 12 points a process: flat, steps or a slope
        step = max(1, len(series) // 12)
        print(f"RSS of {name} [sim s, kB]:", [(round(t, 1), k) for t, k in series[::step]])
    for name, (_start, growth, _peak) in report.items():
        assert growth <= GROWTH_BOUND_KB, (name, report)
