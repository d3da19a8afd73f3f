"""The radio of :mod:`mm_sim.link` and the motor drivers' watchdog of :mod:`mm_sim.sim` for N runs at once.

Each run i has its own :class:`~mm_sim.config.LinkTicks` (its radio at the batch's control rate) and seed. A run's
random numbers do not depend on what happens in it (every send draws the same numbers whatever the outcome,
:meth:`RadioChannel.draw`), so :func:`radio_draws` replays them once, before the run, from the same generator in the
same order as :class:`mm_sim.sim.Simulator` (sensor, wheels, arm at each tick); the batch then applies them as
arrays.

:class:`BatchRadioChannel` is one direction for the batch: a packet sent at tick s (s a multiple of the period) is
lost when its uniform is below the loss, else arrives at s + latency + j; the receiver holds the newest packet by
send tick. :class:`BatchRadio` is the three channels of a run and the motor drivers: a driver whose held command
arrived `watchdog_ticks` or more ago applies zero and forgets it (a trip), as ``Simulator._driver`` does. Arrays
with the sample on axis 0 (the draw tables: tick on axis 0)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mm_sim.config import LinkTicks
from mm_sim.sim import make_links

Array = NDArray[np.float64]

#: The three channels of a run, in the order a tick draws for them.
CHANNELS = ("sensor", "wheel", "arm")


def draws_random_numbers(link: LinkTicks) -> bool:
    """Whether a run's outcome depends on its draws (some loss or jitter on either side)."""
    return any(getattr(link, f"{side}_{name}") for side in ("command", "sensor") for name in ("loss", "jitter_ticks"))


def radio_draws(link: LinkTicks, seed: int, ticks: int) -> tuple[Array, Array]:
    """The loss uniforms u (ticks, 3) and jitters j (ticks, 3) [ticks] the channels of one :class:`Simulator`
    run seeded `seed` draw in its first `ticks` ticks (columns :data:`CHANNELS`), by the channels themselves
    (:func:`mm_sim.sim.make_links`, :meth:`RadioChannel.draw`) in the order of a tick; u = 1 (never lost) and j = 0
    on a tick a channel does not send."""
    channels = make_links(link, seed)
    u, j = np.ones((ticks, 3)), np.zeros((ticks, 3), dtype=np.int64)
    for k in range(ticks):
        for c, channel in enumerate(channels):
            drawn = channel.draw(k)
            if drawn is not None:
                u[k, c], j[k, c] = drawn
    return u, j


class BatchRadioChannel:
    """One direction of the radio for N runs (module docstring): `latency`, `jitter`, `period` [ticks] and `loss`
    (N,) each; `u`, `j` (ticks, N) the draws of each run's sends; `initial` (N, width) the packet held before the
    first arrival (received at tick 0 when `initial_arrived`, else none held)."""

    def __init__(self, *, latency: Array, jitter: Array, loss: Array, period: Array, u: Array, j: Array,
                 initial: Array, initial_arrived: bool) -> None:
        self.latency = np.asarray(latency, dtype=np.int64)
        self.jitter = np.asarray(jitter, dtype=np.int64)
        self.loss = np.asarray(loss, dtype=float)
        self.period = np.asarray(period, dtype=np.int64)
        self.u, self.j = u, j
        n, width = initial.shape
        self.n = n
        depth = int((self.latency + self.jitter).max(initial=0)) + 1  # a packet is in flight this long at most
        self._packets = np.zeros((depth, n, width))
        self._sent = np.full((depth, n), -1, dtype=np.int64)  # send tick of each slot (-1: nothing on the air)
        self._arrival = np.zeros((depth, n), dtype=np.int64)
        self.held = np.array(initial, dtype=float)
        self.holding = np.full(n, bool(initial_arrived))  # False: nothing held (RadioChannel.held is None)
        self.held_sent = np.full(n, -1, dtype=np.int64)  # -1: none received yet (RadioChannel.held_sent None)
        self.held_arrived = np.zeros(n, dtype=np.int64)
        self.lost = np.zeros(n, dtype=np.int64)
        self._rows = np.arange(n)

    def send(self, k: int, packets: Array, counting: Array) -> None:
        """Offer each run's packet (N, width) at tick `k`; `counting` (N,): the runs whose losses are counted."""
        on_air = k % self.period == 0
        lost = on_air & (self.u[k] < self.loss)
        self.lost += lost & counting
        slot = k % self._packets.shape[0]
        self._packets[slot] = packets
        self._sent[slot] = np.where(on_air & ~lost, k, -1)
        self._arrival[slot] = k + self.latency + self.j[k]

    def receive(self, k: int) -> Array:
        """Deliver what has arrived by tick `k`: each run holds its newest packet by send tick; the held (N, width)
        (meaningful where :attr:`holding`)."""
        arrived = (self._sent > self.held_sent) & (self._arrival <= k)
        newest = np.where(arrived, self._sent, -1)
        slot = newest.argmax(axis=0)
        sent = newest[slot, self._rows]
        new = sent > self.held_sent
        self.held = np.where(new[:, None], self._packets[slot, self._rows], self.held)
        self.held_sent = np.where(new, sent, self.held_sent)
        self.held_arrived = np.where(new, k, self.held_arrived)
        self.holding |= new
        return self.held


class BatchRadio:
    """The sensor and command channels of N runs (`links[i]`, `seeds[i]`) over at most `ticks` ticks, and the
    motor drivers with their watchdog of `watchdog_ticks` [ticks] (:class:`mm_sim.sim.Simulator`'s)."""

    def __init__(self, links: Sequence[LinkTicks], seeds: Sequence[int], *, ticks: int, watchdog_ticks: int) -> None:
        n = len(links)
        self.watchdog_ticks = int(watchdog_ticks)
        u, j = np.ones((ticks, 3, n)), np.zeros((ticks, 3, n), dtype=np.int64)
        for i, (link, seed) in enumerate(zip(links, seeds)):
            if draws_random_numbers(link):  # otherwise the draws change nothing: u = 1 and j = 0 stand for them
                u[:, :, i], j[:, :, i] = radio_draws(link, int(seed), ticks)

        def side(name: str) -> dict[str, Array]:
            return {key: np.array([getattr(link, f"{name}_{attr}") for link in links])
                    for key, attr in (("latency", "latency_ticks"), ("jitter", "jitter_ticks"), ("loss", "loss"),
                                      ("period", "period_ticks"))}

        self.sensor = BatchRadioChannel(**side("sensor"), u=u[:, 0], j=j[:, 0], initial=np.zeros((n, 15)),
                                        initial_arrived=False)
        self.wheel = BatchRadioChannel(**side("command"), u=u[:, 1], j=j[:, 1], initial=np.zeros((n, 2)),
                                       initial_arrived=True)
        self.arm = BatchRadioChannel(**side("command"), u=u[:, 2], j=j[:, 2], initial=np.zeros((n, 3)),
                                     initial_arrived=True)
        self.watchdog_trips = np.zeros(n, dtype=np.int64)
        self._first = np.zeros((n, 15))

    def observe(self, k: int, measurement: Array, counting: Array) -> Array:
        """What the PC receives at tick `k` of the measurements (N, 15) sent at it: each run's newest arrived, the
        first measurement before any arrives (the start-up handshake of :meth:`Simulator.observe`)."""
        if k == 0:
            self._first = measurement.copy()
        self.sensor.send(k, measurement, counting)
        held = self.sensor.receive(k)
        return np.where(self.sensor.holding[:, None], held, self._first)

    def _driver(self, channel: BatchRadioChannel, k: int, command: Array, counting: Array) -> Array:
        channel.send(k, command, counting)
        held = channel.receive(k)
        stale = ~channel.holding | (k - channel.held_arrived >= self.watchdog_ticks)
        self.watchdog_trips += stale & channel.holding & counting
        channel.holding &= ~stale
        return np.where(stale[:, None], 0.0, held)

    def drive(self, k: int, tau_v: Array, tau_r: Array, counting: Array) -> tuple[Array, Array]:
        """The torques the motor drivers apply during tick `k` (wheels (N, 2), arm (N, 3)) [N m] for the commands
        sent at it; `counting` (N,): the runs whose trips and losses are counted."""
        return self._driver(self.wheel, k, tau_v, counting), self._driver(self.arm, k, tau_r, counting)

    def counters(self, i: int) -> dict[str, int]:
        """Run `i`'s counters as :meth:`Simulator.counters` names them."""
        return {"watchdog_trips": int(self.watchdog_trips[i]), "radio.sensor_lost": int(self.sensor.lost[i]),
                "radio.command_lost": int(self.wheel.lost[i] + self.arm.lost[i])}
