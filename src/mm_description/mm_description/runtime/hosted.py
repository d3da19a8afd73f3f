"""What a node offers the process that hosts it (:func:`mm_description.runtime.process.host`): pure, no rclpy.

Two roles end a run. The node that steps the clock (the bridge) completes `finished` after its last tick
and tells how far it got (:class:`Progress`). The node that records the run (the recorder) must take every
message of it before the process ends: :meth:`RunRecorder.drain` hands it the clock's progress, and its
`finished` completes once it holds every per-tick message of it (or it gave up waiting, and said so).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable


@dataclass(frozen=True)
class Progress:
    """How far the run's clock got: `ticks` stepped, `published` messages per topic (fewer than `ticks` in
    real time, where a late tick publishes the newest state only), `realtime` or lockstep."""

    ticks: int
    published: Mapping[str, int] = field(default_factory=dict)
    realtime: bool = False


@runtime_checkable
class RunClock(Protocol):
    """A node whose end is the run's end (the bridge). `finished`: an rclpy Future, done after the last tick."""

    finished: Any

    def progress(self) -> Progress:
        """Ticks stepped and messages published so far."""


@runtime_checkable
class RunRecorder(Protocol):
    """A node that records the run (the recorder). `finished`: an rclpy Future, done once the recorder has
    ended the run by itself (it read the clock's last report) or after :meth:`drain` once it holds the run."""

    finished: Any

    def recorded(self) -> Mapping[str, int]:
        """Messages recorded so far, per topic."""

    def drain(self, end: Progress) -> None:
        """The clock has ended at `end`: complete `finished` once every per-tick message of it is recorded."""

    def finalize(self) -> None:
        """Complete the recording's files (idempotent); the host calls it before the middleware's teardown."""


def done_or_stalled(done: Callable[[], bool], progress: Callable[[], int], *, idle_s: float,
                    clock: Callable[[], float] = time.monotonic) -> Callable[[], bool]:
    """A predicate for a wait that gives up when nothing moves: true once `done()`, or once `progress()` (a count
    that only grows, e.g. messages recorded) has not grown for `idle_s` [s] of `clock` (the end of a run: `mm run`
    waiting for the recorder's counts, a recorder for the bridge's last ticks)."""
    last = [progress(), clock()]

    def check() -> bool:
        if done():
            return True
        count, now = progress(), clock()
        if count > last[0]:
            last[:] = [count, now]
            return False
        return now - last[1] >= idle_s

    return check
