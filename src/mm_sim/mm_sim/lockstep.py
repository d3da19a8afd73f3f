"""The bridge's lockstep protocol (no ROS): tick t_k waits for one wheel and one arm command stamped t_k.

After publishing the state stamped t_k the bridge waits (:meth:`Lockstep.wait`). A command is accepted
only while it waits, only if stamped t_k, and only as the first of its side; when both sides are in,
the plant advances with them. If the deadline passes first, the plant advances with what arrived (a
missing side: None, zero torque) and the timeout is counted. Protocol and parameters: the mm_sim README.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mm_description.runtime.sync import StampSync
from numpy.typing import NDArray

Array = NDArray[np.float64]
WHEEL, ARM = "wheel", "arm"
SIDES = (WHEEL, ARM)


@dataclass(frozen=True)
class Rejected:
    """A command refused: `reason` (``stamp`` or ``duplicate``, the counter's suffix) and a sentence."""

    reason: str
    text: str


@dataclass(frozen=True)
class Advance:
    """Advance the plant from tick `t_ns` [ns] with `wheel` (R, L) and `arm` (q1..q3) [N m] (None: not received).
    `missing`: the sides that did not arrive before the deadline (empty when both did)."""

    t_ns: int
    wheel: Array | None
    arm: Array | None
    missing: tuple[str, ...] = ()


class Lockstep:
    """The lockstep state of the bridge: which tick it waits for, the commands received, the deadline.

    `timeout_s` [s]: how long a tick waits for its commands; `first_timeout_s` [s]: the same for tick 0
    (the graph's start-up). `timeouts`: ticks advanced at their deadline.
    """

    def __init__(self, timeout_s: float, first_timeout_s: float) -> None:
        self.timeout_s = float(timeout_s)
        self.first_timeout_s = float(first_timeout_s)
        self._sync: StampSync[Array] = StampSync(SIDES, max_pending=4)
        self._current: dict[str, Array] = {}  # valid commands stamped t_k
        self.waiting = False
        self.tick_ns = 0
        self.deadline_s = 0.0
        self.timeouts = 0

    def wait(self, t_ns: int, now_s: float) -> None:
        """Wait for the commands stamped `t_ns` [ns] (the state of that tick was published at `now_s` [s])."""
        self.tick_ns = t_ns
        self._current = {}
        self.waiting = True
        self.deadline_s = now_s + (self.first_timeout_s if t_ns == 0 else self.timeout_s)

    def stop(self) -> None:
        """Wait no more (the run ended)."""
        self.waiting = False

    def command(self, side: str, t_ns: int, effort: Array) -> Advance | Rejected | None:
        """A valid command of `side` (:data:`WHEEL` or :data:`ARM`) stamped `t_ns` [ns]: Advance when it completes
        the tick, Rejected when it is not for the tick waited for or is the second of its side, None when the
        other side is still awaited."""
        if not self.waiting or t_ns != self.tick_ns:
            return Rejected("stamp", f"stamp {t_ns * 1e-9:.6f} s, the bridge waits for t_k = "
                                     f"{self.tick_ns * 1e-9:.6f} s")
        complete = self._sync.put(side, t_ns, effort)
        if side in self._current and complete is None:
            return Rejected("duplicate", f"second command for t_k = {t_ns * 1e-9:.6f} s")
        self._current[side] = effort
        if complete is None:
            return None
        self.waiting = False
        return Advance(t_ns, complete[WHEEL], complete[ARM])

    def expire(self, now_s: float) -> Advance | None:
        """At `now_s` [s]: Advance with the commands received if the deadline of the tick waited for has passed
        (counted in `timeouts`), else None."""
        if not self.waiting or now_s < self.deadline_s:
            return None
        self.timeouts += 1
        self.waiting = False
        missing = tuple(side for side in sorted(SIDES) if side not in self._current)
        return Advance(self.tick_ns, self._current.get(WHEEL), self._current.get(ARM), missing=missing)
