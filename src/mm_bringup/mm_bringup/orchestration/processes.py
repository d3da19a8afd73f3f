"""Process orchestration without `launch`: start the graph's nodes, watch them, stop them cleanly.

Each node is its own OS process running the same executable `ros2 run` would start (the console
script), with its stdout and stderr written to ``<log_dir>/<name>.log``. The group shares one
environment: the run's own ``ROS_DOMAIN_ID`` and discovery kept on localhost.

No node outlives its supervisor: on Linux each is started with a parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGTERM)``), so when the process that started it dies, even by SIGKILL,
the kernel sends it SIGTERM, a stop (the recorder finalizes its bag). The kernel sends it when the
*thread* that forked the child ends (prctl(2)), so it is set only by a group started from the main
thread; the nodes also watch their parent themselves. Both halves: :mod:`mm_description.runtime.parent`.
Pure Python (subprocess, signal); no ROS import.
"""

from __future__ import annotations

import fcntl
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mm_description.errors import MmError
from mm_description.runtime.dds import dds_environment
from mm_description.runtime.parent import parent_death_signal


class ProcessError(MmError, RuntimeError):
    """A node could not be started, or died."""


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph.

    `name`: label used in logs and reports (also the ROS node name). `executable`: console script
    name (looked up next to the running Python, then on PATH). `ros_args`: what follows
    ``--ros-args``. `essential`: the run fails when this process exits before it is told to stop.
    `rename`: remap the node name to `name` (``-r __node:=<name>``); off for a process hosting several
    nodes (``container``), whose nodes keep their own names.
    """

    name: str
    executable: str
    ros_args: tuple[str, ...] = ()
    args: tuple[str, ...] = ()
    essential: bool = True
    rename: bool = True


@dataclass
class RunningNode:
    spec: NodeSpec
    process: subprocess.Popen[bytes]
    log_path: Path
    stopping: bool = False
    returncode: int | None = None

    def tail(self, lines: int = 15) -> str:
        """The last `lines` lines of the node's log."""
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])


#: Where :func:`lease_domain` keeps one lock file per ROS domain.
DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "mm-ros-domains"


@dataclass
class DomainLease:
    """A ROS_DOMAIN_ID that no other holder of a lease on this machine has: an exclusive ``flock`` on
    ``DOMAIN_LOCK_DIR/<id>.lock``, held by this process until :meth:`release` (or its exit)."""

    domain_id: int
    _fd: int | None = field(default=None, repr=False)

    def release(self) -> None:
        """Give the domain back (idempotent)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def lease_domain(*, low: int = 1, high: int = 232) -> DomainLease:
    """A domain in `low`..`high` leased for this process alone: two runs or test sessions on one machine
    never share one, so their DDS traffic cannot cross (a random pick collides with probability 1/232 per
    pair). Processes that do not take leases (another ROS user) are not seen. Raises ProcessError when every
    domain of the range is held."""
    if not 0 <= low <= high <= 232:
        raise ProcessError(f"domain range {low}..{high} is invalid; allowed: within 0..232")
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(range(low, high + 1))
    random.SystemRandom().shuffle(candidates)
    for domain in candidates:
        fd = os.open(DOMAIN_LOCK_DIR / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return DomainLease(domain, fd)
    raise ProcessError(f"every ROS domain in {low}..{high} is leased by another run on this machine "
                       f"(locks in {DOMAIN_LOCK_DIR})")


def ros_environment(*, domain_id: int, localhost_only: bool = True,
                    base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for the nodes of one run: its own domain, discovery on loopback by default, the graph's Fast DDS
    profile unless the caller names one (:mod:`mm_description.runtime.dds`)."""
    if not 0 <= domain_id <= 232:
        raise ProcessError(f"ROS_DOMAIN_ID = {domain_id} is invalid; allowed: 0..232")
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    if localhost_only:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    dds_environment(env)
    prefix = str(Path(sys.prefix))
    paths = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if prefix not in paths:
        env["AMENT_PREFIX_PATH"] = os.pathsep.join([prefix, *paths])
    env["PYTHONUNBUFFERED"] = "1"
    return env


def run_processes(params_file: Path) -> dict[str, int]:
    """{name: pid} of the live processes started with ``--params-file params_file`` (Linux: read from /proc).

    A process is named after its ``__node:=`` remapping, or ``container`` for one hosting several nodes
    (``--nodes``). For watching a run from outside its ProcessGroup (tests, soak measurements)."""
    found: dict[str, int] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().decode(errors="ignore").split("\0")
        except OSError:
            continue
        if str(params_file) not in argv:
            continue
        names = [a.split(":=", 1)[1] for a in argv if a.startswith("__node:=")]
        if names:
            found[names[0]] = int(entry.name)
        elif "--nodes" in argv:
            found["container"] = int(entry.name)
    return found


def find_executable(name: str) -> str:
    """Path of console script `name`: a path as given, else beside this interpreter (the venv's
    bin/), else on PATH."""
    if os.sep in name:
        if os.access(name, os.X_OK):
            return name
        raise ProcessError(f"executable {name!r} not found or not executable")
    local = Path(sys.executable).with_name(name)
    if local.exists():
        return str(local)
    found = shutil.which(name)
    if found is None:
        raise ProcessError(f"executable {name!r} not found next to {sys.executable} nor on PATH")
    return found


@dataclass
class ProcessGroup:
    """The running processes of one graph; a context manager that always stops them."""

    env: dict[str, str]
    log_dir: Path
    nodes: dict[str, RunningNode] = field(default_factory=dict)

    def start(self, spec: NodeSpec) -> RunningNode:
        """Start `spec`'s executable with ``--ros-args [-r __node:=<name>] <ros_args>``, in a session of its
        own (a terminal's ctrl-c reaches the supervisor only), with the parent-death signal (module docstring)."""
        if spec.name in self.nodes:
            raise ProcessError(f"a node named {spec.name!r} is already running")
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{spec.name}.log"
        rename = ("-r", f"__node:={spec.name}") if spec.rename else ()
        cmd = [find_executable(spec.executable), *spec.args, "--ros-args", *rename, *spec.ros_args]
        log = log_path.open("wb")
        try:
            proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True,
                                    preexec_fn=parent_death_signal())  # prctl only, see its doc
        except OSError as exc:
            raise ProcessError(f"cannot start {spec.name} ({cmd[0]}): {exc}") from exc
        finally:
            log.close()
        node = RunningNode(spec, proc, log_path)
        self.nodes[spec.name] = node
        return node

    def poll(self) -> list[RunningNode]:
        """Nodes that have exited since the last poll without being asked to stop."""
        died = []
        for node in self.nodes.values():
            if node.returncode is None:
                code = node.process.poll()
                if code is not None:
                    node.returncode = code
                    if not node.stopping:
                        died.append(node)
        return died

    def stop(self, names: Sequence[str] | None = None, *, timeout_s: float = 10.0) -> dict[str, int]:
        """Stop nodes: SIGINT, then SIGTERM, then SIGKILL, each after `timeout_s` / 2 of waiting.

        Returns each stopped node's exit code (negative: killed by that signal).
        """
        targets = [self.nodes[n] for n in (names or list(self.nodes))]
        for node in targets:
            node.stopping = True
        for sig, wait in ((signal.SIGINT, timeout_s / 2), (signal.SIGTERM, timeout_s / 2), (signal.SIGKILL, 5.0)):
            alive = [n for n in targets if n.process.poll() is None]
            if not alive:
                break
            for node in alive:
                try:
                    node.process.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and any(n.process.poll() is None for n in alive):
                time.sleep(0.02)
        for node in targets:
            node.returncode = node.process.wait()
        return {node.spec.name: int(node.returncode) for node in targets if node.returncode is not None}

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
