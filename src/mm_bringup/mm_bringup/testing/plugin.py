"""pytest plugin of the test kit (entry point ``pytest11``: ``mm_bringup``): fixtures for topic-level tests.

- ``ros_domain``: a ROS_DOMAIN_ID leased for the test alone;
- ``peer``: makes :class:`~mm_bringup.testing.peer_node.Peer` nodes on that domain, closed after the test;
- ``node_processes``: a :class:`~mm_bringup.testing.node_processes.NodeProcesses` on that domain, whatever
  still runs stopped with SIGINT after the test;
- ``mm_run``: runs ``mm run ARGS`` on that domain into ``tmp_path/<name>`` (:class:`~mm_bringup.testing.runs.MmRun`).

Loading this module imports no ROS package (the peer's rclpy is imported when the first peer is made).
Guide: docs/testing.md.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from mm_bringup.orchestration.processes import lease_domain

if TYPE_CHECKING:
    from mm_bringup.testing.node_processes import NodeProcesses
    from mm_bringup.testing.peer_node import Peer, Topics
    from mm_bringup.testing.runs import MmRun


@pytest.fixture
def ros_domain() -> Iterator[int]:
    """A ROS_DOMAIN_ID leased for this test alone (:func:`mm_bringup.orchestration.processes.lease_domain`): no
    concurrent test session or `mm run` on this machine uses it while the test runs."""
    with lease_domain() as lease:
        yield lease.domain_id


@pytest.fixture
def peer(ros_domain: int) -> Iterator[Callable[..., Peer]]:
    """``peer(publishers, subscriptions, name=...)``: a new Peer on ``ros_domain`` (topics as Peer takes them:
    contract names, or a mapping topic -> message class or ``pkg/msg/Type``); every peer made is closed after
    the test."""
    from mm_bringup.testing.peer_node import Peer  # noqa: PLC0415 - rclpy only for tests that use it

    made: list[Peer] = []

    def make(publishers: Topics = (), subscriptions: Topics = (), *, name: str | None = None) -> Peer:
        made.append(Peer(name or f"test_peer_{len(made)}", ros_domain, publishers, subscriptions))
        return made[-1]

    yield make
    for p in reversed(made):
        p.close()


@pytest.fixture
def node_processes(ros_domain: int) -> Iterator[NodeProcesses]:
    """Node processes on ``ros_domain``: ``node_processes.start({"exe": ["name:=value"]})``; ``.stop()`` returns
    their outputs; what still runs at the end of the test is stopped with SIGINT (then killed)."""
    from mm_bringup.testing.node_processes import NodeProcesses  # noqa: PLC0415

    procs = NodeProcesses(ros_domain)
    yield procs
    procs.stop()


@pytest.fixture
def mm_run(ros_domain: int, tmp_path: Path) -> Callable[..., MmRun]:
    """``mm_run(*args, name="run", timeout_s=600)``: ``mm run ARGS`` on ``ros_domain`` into ``tmp_path/name``,
    run to its end (:func:`mm_bringup.testing.runs.run_mm`)."""
    from mm_bringup.testing.runs import RUN_TIMEOUT_S, run_mm  # noqa: PLC0415

    def run(*args: str, name: str = "run", timeout_s: float = RUN_TIMEOUT_S) -> Any:
        return run_mm(args, out=tmp_path / name, domain=ros_domain, timeout_s=timeout_s)

    return run
