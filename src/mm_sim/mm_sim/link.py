"""The Zigbee radio between the controller PC and the microcontrollers, in whole control ticks.

A :class:`RadioChannel` carries packets one way. A packet sent at tick k (only on ticks that are
multiples of ``period_ticks``) is lost with probability ``loss``; otherwise it arrives at tick
k + latency + j, j drawn uniformly from {0, ..., jitter}. The receiver holds the newest packet it
has received (by send tick; a late packet older than the one held is discarded). Every send draws the
same numbers from the seeded generator whatever the outcome (a uniform for the loss, and an integer for
the jitter when there is one: ``integers(0, 1)`` draws nothing), so a run is reproducible from its seed.
Pure numpy.
Its batched twin, for studies: :mod:`mm_sim.batched_link` (src/mm_sim/test/test_batched_link.py holds them
equal).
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

    def draw(self, k: int) -> tuple[float, int] | None:
        """What a send at tick `k` draws from the generator: the loss uniform u in [0, 1) and the jitter j [ticks]
        (None on a tick it does not send, which draws nothing). :meth:`send` draws through this method, and so
        does :func:`mm_sim.batched_link.radio_draws`, which replays a run's draws for the batched engine."""
        if k % self.period_ticks:
            return None
        u = self._rng.random()
        j = int(self._rng.integers(0, self.jitter_ticks + 1)) if self.jitter_ticks else 0  # the same stream
        return u, j

    def send(self, k: int, packet: T) -> bool:
        """Offer `packet` at tick `k`; returns whether it went on the air (not skipped, not lost)."""
        drawn = self.draw(k)
        if drawn is None:
            return False
        u, j = drawn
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


#: IEEE 802.15.4 at 2.4 GHz (the Zigbee PHY): one byte on air [s] at 250 kbit/s.
BYTE_S = 8.0 / 250_000.0
#: PHY overhead per frame [bytes]: preamble 4, start-of-frame delimiter 1, length 1.
PHY_BYTES = 6
#: MAC overhead of a data frame [bytes]: frame control 2, sequence 1, PAN id 2, short addresses 2 + 2, FCS 2.
MAC_BYTES = 11
#: An acknowledgement frame on air [bytes] (PHY 6 + MAC 5) and the turnaround before it [s] (12 symbols).
ACK_BYTES, TURNAROUND_S = 11, 192e-6
#: Unslotted CSMA-CA: clear-channel assessment (8 symbols) and the unit backoff period (20 symbols) [s];
#: the first backoff is drawn from 0 .. 2^3 - 1 periods (macMinBE = 3).
CCA_S, BACKOFF_UNIT_S, MIN_BE = 128e-6, 320e-6, 3
#: Interframe spacing after a frame of more than 18 MAC bytes (long, 40 symbols) or fewer (short, 12) [s].
LIFS_S, SIFS_S = 640e-6, 192e-6


def frame_airtime_s(payload_bytes: int, *, acknowledged: bool = True, mean_backoff: bool = True) -> float:
    """Time one data frame of `payload_bytes` occupies the channel [s]: CSMA-CA backoff (mean, or none) and CCA,
    the frame, its acknowledgement, and the interframe spacing (IEEE 802.15.4-2006 at 250 kbit/s)."""
    mac = MAC_BYTES + payload_bytes
    backoff = (2**MIN_BE - 1) / 2.0 * BACKOFF_UNIT_S if mean_backoff else 0.0
    ack = TURNAROUND_S + ACK_BYTES * BYTE_S if acknowledged else 0.0
    return backoff + CCA_S + TURNAROUND_S + (PHY_BYTES + mac) * BYTE_S + ack + (LIFS_S if mac > 18 else SIFS_S)


#: Payloads of the two frames of a control tick [bytes]: the sensor frame (two 32-bit wheel counts, three
#: 16-bit servo positions and three speeds, a 16-bit tick stamp) and the command frame (five 16-bit
#: torques and the stamp).
SENSOR_PAYLOAD, COMMAND_PAYLOAD = 8 + 6 + 6 + 2, 10 + 2


def max_control_rate_hz(*, acknowledged: bool = True, mean_backoff: bool = True,
                        sensor_payload: int = SENSOR_PAYLOAD, command_payload: int = COMMAND_PAYLOAD) -> float:
    """The highest tick rate [Hz] at which one sensor frame and one command frame fit the shared channel."""
    tick = frame_airtime_s(sensor_payload, acknowledged=acknowledged, mean_backoff=mean_backoff) + frame_airtime_s(
        command_payload, acknowledged=acknowledged, mean_backoff=mean_backoff)
    return 1.0 / tick
