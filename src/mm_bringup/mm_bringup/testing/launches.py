"""``experiment.launch.py`` run as ``ros2 launch`` runs it, in a subprocess, for tests that check a launch by its
exit status and its log (launch's Python API: ``LaunchService`` with the file included and the arguments given as
``name:=value``). Needs `launch` and `launch_ros` importable in the subprocess (a ROS 2 install; not on PyPI)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

from mm_description.runtime.dds import dds_environment

#: The project's launch file.
LAUNCH_FILE = Path(str(resources.files("mm_bringup") / "launch" / "experiment.launch.py"))
#: What ``ros2 launch FILE name:=value ...`` does with launch's Python API; exits with the launch's status.
RUNNER = """
import sys
from launch import LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
path, *pairs = sys.argv[1:]
service = LaunchService(argv=pairs)
service.include_launch_description(IncludeLaunchDescription(
    PythonLaunchDescriptionSource(path), launch_arguments=[tuple(p.split(':=', 1)) for p in pairs]))
sys.exit(service.run())
"""
#: Failure bound [s] of a short launch from start to end (a bound, never a timing assertion).
LAUNCH_TIMEOUT_S = 240.0


def start_launch(domain: int, out: Path, *args: str, env: Mapping[str, str] | None = None,
                 launch_file: Path = LAUNCH_FILE) -> subprocess.Popen[str]:
    """`launch_file` with `args` (``name:=value``) on ROS domain `domain`, discovery on localhost, its log in
    ``out/launch.log``, in the environment `env` (default: this process's) with the graph's Fast DDS profile
    unless `env` names one (:mod:`mm_description.runtime.dds`)."""
    environment = dds_environment(dict(os.environ if env is None else env, ROS_DOMAIN_ID=str(domain),
                                       ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    out.mkdir(parents=True, exist_ok=True)
    with (out / "launch.log").open("w") as log:
        return subprocess.Popen([sys.executable, "-c", RUNNER, str(launch_file), *args], env=environment,
                                stdout=log, stderr=subprocess.STDOUT, text=True)


class LaunchTimeout(AssertionError):
    """A launch that did not end within its bound; the message holds its log."""


def finish(proc: subprocess.Popen[str], out: Path, *, timeout_s: float = LAUNCH_TIMEOUT_S) -> tuple[int, str]:
    """Wait for the launch (SIGINT, then kill it, past `timeout_s` [s], and raise :class:`LaunchTimeout`):
    (exit status, its log)."""
    try:
        code = proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
        raise LaunchTimeout(f"the launch did not end within {timeout_s} s:\n{(out / 'launch.log').read_text()}") \
            from None
    return code, (out / "launch.log").read_text()
