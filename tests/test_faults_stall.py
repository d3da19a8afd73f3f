"""Fault matrix 6: a recorder that falls seconds behind (its process stopped by SIGSTOP, every thread of it, as
a loaded machine can deschedule it) still records every tick, and the run passes every check.

While the reader is stopped its shared-memory queue overflows and the writers' samples to it are dropped; a
reliable writer sends them again on its heartbeat, and the bridge's end waits until every reader has
acknowledged its last tick (mm_sim.nodes.bridge, docs/reliability.md "Delivery at the end of a run"). The stop
starts once the bag is being written and lasts STALL_S, shorter than the bridge's wait for acknowledgements, so
the run's end may fall inside it or after it: either way nothing may be lost.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from mm_bringup.bag import bag_info
from mm_bringup.orchestration.graph import per_tick_topics
from mm_bringup.orchestration.processes import run_processes
from mm_bringup.orchestration.run import main_run
from mm_bringup.orchestration.run_config import RunOptions
from mm_sim.bridge_config import BridgeConfig
from mm_sim.nodes.bridge import ACK_TIMEOUT_S

#: Wall seconds the recorder's process is stopped (below the bridge's wait for acknowledgements).
STALL_S = 2.0
#: Failure bound [s] on the wait for the run to be stepping (never a timing assertion).
START_BOUND_S = 150.0
DURATION_S = 4.0


def _stall_when_recording(out: Path, stalled: list[float]) -> threading.Thread:
    """A thread that stops the recorder's process for STALL_S once its bag holds 50 kB (the run is ticking)."""
    def stall() -> None:
        deadline = time.monotonic() + START_BOUND_S
        mcap = out / "bag" / "bag_0.mcap"
        while time.monotonic() < deadline:
            if mcap.exists() and mcap.stat().st_size > 50_000:
                pid = run_processes(out / "params.yaml").get("recorder")
                if pid is not None:
                    os.kill(pid, signal.SIGSTOP)
                    try:
                        time.sleep(STALL_S)
                    finally:
                        os.kill(pid, signal.SIGCONT)
                    stalled.append(STALL_S)
                    return
            time.sleep(0.02)

    thread = threading.Thread(target=stall, daemon=True)
    thread.start()
    return thread


def test_a_recorder_stalled_for_seconds_still_records_every_tick(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert STALL_S < ACK_TIMEOUT_S
    out = tmp_path / "run"
    stalled: list[float] = []
    thread = _stall_when_recording(out, stalled)
    code = main_run(RunOptions(duration_s=DURATION_S, out=out, progress=False, hardware="ideal", analyse=False))
    thread.join(timeout=STALL_S + 5)
    text = capsys.readouterr().out
    assert stalled, "the recorder was never stopped: the run ended before its bag held 50 kB"
    assert code == 0, text
    counts = bag_info(out / "bag").counts
    ticks = round(DURATION_S * BridgeConfig.control_rate_hz)
    assert {t: counts.get(t, 0) for t in per_tick_topics("decentralized")} == \
        {t: ticks for t in per_tick_topics("decentralized")}
