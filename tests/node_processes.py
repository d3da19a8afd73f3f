"""Node processes of the topic-level tests: how a test starts and stops them.

A node must exit 0 on its SIGINT (mm_description.nodes.process). One that does not within the timeout
is killed, and its Python and native stacks (``py-spy dump --native``, when py-spy is installed, as
``./mm.sh`` installs it) are appended to its output, so that the failure says where it hung.
"""

from __future__ import annotations

import os
import signal
import subprocess

from mm_bringup.processes import ProcessError, find_executable

#: Wall seconds a node gets to exit after its SIGINT: a failure bound, never a timing assertion.
STOP_TIMEOUT_S = 15.0


def start(nodes: dict[str, list[str]], domain: int, *, params: tuple[str, ...] = ("diagnostics_period:=1",)
          ) -> dict[str, subprocess.Popen[str]]:
    """Start each executable of `nodes` with ``--ros-args -p`` `params` and its own parameters on `domain`,
    stdout and stderr piped together (:func:`stop` collects them)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    procs = {}
    for name, own in nodes.items():
        args = [find_executable(name), "--ros-args"]
        for p in (*params, *own):
            args += ["-p", p]
        procs[name] = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return procs


def stack_dump(pid: int) -> str:
    """The stacks of every thread of process `pid`, or why there are none."""
    try:
        spy = find_executable("py-spy")
    except ProcessError:
        return "(no stack dump: py-spy is not installed)"
    try:
        out = subprocess.run([spy, "dump", "--native", "--pid", str(pid)], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"(no stack dump: {exc})"
    return out.stdout + out.stderr


def stop(procs: dict[str, subprocess.Popen[str]], *, timeout_s: float = STOP_TIMEOUT_S) -> dict[str, str]:
    """SIGINT every process at once, then collect each one's output; a process still running `timeout_s`
    after its turn came is dumped (:func:`stack_dump`) and killed (its return code is then -9)."""
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    outputs = {}
    for name, proc in procs.items():
        try:
            outputs[name] = proc.communicate(timeout=timeout_s)[0] or ""
        except subprocess.TimeoutExpired:
            dump = stack_dump(proc.pid)
            proc.kill()
            outputs[name] = (proc.communicate()[0] or "") + f"\n--- {name} did not exit {timeout_s} s after SIGINT; " \
                f"its stacks before SIGKILL ---\n{dump}"
    return outputs
