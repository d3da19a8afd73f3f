"""The Zigbee radio between the controller PC and the microcontrollers, in whole control ticks.

A :class:`RadioChannel` carries packets one way. A packet sent at tick k (only on ticks that are
multiples of ``period_ticks``) is lost with probability ``loss``; otherwise it arrives at tick
k + latency + j, j drawn uniformly from {0, ..., jitter}. The receiver holds the newest packet it
has received (by send tick; a late packet older than the one held is discarded). Every send draws
exactly two numbers from the seeded generator (loss, jitter), whatever the outcome, so a run is
reproducible from its seed. Pure numpy.
"""

from __future__ import annotations

import heapq
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")


class RadioChannel(Generic[T]):
    """One direction of the radio.

    `latency_ticks`, `jitter_ticks`, `loss`, `period_ticks`: see the module docstring.
    `rng`: the seeded generator (shared by the channels of one run, drawn in a fixed order).
    `initial`: the packet the receiver holds before the first arrival (None: nothing).
    """

    def __init__(self, *, latency_ticks: int, jitter_ticks: int, loss: float, period_ticks: int,
                 rng: np.random.Generator, initial: T | None = None) -> None:
        self.latency_ticks = int(latency_ticks)
        self.jitter_ticks = int(jitter_ticks)
        self.loss = float(loss)
        self.period_ticks = int(period_ticks)
        self._rng = rng
        self._in_flight: list[tuple[int, int, T]] = []  # (arrival tick, send tick, packet)
        self.held: T | None = initial
        self.held_sent: int | None = None
        self.held_arrived: int | None = None
        self.sent = 0
        self.lost = 0
        self.delivered = 0
        self.discarded_late = 0

    def send(self, k: int, packet: T) -> bool:
        """Offer `packet` at tick `k`; returns whether it went on the air (not skipped, not lost)."""
        if k % self.period_ticks:
            return False
        u, j = self._rng.random(), int(self._rng.integers(0, self.jitter_ticks + 1))
        self.sent += 1
        if u < self.loss:
            self.lost += 1
            return False
        heapq.heappush(self._in_flight, (k + self.latency_ticks + j, k, packet))
        return True

    def receive(self, k: int) -> T | None:
        """Deliver everything that has arrived by tick `k`; return the held (newest) packet."""
        flight = self._in_flight
        while flight and flight[0][0] <= k:
            _, sent, packet = heapq.heappop(flight)
            if self.held_sent is not None and sent < self.held_sent:
                self.discarded_late += 1
                continue
            self.held, self.held_sent, self.held_arrived = packet, sent, k
            self.delivered += 1
        return self.held

    def clear(self) -> None:
        """Forget the held packet (after a watchdog trip); packets in flight stay in flight."""
        self.held = None
        self.held_arrived = None
