"""Node processes of a topic-level test: start named executables with parameters, stop them with SIGINT.

A node must exit 0 on its SIGINT (mm_description.runtime.process does). One that does not within the
timeout is killed, and its Python and native stacks (``py-spy dump --native``, when py-spy is installed,
as ``./mm.sh`` installs it) are appended to its output, so that the failure says where it hung.
Pure Python (subprocess, signal); no ROS import.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from mm_bringup.orchestration.processes import ProcessError, find_executable

#: Wall seconds a node gets to exit after its SIGINT: a failure bound, never a timing assertion.
STOP_TIMEOUT_S = 15.0
#: What every node started by :func:`start_nodes` gets unless told otherwise: /diagnostics every tick period.
DEFAULT_PARAMS: tuple[str, ...] = ("diagnostics_period:=1",)

#: The arm controller's V_des input, remapped away from the platform controller's output.
DESIRED_VELOCITY = "/test/desired_velocity"
#: The four mm_control node processes (executable -> its own parameters), outputs remapped apart so that they
#: do not feed each other and a peer plays every neighbour: a part of the graph tested alone.
CONTROL_NODES: dict[str, list[str]] = {
    "platform_controller": [],
    "arm_controller": [f"desired_velocity_topic:={DESIRED_VELOCITY}"],
    "computed_torque_controller": ["wheel_effort_topic:=/ct/wheel_effort", "joint_effort_topic:=/ct/joint_effort"],
    "trajectory_generator": ["platform_reference_topic:=/gen/platform", "arm_reference_topic:=/gen/arm",
                             "end_effector_topic:=/gen/end_effector"],
}
#: What the peer of CONTROL_NODES publishes (their inputs) ...
CONTROL_INPUTS: dict[str, str] = {
    "/odom": "nav_msgs/msg/Odometry", "/joint_states": "sensor_msgs/msg/JointState",
    "/mm/reference/platform": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/mm/reference/arm": "trajectory_msgs/msg/JointTrajectory",
    DESIRED_VELOCITY: "trajectory_msgs/msg/MultiDOFJointTrajectory", "/clock": "rosgraph_msgs/msg/Clock"}
#: ... and collects (their outputs, as remapped).
CONTROL_OUTPUTS: dict[str, str] = {
    "/mm/platform/wheel_effort": "sensor_msgs/msg/JointState",
    "/mm/platform/desired_velocity": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/mm/arm/joint_effort": "sensor_msgs/msg/JointState", "/ct/wheel_effort": "sensor_msgs/msg/JointState",
    "/ct/joint_effort": "sensor_msgs/msg/JointState", "/gen/platform": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/gen/arm": "trajectory_msgs/msg/JointTrajectory"}


def find_node_executable(name: str) -> str:
    """Path of executable `name`: beside this interpreter or on PATH (a pip or venv install,
    :func:`mm_bringup.orchestration.processes.find_executable`), else ``<prefix>/lib/<package>/<name>`` of a prefix of
    ``AMENT_PREFIX_PATH`` (where colcon installs an ament_python package's console scripts)."""
    try:
        return find_executable(name)
    except ProcessError:
        pass
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        for candidate in sorted(Path(prefix, "lib").glob(f"*/{name}")):
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return str(candidate)
    raise ProcessError(f"executable {name!r} not found beside {sys.executable}, on PATH, "
                       f"nor under lib/<package>/ of AMENT_PREFIX_PATH")


def start_nodes(nodes: Mapping[str, Sequence[str]], domain: int, *, params: Sequence[str] = DEFAULT_PARAMS
                ) -> dict[str, subprocess.Popen[str]]:
    """Start each executable of `nodes` (name -> its own ``NAME:=VALUE`` parameters) with ``--ros-args -p``
    `params` and its own parameters on ROS domain `domain`, stdout and stderr piped together
    (:func:`stop_nodes` collects them)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    procs = {}
    for name, own in nodes.items():
        args = [find_node_executable(name), "--ros-args"]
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


def stop_nodes(procs: Mapping[str, subprocess.Popen[str]], *, timeout_s: float = STOP_TIMEOUT_S) -> dict[str, str]:
    """SIGINT every process at once, then collect each one's output; a process still running `timeout_s` [s]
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


def assert_clean_exit(procs: Mapping[str, subprocess.Popen[str]], outputs: Mapping[str, str]) -> None:
    """AssertionError unless every process of `procs` exited 0 with no Python traceback in its output."""
    for name, proc in procs.items():
        assert proc.returncode == 0, f"{name} exited with {proc.returncode}:\n{outputs.get(name, '')}"
        assert "Traceback" not in outputs.get(name, ""), outputs[name]


class NodeProcesses:
    """The node processes one test started on ROS domain `domain` (the ``node_processes`` fixture).

    :meth:`start` adds processes; :meth:`stop` SIGINTs them and returns their outputs (also kept in
    ``outputs``); whatever is still running when the test ends is stopped by the fixture.
    """

    def __init__(self, domain: int) -> None:
        self.domain = domain
        self.procs: dict[str, subprocess.Popen[str]] = {}
        self.outputs: dict[str, str] = {}

    def start(self, nodes: Mapping[str, Sequence[str]] | str, *own: str, params: Sequence[str] = DEFAULT_PARAMS
              ) -> dict[str, subprocess.Popen[str]]:
        """Start `nodes` (name -> parameters, or one name followed by its parameters) as :func:`start_nodes`."""
        spec = {nodes: list(own)} if isinstance(nodes, str) else dict(nodes)
        clash = sorted(set(spec) & {n for n, p in self.procs.items() if p.poll() is None})
        if clash:
            raise ProcessError(f"already running in this test: {clash}")
        started = start_nodes(spec, self.domain, params=params)
        self.procs.update(started)
        for name in started:
            self.outputs.pop(name, None)
        return started

    def stop(self, names: Sequence[str] | None = None, *, timeout_s: float = STOP_TIMEOUT_S) -> dict[str, str]:
        """Stop `names` (default: every process started) as :func:`stop_nodes`; their outputs."""
        chosen = {n: self.procs[n] for n in (names if names is not None else list(self.procs))
                  if n not in self.outputs}
        self.outputs.update(stop_nodes(chosen, timeout_s=timeout_s))
        return {n: self.outputs[n] for n in (names if names is not None else list(self.procs))}

    def assert_clean_exit(self) -> None:
        """Stop what still runs, then :func:`assert_clean_exit` on every process started."""
        self.stop()
        assert_clean_exit(self.procs, self.outputs)
