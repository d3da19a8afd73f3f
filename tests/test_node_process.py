"""Every node process stops cleanly on SIGINT and on SIGTERM (mm_description.nodes.process).

The node is started on its own ROS domain and signalled once it is up and idle (no traffic: the
executor waits in C++, where only the signal poll runs Python). Exit status 0, no traceback, within
a failure bound. Each executable's SIGINT is also what every other topic-level test ends with.
"""

from __future__ import annotations

import signal
import subprocess
import threading
import time

import pytest

from mm_bringup.testing import STOP_TIMEOUT_S, stack_dump, start_nodes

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
