"""The exact-model plant for N robots at once: the batched forward dynamics of
:class:`mm_description.batch_dynamics.BatchModel` integrated with RK4, and the actuators over the batch.

The same physics as :class:`mm_sim.model_plant.ModelPlant` (RK4 at `physics_dt`, the actuator torque held over
each physics step, computed from the rates at its start), with the arrays' axis 0 the sample. Each sample has
its own robot and actuator settings.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mm_description.batch_dynamics import BatchModel
from mm_description.batch_kernels import compiled_rk4
from mm_description.dynamics import Model
from mm_description.params import LOAD_FRICTION_FIELDS, RobotParams
from mm_sim.actuators import N_ACTUATORS, N_SERVOS, N_WHEELS, current_lag, load_friction, rolling_torque
from mm_sim.config import ActuatorConfig, Drive
from mm_sim.plant import substeps

Array = NDArray[np.float64]


def _per_actuator(wheel: Sequence[float], servo: Sequence[float]) -> Array:
    return np.column_stack([np.repeat(np.asarray(wheel, float)[:, None], N_WHEELS, 1),
                            np.repeat(np.asarray(servo, float)[:, None], N_SERVOS, 1)])


class BatchActuators:
    """:class:`mm_sim.actuators.Actuators` over a batch: sample i has `params[i]` and `configs[i]`.

    The same equations, elementwise (the scalar class is the per-sample form the plants' hot path uses; a test
    proves the two equal). `physics_dt`: the plant's step [s] (a current drive's lag). :attr:`saturations` (N,):
    clipped (actuator, physics step) pairs per sample.
    """

    def __init__(self, params: Sequence[RobotParams], configs: Sequence[ActuatorConfig], *,
                 physics_dt: float | None = None) -> None:
        if len(params) != len(configs):
            raise ValueError(f"configs: one per sample ({len(params)}), got {len(configs)}")
        self.stall = _per_actuator([p.wheel_torque_limit for p in params], [p.servo_torque_limit for p in params])
        self.omega_0 = _per_actuator([p.wheel_speed_limit for p in params], [p.servo_speed_limit for p in params])
        viscous = np.array([c.viscous for c in configs], dtype=bool)[:, None]
        coulomb = np.array([c.coulomb for c in configs], dtype=bool)[:, None]
        self.viscous = np.where(viscous, _per_actuator([p.wheel_viscous for p in params],
                                                       [p.servo_viscous for p in params]), 0.0)
        self.coulomb = np.where(coulomb, _per_actuator([p.wheel_coulomb for p in params],
                                                       [p.servo_coulomb for p in params]), 0.0) + _per_actuator(
            [rolling_torque(p, c.rolling_resistance) for p, c in zip(params, configs)], [0.0] * len(params))
        self._inv_scale = np.array([1.0 / c.coulomb_velocity_scale for c in configs])[:, None]
        self.stribeck = np.where(coulomb, _per_actuator([0.0] * len(params), [p.servo_stribeck for p in params]), 0.0)
        self.stribeck_velocity = _per_actuator([1.0] * len(params), [p.servo_stribeck_velocity for p in params])
        self.stribeck_exponent = _per_actuator([1.0] * len(params), [p.servo_stribeck_exponent for p in params])
        self._stribeck = bool((self.stribeck > 0.0).any())
        #: The servos' load-dependent friction coefficients (6, N, 5) (:func:`mm_sim.actuators.load_friction`).
        self.load = np.stack([np.where(coulomb, _per_actuator([0.0] * len(params), [getattr(p, f) for p in params]),
                                       0.0) for f in LOAD_FRICTION_FIELDS])
        #: Whether the friction needs each joint's external torque (:meth:`joint_torque`'s `tau_e`).
        self.load_dependent = bool((self.load > 0.0).any())
        self._voltage = _per_actuator([c.wheel is Drive.VOLTAGE for c in configs],
                                      [c.servo is Drive.VOLTAGE for c in configs]) > 0.5
        self.scale = _per_actuator([c.wheel_command_scale for c in configs], [c.servo_command_scale for c in configs])
        self._saturate = np.array([bool(c.torque_saturation or c.speed_saturation) for c in configs])[:, None]
        self._speed_saturation = np.array([bool(c.speed_saturation) for c in configs])[:, None]
        self.saturations = np.zeros(len(params), dtype=np.int64)
        if physics_dt is None and any(Drive.CURRENT in (c.wheel, c.servo) for c in configs):
            raise ValueError("physics_dt: a current drive needs the plant's physics step [s]")
        self.lag = _per_actuator(  # the current loop's share of a step, 0 off a current drive (Actuators.lag)
            [current_lag(c.wheel_current_bandwidth_hz, physics_dt) if c.wheel is Drive.CURRENT else 0.0
             for c in configs],
            [current_lag(c.servo_current_bandwidth_hz, physics_dt) if c.servo is Drive.CURRENT else 0.0
             for c in configs])
        self._lagged = self.lag > 0.0
        self._current = bool(self._lagged.any())
        self.delivered = np.zeros((len(params), N_ACTUATORS))  # the current loops' torque [N m]

    def reset(self) -> None:
        """Back to the start of a run: no saturation counted, the current loops' torque at zero."""
        self.saturations[:] = 0
        self.delivered[:] = 0.0

    def motor_torque(self, tau_cmd: Array, omega: Array) -> Array:
        """Delivered torque (N, 5) [N m] for `tau_cmd` at the rates `omega` (N, 5) [rad/s]
        (:meth:`mm_sim.actuators.Actuators.motor_torque`)."""
        tau_cmd = tau_cmd * self.scale
        T_s, omega_0 = self.stall, self.omega_0
        ratio = omega / omega_0
        speed = self._speed_saturation
        hi = np.where(speed & (ratio > 0.0), T_s * (1.0 - ratio), T_s)
        lo = np.where(speed & (ratio < 0.0), -T_s * (1.0 + ratio), -T_s)
        clipped = np.minimum(np.maximum(tau_cmd, lo), hi)
        torque = np.where(self._saturate, clipped, tau_cmd)
        u = tau_cmd / T_s
        u_clipped = np.clip(u, -1.0, 1.0)
        voltage = T_s * (u_clipped - omega / omega_0)
        out = np.where(self._voltage, voltage, torque)
        counted = np.where(self._voltage, (u > 1.0) | (u < -1.0), self._saturate & (clipped != tau_cmd))
        self.saturations += counted.sum(axis=1)
        if self._current:
            lagged = self._lagged
            self.delivered = np.where(lagged, self.delivered + self.lag * (out - self.delivered), self.delivered)
            out = np.where(lagged, self.delivered, out)
        return out

    def friction(self, omega: Array, tau_m: Array | None = None, tau_e: Array | None = None) -> Array:
        """-b omega - (tau_c + tau_s e + load) tanh(omega / omega_s) (N, 5) [N m], e = exp(-|omega / omega_st|^alpha)
        and the load-dependent level of the motor torques `tau_m` and external torques `tau_e` (N, 5) [N m]
        (zero where an effect is off; :meth:`mm_sim.actuators.Actuators.friction`)."""
        level = self.coulomb
        if self._stribeck or self.load_dependent:
            e = np.exp(-(np.abs(omega / self.stribeck_velocity) ** self.stribeck_exponent))
            level = level + self.stribeck * e
            if self.load_dependent:
                if tau_m is None or tau_e is None:
                    raise ValueError("tau_e: the servos' load-dependent friction needs the motor and external torques")
                level = level + load_friction(self.load, tau_m, tau_e, e)
        return -self.viscous * omega - level * np.tanh(omega * self._inv_scale)

    def joint_torque(self, tau_cmd: Array, omega: Array, tau_e: Array | None = None) -> tuple[Array, Array]:
        """(motor torque, net joint torque = motor torque + friction) (N, 5 each) [N m] for one physics step; `tau_e`
        (N, 5): each joint's external torque [N m], needed when :attr:`load_dependent`."""
        tau_m = self.motor_torque(tau_cmd, omega)
        return tau_m, tau_m + self.friction(omega, tau_m, tau_e)


class BatchModelPlant:
    """N exact-model plants stepped together: sample i simulates `params[i]` with `actuators[i]`.

    State (axis 0 the sample): q (N, 6), nu = [v, w, q_r_dot] (N, 5), wheel angles (N, 2), the motor torques of
    the last physics step (N, 5). `physics_dt`: RK4 step [s], as :class:`mm_sim.model_plant.ModelPlant`.
    `compiled`: step with the compiled RK4 kernel when numba is importable (the same bits as the numpy step).
    """

    def __init__(self, params: Sequence[RobotParams], actuators: Sequence[ActuatorConfig], *,
                 physics_dt: float = 1.0 / 2000.0, compiled: bool = True) -> None:
        self.params = list(params)
        #: Whether each physics step is one compiled call (:meth:`BatchModel.rk4_step`; numba importable), or numpy.
        self.compiled = bool(compiled) and compiled_rk4() is not None
        self.n = len(self.params)
        self.physics_dt = float(physics_dt)
        models: dict[tuple[RobotParams, bool], Model] = {}  # samples of one robot share its (read-only) Model
        for p, a in zip(self.params, actuators):
            if (p, a.armature) not in models:
                models[(p, a.armature)] = Model(p, armature=a.armature)
        self.model = BatchModel([models[(p, a.armature)] for p, a in zip(self.params, actuators)])
        self.actuators = BatchActuators(self.params, actuators, physics_dt=self.physics_dt)
        self.reset(np.zeros((self.n, 6)))

    def reset(self, q0: Array, nu0: Array | None = None) -> None:
        """Every sample at q0 (N, 6) and nu0 (N, 5; None: at rest), the wheel angles at 0."""
        self.q = np.array(q0, dtype=float).reshape(self.n, 6)
        self.nu = np.zeros((self.n, 5)) if nu0 is None else np.array(nu0, dtype=float).reshape(self.n, 5)
        self.theta = np.zeros((self.n, 2))
        self.tau_m = np.zeros((self.n, 5))
        self.k = 0
        self.t = 0.0
        self.actuators.reset()

    def wheel_rates(self, nu: Array) -> Array:
        """theta_dot = E V (N, 2) [rad/s]: (v +- L w) / r."""
        v, w = nu[:, 0], nu[:, 1]
        inv_r, L_r = self.model.inv_r, self.model.L_r
        return np.column_stack((inv_r * v + L_r * w, inv_r * v - L_r * w))

    def q_dot(self, q: Array, nu: Array) -> Array:
        """q_dot = [S(phi) V, q_r_dot] (N, 6) (:meth:`Model.q_dot`)."""
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        v, w = nu[:, 0], nu[:, 1]
        d = self.model.d
        return np.column_stack((c * v - d * s * w, s * v + d * c * w, w, nu[:, 2:]))

    def _f(self, q: Array, nu: Array, tau_joint: Array) -> tuple[Array, Array, Array]:
        return self.q_dot(q, nu), self.model.forward_dynamics(q[:, 3:], nu, tau_joint), self.wheel_rates(nu)

    def _joint_torque(self, tau_cmd: Array, q: Array, nu: Array) -> Array:
        """The net joint torques (N, 5) [N m] held over the physics step from `q` (N, 6) and `nu` (N, 5), the actuators'
        rates (and external torques, :func:`mm_sim.actuators.external_torques`) taken at its start; the motor torques
        go to :attr:`tau_m`."""
        tau_e = None
        if self.actuators.load_dependent:  # minus the arm rows of h_bar; 0 at the wheels
            tau_e = np.zeros((self.n, N_ACTUATORS))
            tau_e[:, N_WHEELS:] = -self.model.bias(q[:, 3:], nu)[:, 2:]
        self.tau_m, tau_joint = self.actuators.joint_torque(
            tau_cmd, np.concatenate((self.wheel_rates(nu), nu[:, 2:]), axis=1), tau_e)
        return tau_joint

    def step(self, tau_wheels: Array, tau_arm: Array, dt: float) -> None:
        """Hold the commands `tau_wheels` (N, 2), `tau_arm` (N, 3) [N m] for `dt` [s] (whole physics steps)."""
        n = substeps(dt, self.physics_dt)
        tau_cmd = np.concatenate((np.asarray(tau_wheels, float).reshape(self.n, 2),
                                  np.asarray(tau_arm, float).reshape(self.n, 3)), axis=1)
        h = self.physics_dt
        if self.compiled:  # the same steps, each one compiled call (BatchModel.rk4_step), state batch axis last
            q_T, nu_T, th_T = (np.ascontiguousarray(x.T) for x in (self.q, self.nu, self.theta))
            for _ in range(n):
                tau_joint = self._joint_torque(tau_cmd, q_T.T, nu_T.T)
                q_T, nu_T, th_T = self.model.rk4_step(q_T, nu_T, th_T, np.ascontiguousarray(tau_joint.T), h)
                self.k += 1
            self.q, self.nu, self.theta = (np.ascontiguousarray(x.T) for x in (q_T, nu_T, th_T))
            self.t = self.k * h
            return
        for _ in range(n):
            q, nu, th = self.q, self.nu, self.theta
            tau_joint = self._joint_torque(tau_cmd, q, nu)
            k1 = self._f(q, nu, tau_joint)
            k2 = self._f(q + 0.5 * h * k1[0], nu + 0.5 * h * k1[1], tau_joint)
            k3 = self._f(q + 0.5 * h * k2[0], nu + 0.5 * h * k2[1], tau_joint)
            k4 = self._f(q + h * k3[0], nu + h * k3[1], tau_joint)
            self.q = q + (h / 6.0) * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            self.nu = nu + (h / 6.0) * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            self.theta = th + (h / 6.0) * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            self.k += 1
        self.t = self.k * h

    def finite(self) -> Array:
        """Which samples' state is finite (N,) bool (ModelPlant raises PlantError for a sample that is not)."""
        return np.isfinite(self.q).all(axis=1) & np.isfinite(self.nu).all(axis=1)

    @property
    def saturations(self) -> Array:
        """Clipped (actuator, physics step) pairs per sample (N,)."""
        return self.actuators.saturations


__all__ = ["N_ACTUATORS", "BatchActuators", "BatchModelPlant"]
