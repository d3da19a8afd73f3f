"""Motor models shared by both plants: torque-speed saturation and joint friction.

Actuator order everywhere in mm_sim: [wheel_right, wheel_left, arm_joint_1, arm_joint_2, arm_joint_3].
Rates omega are joint rates at the gearbox output [rad/s] (wheel spin relative to the chassis, arm
joint rates); torques are at the gearbox output [N m].

Both plants hold the actuator torque constant over one physics step (zero-order hold at the
physics rate), computed from the rates at the start of the step, so the PyBullet and the
exact-model plant see the same discrete actuator.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mm_description.params import RobotParams
from mm_sim.config import ActuatorConfig

Array = NDArray[np.float64]

N_ACTUATORS = 5


class Actuators:
    """Five DC actuators (two wheel motors, three MX-64T servos) with the effects of `config`.

    `params`: the limits and friction coefficients (``wheel_*``, ``servo_*`` fields).
    :attr:`saturations`: how many (actuator, physics step) pairs had their command clipped.
    """

    def __init__(self, params: RobotParams, config: ActuatorConfig) -> None:
        self.config = config
        w, s = (0, 1), (2, 3, 4)
        self.stall = np.empty(N_ACTUATORS)
        self.omega_0 = np.empty(N_ACTUATORS)
        self.viscous = np.zeros(N_ACTUATORS)
        self.coulomb = np.zeros(N_ACTUATORS)
        self.stall[list(w)] = params.wheel_torque_limit
        self.stall[list(s)] = params.servo_torque_limit
        self.omega_0[list(w)] = params.wheel_speed_limit
        self.omega_0[list(s)] = params.servo_speed_limit
        if config.viscous:
            self.viscous[list(w)] = params.wheel_viscous
            self.viscous[list(s)] = params.servo_viscous
        if config.coulomb:
            self.coulomb[list(w)] = params.wheel_coulomb
            self.coulomb[list(s)] = params.servo_coulomb
        self._any_friction = bool(config.viscous or config.coulomb)
        self._inv_scale = 1.0 / config.coulomb_velocity_scale
        self.saturations = 0

    def motor_torque(self, tau_cmd: Array, omega: Array) -> Array:
        """Torque the motors deliver [N m] for the commanded `tau_cmd` at rates `omega` [rad/s].

        Torque saturation clips to +-stall; speed saturation clips to the DC-motor envelope
        [-T_s (1 + omega/omega_0), T_s (1 - omega/omega_0)] intersected with +-T_s. Clipped
        actuators are counted in :attr:`saturations`.
        """
        c = self.config
        if not (c.torque_saturation or c.speed_saturation):
            return tau_cmd
        if c.speed_saturation:
            ratio = omega / self.omega_0
            hi = np.minimum(self.stall * (1.0 - ratio), self.stall)
            lo = np.maximum(-self.stall * (1.0 + ratio), -self.stall)
        else:
            hi, lo = self.stall, -self.stall
        tau = np.minimum(np.maximum(tau_cmd, lo), hi)
        clipped = int(np.count_nonzero(tau != tau_cmd))
        if clipped:
            self.saturations += clipped
        return tau

    def friction(self, omega: Array) -> Array:
        """Friction torque on each joint [N m] (opposes motion): -b omega - tau_c tanh(omega / omega_s)."""
        if not self._any_friction:
            return np.zeros(N_ACTUATORS)
        return -self.viscous * omega - self.coulomb * np.tanh(omega * self._inv_scale)

    def joint_torque(self, tau_cmd: Array, omega: Array) -> tuple[Array, Array]:
        """(motor torque, net joint torque = motor torque + friction) [N m] for one physics step."""
        tau_m = self.motor_torque(tau_cmd, omega)
        return tau_m, tau_m + self.friction(omega)
