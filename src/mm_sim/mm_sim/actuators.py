"""Motor models shared by both plants: torque-speed saturation and joint friction.

Actuator order everywhere in mm_sim: [wheel_right, wheel_left, arm_joint_1, arm_joint_2, arm_joint_3].
Rates omega are joint rates at the gearbox output [rad/s] (wheel spin relative to the chassis, arm
joint rates); torques are at the gearbox output [N m].

Both plants hold the actuator torque constant over one physics step (zero-order hold at the
physics rate), computed from the rates at the start of the step, so the PyBullet and the
exact-model plant see the same discrete actuator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from mm_description.params import GRAVITY, LOAD_FRICTION_FIELDS, RobotParams
from mm_sim.config import ActuatorConfig, Drive

if TYPE_CHECKING:
    from mm_description.dynamics import ModelTerms

N_WHEELS, N_SERVOS = 2, 3
N_ACTUATORS = N_WHEELS + N_SERVOS


def current_lag(bandwidth_hz: float, physics_dt: float) -> float:
    """The share of the step from the delivered to the demanded torque a current loop of bandwidth f_c [Hz]
    covers in one physics step h [s]: 1 - exp(-2 pi f_c h) (a first-order lag, exact for a demand held over
    the step)."""
    return 1.0 - math.exp(-2.0 * math.pi * float(bandwidth_hz) * float(physics_dt))


def rolling_torque(params: RobotParams, c_rr: float) -> float:
    """The rolling resistance c_rr m g of the whole robot (m_v, the arm, the payload) as a torque at each of the two
    driven wheels [N m]: c_rr m g r / 2."""
    return float(c_rr) * params.total_mass * GRAVITY * params.r / 2.0


def load_friction(k: np.ndarray, tau_m: np.ndarray, tau_e: np.ndarray, stribeck: np.ndarray) -> np.ndarray:
    """The load-dependent part of the Coulomb level [N m], elementwise (Rhoban BAM's models m3-m6):
    |k_e tau_e - k_m tau_m| + e |k_es tau_e - k_ms tau_m|, plus e q_e tau_e^2 where tau_e opposes a larger tau_m
    and e q_m tau_m^2 where it opposes a smaller one.

    `k`: the coefficients (k_m, k_e, k_ms, k_es, q_m, q_e) stacked on axis 0 (the order of
    :data:`mm_description.params.LOAD_FRICTION_FIELDS`); `tau_m` the motor torque and `tau_e` the joint's external
    (bias) torque [N m]; `stribeck` the Stribeck factor e = exp(-|omega / omega_st|^alpha) [-].
    """
    k_m, k_e, k_ms, k_es, q_m, q_e = k
    level = np.abs(k_e * tau_e - k_m * tau_m) + stribeck * np.abs(k_es * tau_e - k_ms * tau_m)
    e_abs, m_abs = np.abs(tau_e), np.abs(tau_m)
    quad = np.where(e_abs < m_abs, q_e * tau_e**2, np.where(e_abs > m_abs, q_m * tau_m**2, 0.0))
    return level + stribeck * quad * (np.sign(tau_e) != np.sign(tau_m))


def external_torques(terms: ModelTerms, nu: Sequence[float]) -> list[float]:
    """Each actuator's external torque tau_e [N m] at the state of `terms` and `nu` = [v, w, q_r_dot]: minus the arm
    rows of the reduced model's bias C_bar nu + G_bar (the torque the rest of the robot and gravity put on the joint,
    BAM's bias torque); 0 at the wheels, which have no load-dependent friction."""
    C_arm, G_arm = terms.M_C_bar[2:, 5:], terms.G_bar[2:]  # rows q1..q3 of [M_bar, C_bar] (5x10) and G_bar (5,)
    return [0.0] * N_WHEELS + (-(C_arm.dot(np.asarray(nu, dtype=float)) + G_arm)).tolist()


class Actuators:
    """Five DC actuators (two wheel motors, three MX-64T servos) with the effects of `config`.

    `params`: the limits and friction coefficients (``wheel_*``, ``servo_*`` fields). `physics_dt`: the
    plants' step [s], needed by a current drive's lag. :attr:`saturations`: how many (actuator, physics step)
    pairs had their command clipped. :class:`mm_sim.batched_plant.BatchActuators` is the same model over a
    batch (src/mm_sim/test/test_batched_plant.py holds the two equal).

    The plants call :meth:`joint_torque` once per physics step on five numbers, so the model works on
    plain floats (sequences in, lists out): numpy's per-call overhead on 5-vectors cost more than the
    arithmetic. The one exception is tanh, taken from numpy (``np.tanh``) so that the numbers are those
    of the vectorized model this replaced, to the last bit (``math.tanh`` differs by up to 3 ulp).
    """

    def __init__(self, params: RobotParams, config: ActuatorConfig, *, physics_dt: float | None = None) -> None:
        self.config = config
        def per_actuator(wheel: float, servo: float, enabled: bool = True) -> tuple[float, ...]:
            return (wheel,) * N_WHEELS + (servo,) * N_SERVOS if enabled else (0.0,) * N_ACTUATORS

        self.stall = per_actuator(params.wheel_torque_limit, params.servo_torque_limit)  # T_s [N m]
        self.omega_0 = per_actuator(params.wheel_speed_limit, params.servo_speed_limit)  # no-load speed [rad/s]
        self.viscous = per_actuator(params.wheel_viscous, params.servo_viscous, config.viscous)  # b [N m s/rad]
        rolling = rolling_torque(params, config.rolling_resistance)  # at each wheel [N m]
        self.coulomb = tuple(c + r for c, r in zip(  # tau_c [N m]: Coulomb friction, and rolling resistance
            per_actuator(params.wheel_coulomb, params.servo_coulomb, config.coulomb), per_actuator(rolling, 0.0)))
        #: Per actuator: driven by voltage (PWM) rather than torque (Drive, per group).
        self.voltage = tuple(bool(v) for v in per_actuator(float(config.wheel is Drive.VOLTAGE),
                                                            float(config.servo is Drive.VOLTAGE)))
        self._voltage = all(self.voltage)
        self._mixed = any(self.voltage) and not self._voltage
        #: Per actuator: the current loop's share of a step (:func:`current_lag`), 0 off a current drive.
        self.lag = (0.0,) * N_ACTUATORS
        if Drive.CURRENT in (config.wheel, config.servo):
            if physics_dt is None:
                raise ValueError("physics_dt: a current drive needs the plant's physics step [s]")
            self.lag = per_actuator(
                current_lag(config.wheel_current_bandwidth_hz, physics_dt) if config.wheel is Drive.CURRENT else 0.0,
                current_lag(config.servo_current_bandwidth_hz, physics_dt) if config.servo is Drive.CURRENT else 0.0)
        self._lagged = [i for i, a in enumerate(self.lag) if a > 0.0]
        self.delivered = [0.0] * N_ACTUATORS  # the current loops' torque after the last physics step [N m]
        #: The torque each driver is asked for per newton metre of command (the group's command scale).
        self.scale = per_actuator(config.wheel_command_scale, config.servo_command_scale)
        self._scaled = any(s != 1.0 for s in self.scale)
        self._saturate = bool(config.torque_saturation or config.speed_saturation)
        self._speed_saturation = bool(config.speed_saturation)
        self._viscous = bool(config.viscous)
        self._coulomb = bool(config.coulomb) or rolling > 0.0
        self._inv_scale = 1.0 / config.coulomb_velocity_scale
        #: Per actuator: the Stribeck friction tau_s [N m] (servos only), its velocity [rad/s] and exponent.
        self.stribeck = per_actuator(0.0, params.servo_stribeck, config.coulomb)
        self.stribeck_velocity = per_actuator(1.0, params.servo_stribeck_velocity)
        self.stribeck_exponent = per_actuator(1.0, params.servo_stribeck_exponent)
        self._stribeck = any(s > 0.0 for s in self.stribeck)
        #: The servos' load-dependent friction coefficients (6, 5) (:func:`load_friction`; 0 at the wheels).
        self.load = np.array([per_actuator(0.0, getattr(params, f), config.coulomb) for f in LOAD_FRICTION_FIELDS])
        #: Whether the friction needs each joint's external torque (:meth:`joint_torque`'s `tau_e`).
        self.load_dependent = bool((self.load > 0.0).any())
        self._coulomb = self._coulomb or self._stribeck or self.load_dependent
        self.saturations = 0

    def motor_torque(self, tau_cmd: Sequence[float], omega: Sequence[float]) -> list[float]:
        """Torque the motors deliver [N m] for the commanded `tau_cmd` at rates `omega` [rad/s] (5 each).

        Torque drive: torque saturation clips to +-stall; speed saturation clips to the DC-motor envelope
        [-T_s (1 + omega/omega_0), T_s (1 - omega/omega_0)] intersected with +-T_s. Voltage drive
        (:class:`~mm_sim.config.Drive`): T_s (u - omega/omega_0) with the duty u = tau_cmd / T_s clipped to
        [-1, 1]. Current drive: the torque drive's torque through the loop's lag, tau <- tau + a (demand - tau)
        once per physics step (:attr:`lag`, :attr:`delivered`). Each group's command is first multiplied by
        its command scale (:attr:`scale`). Clipped actuators are counted in :attr:`saturations`.
        """
        if self._scaled:
            tau_cmd = [c * s for c, s in zip(tau_cmd, self.scale)]
        if self._voltage:
            return self._voltage_torque(tau_cmd, omega)
        if self._mixed:  # one group on each drive: wheels [0, 2), servos [2, 5)
            wheels, servos = ((self._voltage_torque, self._torque) if self.voltage[0]
                              else (self._torque, self._voltage_torque))
            tau = (wheels(tau_cmd[:N_WHEELS], omega[:N_WHEELS], self.stall[:N_WHEELS], self.omega_0[:N_WHEELS])
                   + servos(tau_cmd[N_WHEELS:], omega[N_WHEELS:], self.stall[N_WHEELS:], self.omega_0[N_WHEELS:]))
        else:
            tau = self._torque(tau_cmd, omega)
        for i in self._lagged:
            tau[i] = self.delivered[i] = self.delivered[i] + self.lag[i] * (tau[i] - self.delivered[i])
        return tau

    def reset(self) -> None:
        """Back to the start of a run: no saturation counted, the current loops' torque at zero."""
        self.saturations = 0
        self.delivered = [0.0] * N_ACTUATORS

    def _torque(self, tau_cmd: Sequence[float], omega: Sequence[float], stall: Sequence[float] | None = None,
                omega_0s: Sequence[float] | None = None) -> list[float]:
        if not self._saturate:
            return [float(c) for c in tau_cmd]
        speed_saturation = self._speed_saturation
        tau: list[float] = []
        for cmd, w, T_s, omega_0 in zip(tau_cmd, omega, stall or self.stall, omega_0s or self.omega_0):
            hi, lo = T_s, -T_s
            if speed_saturation:  # back-EMF: less torque in the direction of motion, T_s (1 -+ omega/omega_0)
                ratio = w / omega_0
                if ratio > 0.0:
                    hi = T_s * (1.0 - ratio)
                elif ratio < 0.0:
                    lo = -T_s * (1.0 + ratio)
            clipped = lo if cmd < lo else cmd  # max(cmd, lo), then min(., hi)
            if clipped > hi:
                clipped = hi
            if clipped != cmd:
                self.saturations += 1
            tau.append(float(clipped))
        return tau

    def _voltage_torque(self, tau_cmd: Sequence[float], omega: Sequence[float], stall: Sequence[float] | None = None,
                        omega_0s: Sequence[float] | None = None) -> list[float]:
        tau: list[float] = []
        for cmd, w, T_s, omega_0 in zip(tau_cmd, omega, stall or self.stall, omega_0s or self.omega_0):
            u = cmd / T_s
            if u > 1.0 or u < -1.0:
                self.saturations += 1
                u = 1.0 if u > 0.0 else -1.0
            tau.append(float(T_s * (u - w / omega_0)))
        return tau

    def friction(self, omega: Sequence[float], tau_m: Sequence[float] | None = None,
                 tau_e: Sequence[float] | None = None) -> list[float]:
        """Friction torque on each joint [N m] (opposes motion): -b omega - tau_c tanh(omega / omega_s), the
        Coulomb level tau_c raised near rest by the Stribeck term tau_s exp(-|omega / omega_st|^alpha) and, with
        the motor torques `tau_m` and the external torques `tau_e` [N m], by :func:`load_friction`."""
        if self._stribeck or self.load_dependent:
            e = np.exp(-(np.abs(np.asarray(omega, dtype=float) / self.stribeck_velocity) ** self.stribeck_exponent))
            level = np.asarray(self.coulomb) + np.asarray(self.stribeck) * e
            if self.load_dependent:
                if tau_m is None or tau_e is None:
                    raise ValueError("tau_e: the servos' load-dependent friction needs the motor and external torques")
                level = level + load_friction(self.load, np.asarray(tau_m, dtype=float),
                                              np.asarray(tau_e, dtype=float), e)
            th = np.tanh([w * self._inv_scale for w in omega]).tolist()
            return [-b * w - tau_c * t for b, w, tau_c, t in zip(self.viscous, omega, level.tolist(), th)]
        if self._coulomb:
            th = np.tanh([w * self._inv_scale for w in omega]).tolist()
            return [-b * w - tau_c * t for b, w, tau_c, t in zip(self.viscous, omega, self.coulomb, th)]
        if self._viscous:
            return [-b * w for b, w in zip(self.viscous, omega)]
        return [0.0] * N_ACTUATORS

    def joint_torque(self, tau_cmd: Sequence[float], omega: Sequence[float],
                     tau_e: Sequence[float] | None = None) -> tuple[list[float], list[float]]:
        """(motor torque, net joint torque = motor torque + friction) [N m] for one physics step; `tau_e`: each
        joint's external torque [N m], needed when :attr:`load_dependent`."""
        tau_m = self.motor_torque(tau_cmd, omega)
        if not (self._viscous or self._coulomb):
            return tau_m, tau_m
        return tau_m, [t + f for t, f in zip(tau_m, self.friction(omega, tau_m, tau_e))]
