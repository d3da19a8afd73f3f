"""Facts of rclpy's C++ EventsExecutor (rclpy 7.1.6, Jazzy) that the container is built around.

``mm_bringup.nodes.container`` spins in long executor calls with a wall poll timer for signals,
instead of a loop of short calls, because of the first fact; when rclpy fixes it, the strict xfail
below fails, and the workaround can go.
"""

from __future__ import annotations

import gc
import tracemalloc
from collections.abc import Callable, Iterator

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402
from rclpy.experimental.events_executor import EventsExecutor  # noqa: E402
from rclpy.task import Future  # noqa: E402

CALLS = 2000


@pytest.fixture
def executor(ros_domain: int) -> Iterator[EventsExecutor]:
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node("events_executor_probe", context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    try:
        yield executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def _objects_left_by(call: Callable[[], object], calls: int) -> int:
    """Python memory blocks still allocated after `calls` calls of `call` (tracemalloc), beyond a warm-up."""
    for _ in range(100):
        call()
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        for _ in range(calls):
            call()
        gc.collect()
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    here = [s for s in after.compare_to(before, "filename") if s.traceback[0].filename == __file__]
    return sum(s.count_diff for s in here)


@pytest.mark.xfail(strict=True, reason="rclpy 7.1.6: each EventsExecutor.spin_until_future_complete call leaks "
                                       "a Python object (and about 30 B more of native memory)")
def test_a_timed_spin_until_future_complete_leaves_nothing_behind(executor: EventsExecutor) -> None:
    pending = Future()
    left = _objects_left_by(lambda: executor.spin_until_future_complete(pending, timeout_sec=0.0001), CALLS)
    print(f"{left} Python blocks left by {CALLS} calls of spin_until_future_complete")
    assert left < CALLS // 10


def test_a_timed_spin_once_leaves_nothing_behind(executor: EventsExecutor) -> None:
    """The control case: the same executor's spin_once does not leak, so the probe can see no leak."""
    left = _objects_left_by(lambda: executor.spin_once(timeout_sec=0.0001), CALLS)
    print(f"{left} Python blocks left by {CALLS} calls of spin_once")
    assert left < CALLS // 10
