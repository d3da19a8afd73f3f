"""A short `mm run` in a test, and what its bag holds (read with mm_bringup.bag, decoded with rosbags).

`mm run` runs as a subprocess of the test, on the test's ROS domain (nodes the test started there join
its graph, e.g. a controller standing in for one left out with ``--without``) and into a directory of
the test's own. No ROS import: the messages of a bag are decoded by rosbags' Jazzy type store, as
plain dataclasses with the fields of the ROS message (``msg.header.stamp.sec``, ``msg.effort``, ...).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from mm_bringup.bag import bag_info, read_messages
from mm_description.runtime.stamps import stamp_to_ns

#: Wall seconds a `mm run` may take before the test fails (start-up, the run, the analysis): a failure bound.
RUN_TIMEOUT_S = 600.0
#: Wall seconds `mm run` gets to stop its nodes after a SIGINT before it is killed.
INTERRUPT_TIMEOUT_S = 60.0


@cache
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415 - only when decoding

    return get_typestore(Stores.ROS2_JAZZY)


def stamp_ns(msg: Any) -> int:
    """The header stamp of `msg` [ns] (an rclpy or a rosbags message)."""
    return stamp_to_ns(msg.header.stamp)


def bag_messages(bag: str | os.PathLike[str], topic: str) -> list[Any]:
    """Every message of `topic` in the bag directory `bag`, decoded, in log-time order (split bags too)."""
    types = bag_info(bag).types
    if topic not in types:
        raise AssertionError(f"the bag {bag} has no topic {topic}; it has {sorted(types)}")
    store = _typestore()
    return [store.deserialize_cdr(m.data, types[topic]) for m in read_messages(bag, topics=[topic])]


def bag_payloads(bag: str | os.PathLike[str]) -> dict[str, list[bytes]]:
    """The serialized CDR payloads of the bag directory `bag`, per topic, in log-time order."""
    out: dict[str, list[bytes]] = {}
    for m in read_messages(bag):
        out.setdefault(m.topic, []).append(bytes(m.data))
    return out


@dataclass(frozen=True)
class MmRun:
    """A finished `mm run`: its arguments, exit status, console output (stdout and stderr) and run directory."""

    args: tuple[str, ...]
    returncode: int
    output: str
    out: Path

    @property
    def bag(self) -> Path:
        """The run's bag directory."""
        return self.out / "bag"

    @property
    def counts(self) -> dict[str, int]:
        """Messages per topic in the bag (its metadata.yaml)."""
        return bag_info(self.bag).counts

    def messages(self, topic: str) -> list[Any]:
        """Every message of `topic` in the bag, decoded (:func:`bag_messages`)."""
        return bag_messages(self.bag, topic)

    @property
    def metrics(self) -> dict[str, Any]:
        """The run's metrics.json."""
        return json.loads((self.out / "metrics.json").read_text(encoding="utf-8"))

    @property
    def info(self) -> dict[str, Any]:
        """The run's run.json (what it was asked for)."""
        return json.loads((self.out / "run.json").read_text(encoding="utf-8"))

    def assert_ok(self) -> None:
        """AssertionError with the run's output unless it exited 0."""
        assert self.returncode == 0, f"mm run {' '.join(self.args)} exited {self.returncode}:\n{self.output}"


def run_mm(args: Sequence[str], *, out: Path, domain: int, timeout_s: float = RUN_TIMEOUT_S) -> MmRun:
    """``mm run --out OUT --domain-id DOMAIN --no-progress ARGS`` in a subprocess, to its end.

    Past `timeout_s` [s] it gets SIGINT (it stops its nodes, the bag is finalized), then SIGKILL after
    INTERRUPT_TIMEOUT_S, and the test fails with its output.
    """
    argv = ("--out", str(out), "--domain-id", str(domain), "--no-progress", *args)
    proc = subprocess.Popen([sys.executable, "-m", "mm_bringup.cli", "run", *argv], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        output = proc.communicate(timeout=timeout_s)[0]
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            output = proc.communicate(timeout=INTERRUPT_TIMEOUT_S)[0]
        except subprocess.TimeoutExpired:
            proc.kill()
            output = proc.communicate()[0]
        raise AssertionError(f"mm run {' '.join(argv)} did not end within {timeout_s:g} s:\n{output}") from None
    return MmRun(tuple(argv), proc.returncode, output or "", Path(out))
