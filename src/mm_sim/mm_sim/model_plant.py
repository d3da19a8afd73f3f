"""The exact-model plant: mm_description's constrained forward dynamics integrated with RK4.

No contacts: the rolling constraint of eq. 2-3 holds exactly, and the dynamics are those the
controllers' model assumes, plus the actuator model of :mod:`mm_sim.actuators` (zero-order hold at
the physics step). For verification runs.
"""

from __future__ import annotations

import numpy as np

from mm_description import kinematics as kin
from mm_description.dynamics import Model
from mm_description.params import RobotParams
from mm_sim.actuators import Actuators
from mm_sim.config import ActuatorConfig
from mm_sim.plant import Array, PlantError, Truth, substeps


class ModelPlant:
    """RK4 integration of :meth:`mm_description.dynamics.Model.forward_dynamics`.

    `physics_dt`: RK4 step [s] (default 1/2000). The integrated state is q (6,), nu = [v, w, q_r_dot]
    (5,) and the wheel angles (2,) (theta_dot = E V, :func:`mm_description.kinematics.wheel_map`).
    """

    def __init__(self, params: RobotParams, actuators: ActuatorConfig, *, physics_dt: float = 1.0 / 2000.0) -> None:
        self.params = params
        self.physics_dt = float(physics_dt)
        self.model = Model(params, armature=actuators.armature)
        self.actuators = Actuators(params, actuators)
        self._E = kin.wheel_map(params.r, params.L)
        self._t = 0.0
        self._k = 0
        self._q = np.zeros(6)
        self._nu = np.zeros(5)
        self._theta = np.zeros(2)
        self._tau_m = np.zeros(5)

    def reset(self, q0: Array, nu0: Array | None = None) -> None:
        self._q = np.array(q0, dtype=float).reshape(6)
        self._nu = np.zeros(5) if nu0 is None else np.array(nu0, dtype=float).reshape(5)
        self._theta = np.zeros(2)
        self._tau_m = np.zeros(5)
        self._k = 0
        self._t = 0.0
        self.actuators.saturations = 0

    def _rates(self, nu: Array) -> Array:
        return np.concatenate([self._E @ nu[:2], nu[2:]])

    def _f(self, q: Array, nu: Array, tau_joint: Array) -> tuple[Array, Array, Array]:
        nu_dot = self.model.forward_dynamics(q, nu, tau_joint[:2], tau_joint[2:])
        return self.model.q_dot(q, nu), nu_dot, self._E @ nu[:2]

    def step(self, tau_wheels: Array, tau_arm: Array, dt: float) -> None:
        n = substeps(dt, self.physics_dt)
        tau_cmd = [float(v) for v in (*tau_wheels, *tau_arm)]  # [R, L, q1, q2, q3] [N m]
        h = self.physics_dt
        for _ in range(n):
            q, nu, th = self._q, self._nu, self._theta
            tau_m, tau_joint_list = self.actuators.joint_torque(tau_cmd, self._rates(nu).tolist())
            self._tau_m, tau_joint = np.array(tau_m), np.array(tau_joint_list)
            k1 = self._f(q, nu, tau_joint)
            k2 = self._f(q + 0.5 * h * k1[0], nu + 0.5 * h * k1[1], tau_joint)
            k3 = self._f(q + 0.5 * h * k2[0], nu + 0.5 * h * k2[1], tau_joint)
            k4 = self._f(q + h * k3[0], nu + h * k3[1], tau_joint)
            self._q = q + (h / 6.0) * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            self._nu = nu + (h / 6.0) * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            self._theta = th + (h / 6.0) * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            self._k += 1
        self._t = self._k * h
        if not (np.isfinite(self._q).all() and np.isfinite(self._nu).all()):
            raise PlantError(f"exact-model plant state became non-finite at t = {self._t:.6f} s")

    def state(self) -> Truth:
        return Truth(
            t=self._t,
            q=self._q.copy(),
            V=self._nu[:2].copy(),
            q_r_dot=self._nu[2:].copy(),
            wheel_angles=self._theta.copy(),
            wheel_rates=self._E @ self._nu[:2],
            tau_motor=self._tau_m.copy(),
        )

    @property
    def saturations(self) -> int:
        return self.actuators.saturations

    def close(self) -> None:
        """Nothing to release."""
