"""One simulated robot, tick by tick: plant + actuators + microcontrollers + radio. No ROS.

The bridge node is a thin shell around :class:`Simulator`. Per control tick k (t_k = k dt):

1. :meth:`Simulator.observe` samples the truth at t_k, lets the microcontrollers measure it, and
   passes the measurement through the sensor radio; it returns what the controller PC sees
   (:class:`Observation`).
2. :meth:`Simulator.advance` takes the commands stamped t_k (None for a command that did not come:
   lockstep timeout), sends them through the command radio, lets the motor drivers apply the
   newest command they hold, and steps the plant to t_{k+1}. :data:`HOLD` sends nothing: the
   driver applies what it holds (real time: no new command since the last step).

Motor-driver policy: a command that did not come at tick k zeroes that subsystem's torque for the
step (counted in ``watchdog_trips``). A driver whose held command is older than
``watchdog_timeout_s`` of sim time (radio loss) also applies zero (counted). The initial held
command is zero torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mm_description import topics
from mm_description.errors import ConfigError
from mm_sim.config import HardwareConfig, LinkTicks
from mm_sim.hardware import Measurement, Microcontrollers
from mm_sim.link import RadioChannel
from mm_sim.model_plant import ModelPlant
from mm_sim.plant import Plant, PlantKind, Truth
from mm_sim.pybullet_plant import PyBulletPlant

Array = NDArray[np.float64]

ZERO_WHEELS = np.zeros(2)
ZERO_ARM = np.zeros(3)


class _Hold:
    """The type of :data:`HOLD`."""

    def __repr__(self) -> str:
        return "HOLD"


#: A command argument of :meth:`Simulator.advance`: nothing new sent; the motor driver applies the command it
#: holds (zero once it is older than the watchdog timeout).
HOLD = _Hold()


@dataclass
class Observation:
    """Everything the bridge publishes for tick `k`. Plain (not frozen), built at every tick: treat it as read-only.

    `t`: t_k [s]. `truth`: the plant state (for /ground_truth/odom). `measurement`: what the PC
    received over the radio (for /joint_states and /odom). `tau_applied`: motor torques during the
    previous step [N m], order [R, L, q1, q2, q3].
    """

    k: int
    t: float
    truth: Truth
    measurement: Measurement
    tau_applied: Array


def make_plant(kind: PlantKind, hardware: HardwareConfig, *, physics_dt: float) -> Plant:
    """Construct the plant of `kind` for the preset `hardware`."""
    if kind is PlantKind.PYBULLET:
        return PyBulletPlant(hardware.robot, hardware.actuators, contact=hardware.contact, physics_dt=physics_dt)
    return ModelPlant(hardware.robot, hardware.actuators, physics_dt=physics_dt)


def make_links(link: LinkTicks, seed: int) -> tuple[RadioChannel[Measurement], RadioChannel[Array],
                                                    RadioChannel[Array]]:
    """The three channels of one run (sensor, wheel command, arm command) on one generator seeded `seed`, which
    they draw from in the order of a tick: the sensor's send in :meth:`Simulator.observe`, then the wheels' and
    the arm's in :meth:`Simulator.advance`. The motor drivers start holding zero torque, received at tick 0."""
    rng = np.random.default_rng(seed)
    cmd = dict(latency_ticks=link.command_latency_ticks, jitter_ticks=link.command_jitter_ticks,
               loss=link.command_loss, period_ticks=link.command_period_ticks, rng=rng)
    sensor: RadioChannel[Measurement] = RadioChannel(
        latency_ticks=link.sensor_latency_ticks, jitter_ticks=link.sensor_jitter_ticks, loss=link.sensor_loss,
        period_ticks=link.sensor_period_ticks, rng=rng)
    wheel: RadioChannel[Array] = RadioChannel(initial=ZERO_WHEELS, **cmd)
    arm: RadioChannel[Array] = RadioChannel(initial=ZERO_ARM, **cmd)
    wheel.held_arrived = arm.held_arrived = 0
    return sensor, wheel, arm


class Simulator:
    """The robot behind the radio.

    `plant`: a :class:`~mm_sim.plant.Plant`. `hardware`: the preset. `control_dt`: control period
    [s] (a whole multiple of the plant's physics step). `seed`: of the radio's random generator.
    `watchdog_timeout_s`: motor-driver timeout on the held command, in sim time [s].
    """

    def __init__(self, plant: Plant, hardware: HardwareConfig, *, control_dt: float, seed: int = 0,
                 watchdog_timeout_s: float = 0.1) -> None:
        if not (math.isfinite(control_dt) and control_dt > 0.0):
            raise ConfigError("control_dt", control_dt, "> 0")
        if round(control_dt / plant.physics_dt) < 1:
            raise ConfigError("control_dt", control_dt, f">= the physics step {plant.physics_dt}")
        self.plant = plant
        self.hardware = hardware
        self.control_dt = float(control_dt)
        self.seed = int(seed)
        self.watchdog_ticks = max(1, math.ceil(watchdog_timeout_s / control_dt - 1e-9))
        self.k = 0
        self.watchdog_trips = 0
        self._micro = Microcontrollers(hardware.robot, hardware.sensors, dt=control_dt)
        self._make_links()

    def _make_links(self) -> None:
        link = self.hardware.link.in_ticks(self.control_dt)
        self.sensor_link, self.wheel_link, self.arm_link = make_links(link, self.seed)

    def reset(self, q0: Array, nu0: Array | None = None) -> None:
        """Restart at t = 0 from q0 (6,), nu0 (5,) with fresh counters and radio."""
        self.plant.reset(q0, nu0)
        self.k = 0
        self.watchdog_trips = 0
        self._micro.reset(self.plant.state())
        self._make_links()

    @property
    def t(self) -> float:
        """t_k [s]."""
        return self.k * self.control_dt

    def observe(self) -> Observation:
        """Truth and the PC's view of it at the current tick."""
        truth = self.plant.state()
        measurement = self._micro.sample(truth)
        self.sensor_link.send(self.k, measurement)
        seen = self.sensor_link.receive(self.k)
        if seen is None:  # nothing arrived yet: the PC shows the first measurement (start-up handshake)
            self.sensor_link.held = seen = measurement
        return Observation(k=self.k, t=self.t, truth=truth, measurement=seen, tau_applied=truth.tau_motor)

    def _driver(self, channel: RadioChannel[Array], command: Array | _Hold | None, zero: Array) -> Array:
        if command is None:
            self.watchdog_trips += 1
            return zero
        if not isinstance(command, _Hold):
            channel.send(self.k, command)
        held = channel.receive(self.k)
        if held is None or channel.held_arrived is None or self.k - channel.held_arrived >= self.watchdog_ticks:
            if held is not None:
                self.watchdog_trips += 1
                channel.clear()
            return zero
        return held

    def advance(self, tau_wheels: Array | _Hold | None, tau_arm: Array | _Hold | None) -> None:
        """Apply the commands stamped t_k (None: missing; HOLD: none sent, the held one) and step to t_{k+1}."""
        w = self._driver(self.wheel_link, tau_wheels, ZERO_WHEELS)
        a = self._driver(self.arm_link, tau_arm, ZERO_ARM)
        self.plant.step(w, a, self.control_dt)
        self.k += 1

    def counters(self) -> dict[str, int]:
        """Diagnostic counters of the hardware emulation."""
        return {
            topics.TICKS: self.k,
            "saturations": self.plant.saturations,
            "watchdog_trips": self.watchdog_trips,
            "radio.sensor_lost": self.sensor_link.lost,
            "radio.command_lost": self.wheel_link.lost + self.arm_link.lost,
        }

    def close(self) -> None:
        """Release the plant."""
        self.plant.close()
