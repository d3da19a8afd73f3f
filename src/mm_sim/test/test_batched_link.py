"""The batched radio and watchdog give each run what mm_sim.sim.Simulator gives it alone, tick by tick: the
measurement the PC sees, the torques the motor drivers apply, the losses and the watchdog trips."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mm_sim.batched_link import BatchRadio, radio_draws
from mm_sim.config import LinkConfig, LinkTicks, load_preset
from mm_sim.plant import Truth
from mm_sim.sim import Simulator, make_links

TICKS = 300
WATCHDOG_TICKS = 20
DT = 0.01  # [s], the control period of these runs


class _TickPlant:
    """A plant whose state carries its tick count (x = k + 1) and which keeps the torques it is given."""

    physics_dt = 0.01
    saturations = 0

    def __init__(self) -> None:
        self.k = 0
        self.applied: list[np.ndarray] = []

    def reset(self, q0: np.ndarray, nu0: np.ndarray | None = None) -> None:
        self.k = 0

    def state(self) -> Truth:
        z = np.zeros(2)
        return Truth(t=self.k * self.physics_dt, q=np.array([self.k + 1.0, 0, 0, 0, 0, 0]), V=z, q_r_dot=np.zeros(3),
                     wheel_angles=z, wheel_rates=z, tau_motor=np.zeros(5))

    def step(self, tau_wheels: np.ndarray, tau_arm: np.ndarray, dt: float) -> None:
        self.applied.append(np.concatenate((tau_wheels, tau_arm)))
        self.k += 1

    def close(self) -> None:
        pass


def _in_seconds(link: LinkTicks) -> LinkConfig:
    """The hardware file's radio [s] that is `link` at the period DT."""
    return LinkConfig(**{name.replace("_ticks", "_s"): (value * DT if name.endswith("_ticks") else value)
                         for name, value in vars(link).items()})


LINKS = [
    LinkTicks(),
    LinkTicks(command_latency_ticks=3, sensor_latency_ticks=2, command_jitter_ticks=4, sensor_jitter_ticks=2,
               command_loss=0.3, sensor_loss=0.2),
    LinkTicks(command_period_ticks=25, sensor_period_ticks=3),  # a command older than the watchdog between two
    LinkTicks(command_latency_ticks=WATCHDOG_TICKS + 5, command_loss=0.05),  # the start-up trip
    LinkTicks(command_latency_ticks=WATCHDOG_TICKS, sensor_loss=0.5, sensor_jitter_ticks=5, command_period_ticks=2),
    LinkTicks(command_loss=0.9, command_jitter_ticks=1),  # long silences: trips and recoveries
]
SEEDS = [0, 3, 1, 7, 11, 5]


def test_the_batched_radio_is_the_simulators_on_every_run() -> None:
    hw = load_preset("ideal")
    sims = []
    for link, seed in zip(LINKS, SEEDS):
        plant = _TickPlant()
        assert _in_seconds(link).in_ticks(DT) == link
        sim = Simulator(plant, replace(hw, link=_in_seconds(link)), control_dt=DT, seed=seed,
                        watchdog_timeout_s=WATCHDOG_TICKS * DT)
        sim.reset(np.zeros(6))
        sims.append((sim, plant))
    radio = BatchRadio(LINKS, SEEDS, ticks=TICKS, watchdog_ticks=WATCHDOG_TICKS)
    everyone = np.ones(len(LINKS), dtype=bool)
    rng = np.random.default_rng(0)
    for k in range(TICKS):
        seen = [s.observe().measurement.odom_pose[0] for s, _ in sims]  # the tick each run's PC sees
        measured = np.zeros((len(LINKS), 15))
        measured[:, 10] = k + 1
        np.testing.assert_array_equal(radio.observe(k, measured, everyone)[:, 10], seen)
        tau = rng.normal(size=(len(LINKS), 5))
        for i, (s, _) in enumerate(sims):
            s.advance(tau[i, :2], tau[i, 2:])
        tau_v, tau_r = radio.drive(k, tau[:, :2], tau[:, 2:], everyone)
        np.testing.assert_array_equal(np.concatenate((tau_v, tau_r), axis=1), [p.applied[-1] for _, p in sims])
    for i, (s, _) in enumerate(sims):
        counters = s.counters()
        assert radio.counters(i) == {name: counters[name] for name in radio.counters(i)}
    assert radio.counters(2)["watchdog_trips"] > 0 and radio.counters(3)["watchdog_trips"] == 2
    assert radio.counters(4)["watchdog_trips"] == 0  # a command as old as the timeout still drives


def test_the_draws_are_the_channels_own_in_the_order_of_a_tick() -> None:
    link = LinkTicks(command_jitter_ticks=2, command_loss=0.1, sensor_period_ticks=2, sensor_jitter_ticks=1)
    u, j = radio_draws(link, 4, 10)
    sensor, wheel, arm = make_links(link, 4)
    for k in range(10):
        for c, channel in enumerate((sensor, wheel, arm)):
            drawn = channel.draw(k)
            assert (u[k, c], j[k, c]) == (drawn if drawn is not None else (1.0, 0))
    assert u[1, 0] == 1.0  # the sensor sends every second tick: nothing drawn at tick 1
