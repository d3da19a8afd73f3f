"""Exact-stamp matching of messages, the piece of ``message_filters`` the graph needs.

A node that needs several inputs stamped with the same control tick t_k keeps a
:class:`StampSync`; each arriving (converted) message is ``put`` under its stamp, and when every
input of a stamp is present ``put`` returns them all, once. Older incomplete stamps are dropped
(counted) so memory stays bounded. Stamps are integers in nanoseconds, compared exactly.
Pure Python; no ROS.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable
from typing import Generic, TypeVar

T = TypeVar("T")


class StampSync(Generic[T]):
    """Collects one value per input name per stamp and releases complete sets.

    `inputs`: the names that make a set complete. `max_pending`: how many incomplete stamps are
    kept; beyond that the oldest is discarded and counted in :attr:`dropped`.
    """

    def __init__(self, inputs: Iterable[str], *, max_pending: int = 16) -> None:
        self.inputs = tuple(inputs)
        if not self.inputs:
            raise ValueError("StampSync needs at least one input name")
        self.max_pending = max_pending
        self._pending: OrderedDict[int, dict[str, T]] = OrderedDict()
        self.dropped = 0
        self.duplicates = 0
        self.last_released: int | None = None

    def put(self, name: str, stamp_ns: int, value: T) -> dict[str, T] | None:
        """Add `value` for input `name` at `stamp_ns`; return the complete set if this completed it.

        A value for a stamp already released, or a second value for the same (name, stamp),
        is ignored and counted in :attr:`duplicates`.
        """
        if name not in self.inputs:
            raise KeyError(f"unknown input {name!r}; expected one of {self.inputs}")
        if self.last_released is not None and stamp_ns <= self.last_released:
            self.duplicates += 1
            return None
        slot = self._pending.get(stamp_ns)
        if slot is None:
            slot = self._pending[stamp_ns] = {}
            while len(self._pending) > self.max_pending:
                self._pending.popitem(last=False)
                self.dropped += 1
        if name in slot:
            self.duplicates += 1
            return None
        slot[name] = value
        if len(slot) < len(self.inputs):
            return None
        del self._pending[stamp_ns]
        # Everything older than a released stamp can never be used any more.
        for old in [s for s in self._pending if s < stamp_ns]:
            del self._pending[old]
            self.dropped += 1
        self.last_released = stamp_ns
        return slot

    @property
    def pending(self) -> int:
        """Number of incomplete stamps held."""
        return len(self._pending)
