"""Facts of rclpy's C++ EventsExecutor (rclpy 7.1.6, Jazzy) that the container and the bridge are built around.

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


def test_a_timer_made_by_a_timer_that_cancels_itself_keeps_firing(ros_domain: int) -> None:
    """The bridge's start: a steady start timer cancels itself and creates the 10 ms lockstep watch timer, which
    must then fire until the run ends (its deadline is the only way a tick without commands advances). 50 fresh
    executors, each until the watch timer has fired 20 times."""
    from rclpy.clock import Clock, ClockType

    for trial in range(50):
        context = Context()
        rclpy.init(context=context, domain_id=ros_domain)
        node = rclpy.create_node("events_executor_timers", context=context)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        fired, done, timers = [0], Future(), {}

        def watch() -> None:
            fired[0] += 1
            if fired[0] >= 20 and not done.done():
                done.set_result(True)

        def start() -> None:
            timers["start"].cancel()
            timers["watch"] = node.create_timer(0.005, watch, clock=steady)

        timers["start"] = node.create_timer(0.002, start, clock=steady)
        try:
            executor.spin_until_future_complete(done, timeout_sec=10.0)
            assert done.done(), f"trial {trial}: the watch timer fired {fired[0]} times, then stopped"
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=context)
