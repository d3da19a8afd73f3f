"""A node process stops with the process that started it (`ros2 run`, a launch, a shell, `mm run`), even
when that one dies by SIGKILL. Public: a user's node calls :func:`watch_parent`, a user's supervisor passes
:func:`parent_death_signal` to ``subprocess.Popen``. No rclpy import at module level
(mm_bringup.orchestration.processes, which loads no ROS, imports it).

- In the node: when its parent exits, the node is re-parented (to init or a subreaper), which
  :func:`parent_exited` sees (one ``getppid``). :func:`watch_parent` checks it on a wall timer and then sends
  the process SIGTERM: the node stops as on any SIGTERM (rclpy's default handler, or the node's own).
- In the supervisor: the kernel sends the child SIGTERM when the *thread* that forked it ends (prctl(2),
  ``PR_SET_PDEATHSIG``), so :func:`parent_death_signal` sets it only from the main thread, which ends with
  the process. A node cannot set it for itself: it does not know which of its parent's threads forked it.

The same in a node without this package (10 lines of stdlib, any language alike): record ``getppid()`` at
start; on a wall timer, when ``getppid()`` differs from it (and it was not 1), stop as on SIGTERM.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rclpy.node import Node
    from rclpy.timer import Timer

#: The process that started this one (its parent when this module was imported, early in the process).
PARENT_AT_START = os.getppid()
#: Wall period [s] of :func:`watch_parent`'s check: at most how long a node outlives its parent, plus its stop.
WATCH_PERIOD_S = 0.1
#: prctl(2) option: the signal this process gets when the thread that created it ends.
PR_SET_PDEATHSIG = 1
#: The signal a node gets when its parent dies: a stop (the recorder finalizes its bag).
PARENT_DEATH_SIGNAL = signal.SIGTERM


def parent_exited() -> bool:
    """Whether the process that started this one has exited: this one has another parent (init or a
    subreaper). Always False for a process started by init itself (pid 1), which has nothing to watch."""
    return PARENT_AT_START != 1 and os.getppid() != PARENT_AT_START


def watch_parent(node: Node, period_s: float = WATCH_PERIOD_S) -> Timer:
    """Stop this process when its parent exits: a STEADY wall timer of `period_s` [s] on `node` that, once
    :func:`parent_exited`, logs a warning, cancels itself and sends this process PARENT_DEATH_SIGNAL (SIGTERM).
    Call it in the node's constructor; it returns the timer. The node must be spun (any executor)."""
    if not period_s > 0:
        raise ValueError(f"watch_parent: period_s must be > 0 [s], got {period_s!r}")
    from rclpy.clock import Clock, ClockType  # noqa: PLC0415 - rclpy only in a node's process

    def check() -> None:
        if parent_exited():
            timer.cancel()
            node.get_logger().warning(
                f"the process that started this one (pid {PARENT_AT_START}) exited: stopping")
            os.kill(os.getpid(), PARENT_DEATH_SIGNAL)

    timer = node.create_timer(period_s, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return timer


def parent_death_signal() -> Callable[[], None] | None:
    """A ``preexec_fn`` that makes the child get PARENT_DEATH_SIGNAL when this process dies, or None where it
    cannot work: not Linux, no libc ``prctl``, or not the main thread (the kernel sends the signal when the
    forking *thread* ends; only the main thread ends with the process). In the child, between fork and exec,
    it sets the signal, then sends it at once if the parent has already died (the child was re-parented)."""
    if not sys.platform.startswith("linux") or threading.current_thread() is not threading.main_thread():
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()
    option, signum = ctypes.c_int(PR_SET_PDEATHSIG), ctypes.c_ulong(int(PARENT_DEATH_SIGNAL))

    def set_in_child() -> None:
        prctl(option, signum)
        if os.getppid() != parent:
            os.kill(os.getpid(), PARENT_DEATH_SIGNAL)

    return set_in_child
