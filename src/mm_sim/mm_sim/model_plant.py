"""The exact-model plant: mm_description's constrained dynamics (eq. 1-9) integrated with RK4.

No contacts: the rolling constraint of eq. 2-3 holds exactly, and the dynamics are those the
controllers' model assumes, plus the actuator model of :mod:`mm_sim.actuators` (zero-order hold at
the physics step). For verification runs. The choice of integrator and step, and its error against a
fine step, are in docs/performance.md (the exact-model plant). Its batched twin, for studies:
:class:`mm_sim.batched_plant.BatchModelPlant` (src/mm_sim/test/test_batched_plant.py holds them equal).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dposv as _posv

from mm_description.dynamics import Model, ModelTerms
from mm_description.params import RobotParams
from mm_sim.actuators import Actuators, external_torques
from mm_sim.config import ActuatorConfig
from mm_sim.plant import OWN_PHYSICS_RATE_HZ, Array, PlantError, PlantKind, Truth, substeps

#: Integration schemes of :class:`ModelPlant`, by name: the number of model evaluations per physics step.
INTEGRATORS = {"rk4": 4, "rk2": 2}
#: The physics rate [Hz] this plant needs: one RK4 step per 500 Hz control tick. Its stability bound is set by the
#: fastest mode, the smoothed Coulomb friction held over the step (|lambda| h < 2, :func:`fastest_mode`); its error
#: against a 20 kHz step is in docs/performance.md. A faster control rate takes one step per tick.
PHYSICS_RATE_HZ = OWN_PHYSICS_RATE_HZ[PlantKind.MODEL]


class ModelPlant:
    """Integration of the reduced dynamics M_bar(q) nu_dot + C_bar(q, nu) nu + G_bar(q) = tau_bar on
    nu = [v, w, q_r_dot].

    M_bar = Q^T M_8 Q, C_bar = Q^T C_8 Q, G_bar = Q^T G_8 from Pinocchio's 8-DOF model (planar base, two
    wheels, three arm joints), nu_8 = Q nu with the constant Q of :class:`mm_description.dynamics.Model`
    (:meth:`Model.terms_nu`): the same equations as :meth:`Model.forward_dynamics` (eq. 9 through S_f).
    tau_bar = Q^T tau_8 = [(tau_R + tau_L) / r, L (tau_R - tau_L) / r, tau_1, tau_2, tau_3].

    `physics_dt`: integration step and actuator hold [s] (default 1/2000); `integrator`: ``rk4``
    (classical Runge-Kutta) or ``rk2`` (explicit midpoint). The integrated state is q (6,), nu (5,) and
    the wheel angles (2,) (theta_dot = E V, :func:`mm_description.kinematics.wheel_map`).
    """

    def __init__(self, params: RobotParams, actuators: ActuatorConfig, *, physics_dt: float = 1.0 / 2000.0,
                 integrator: str = "rk4") -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator = {integrator!r}: allowed {sorted(INTEGRATORS)}")
        if not (math.isfinite(physics_dt) and physics_dt > 0.0):
            raise ValueError(f"physics_dt = {physics_dt} s: must be a positive number of seconds")
        self.params = params
        self.physics_dt = float(physics_dt)
        self.integrator = integrator
        self.model = Model(params, armature=actuators.armature)
        self.actuators = Actuators(params, actuators, physics_dt=self.physics_dt)
        self._d, self._r, self._L = float(params.d), float(params.r), float(params.L)
        self._t = 0.0
        self._k = 0
        self._x = np.zeros(13)  # [q (6), nu (5), theta (2)]
        self._tau_m = np.zeros(5)

    def reset(self, q0: Array, nu0: Array | None = None) -> None:
        self._x = np.zeros(13)
        self._x[:6] = np.array(q0, dtype=float).reshape(6)
        if nu0 is not None:
            self._x[6:11] = np.array(nu0, dtype=float).reshape(5)
        self._tau_m = np.zeros(5)
        self._k = 0
        self._t = 0.0
        self.actuators.reset()

    def _f(self, x: Array, tau_bar: Array, terms: ModelTerms | None = None) -> Array:
        """x_dot = [q_dot = S_f(q) nu, nu_dot, theta_dot = E V] at state `x` with generalized force `tau_bar`.

        M_bar, C_bar, G_bar from :meth:`Model.terms_nu` (Pinocchio's CRBA, Coriolis matrix and gravity reduced
        by the constant Q); M_bar nu_dot = rhs through LAPACK's Cholesky solver (dposv: M_bar is symmetric
        positive definite, and numpy's general solver costs three times as much on 5x5); the kinematics on
        plain floats. `terms`: the model's terms at `x` when already computed."""
        nu = x[6:11]
        t = self.model.terms_nu(x[:6], nu) if terms is None else terms
        MC = t.M_C_bar
        _, nu_dot, info = _posv(MC[:, :5], tau_bar - MC[:, 5:].dot(nu) - t.G_bar)
        if info != 0:
            raise PlantError(f"exact-model plant: M_bar not positive definite at q = {x[:6].tolist()} (LAPACK {info})")
        v, w, qd1, qd2, qd3 = nu.tolist()
        c, s = math.cos(t.phi), math.sin(t.phi)
        d, rr, L = self._d, self._r, self._L
        a1, a2, a3, a4, a5 = nu_dot.tolist()
        return np.array([c * v - d * s * w, s * v + d * c * w, w, qd1, qd2, qd3,  # eq. 14: q_v_dot = S(q_v) V
                         a1, a2, a3, a4, a5, (v + L * w) / rr, (v - L * w) / rr])

    def friction_force(self, x: Array, tau_m: Array | None = None) -> Array:
        """tau_bar of the joint friction alone at state `x` (:meth:`mm_sim.actuators.Actuators.friction`) [SI];
        `tau_m`: the motor torques (5,) [N m], which a load-dependent friction needs."""
        p = self.params
        v, w, qd1, qd2, qd3 = x[6:11].tolist()
        tau_e = None
        if self.actuators.load_dependent:
            tau_e = external_torques(self.model.terms_nu(x[:6], x[6:11]), x[6:11])
        fR, fL, f1, f2, f3 = self.actuators.friction([(v + p.L * w) / p.r, (v - p.L * w) / p.r, qd1, qd2, qd3],
                                                     tau_m, tau_e)
        return np.array([(fR + fL) / p.r, p.L * (fR - fL) / p.r, f1, f2, f3])

    def step(self, tau_wheels: Array, tau_arm: Array, dt: float) -> None:
        n = substeps(dt, self.physics_dt)
        tau_cmd = [float(v) for v in (*tau_wheels, *tau_arm)]  # [R, L, q1, q2, q3] [N m]
        h, p, f, rk4 = self.physics_dt, self.params, self._f, self.integrator == "rk4"
        x, load = self._x, self.actuators.load_dependent
        for _ in range(n):
            v, w, qd1, qd2, qd3 = x[6:11].tolist()
            rates = [(v + p.L * w) / p.r, (v - p.L * w) / p.r, qd1, qd2, qd3]
            terms = tau_e = None
            if load:  # the model's terms at x: the external torques, then the first RK4 stage
                terms = self.model.terms_nu(x[:6], x[6:11])
                tau_e = external_torques(terms, x[6:11])
            tau_m, (tR, tL, t1, t2, t3) = self.actuators.joint_torque(tau_cmd, rates, tau_e)  # held over the step
            tau_bar = np.array([(tR + tL) / p.r, p.L * (tR - tL) / p.r, t1, t2, t3])
            k1 = f(x, tau_bar, terms)
            if rk4:
                k2 = f(x + (0.5 * h) * k1, tau_bar)
                k3 = f(x + (0.5 * h) * k2, tau_bar)
                k4 = f(x + h * k3, tau_bar)
                x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            else:
                x = x + h * f(x + (0.5 * h) * k1, tau_bar)
            self._k += 1
        self._x = x
        self._tau_m = np.array(tau_m)
        self._t = self._k * h
        if not np.isfinite(x).all():
            raise PlantError(f"exact-model plant state became non-finite at t = {self._t:.6f} s")

    def state(self) -> Truth:
        x, p = self._x, self.params
        return Truth(
            t=self._t,
            q=x[:6].copy(),
            V=x[6:8].copy(),
            q_r_dot=x[8:11].copy(),
            wheel_angles=x[11:13].copy(),
            wheel_rates=np.array([(x[6] + p.L * x[7]) / p.r, (x[6] - p.L * x[7]) / p.r]),
            tau_motor=self._tau_m.copy(),
        )

    @property
    def saturations(self) -> int:
        return self.actuators.saturations

    def close(self) -> None:
        """Nothing to release."""


def fastest_mode(plant: ModelPlant, q: Array, tau_hold: Array | None = None) -> float:
    """|lambda|_max [1/s] of the dynamics linearized at rest at `q` (6,), friction included: the eigenvalues of
    d(q_dot, nu_dot)/d(q, nu) (central differences) with the joint friction as a function of the rates
    (d tau_f / d omega = b + tau_c / omega_s at rest, the smoothed Coulomb term's stiffness) and the constant
    generalized force `tau_hold` (5,; default: the gravity that holds q; its arm rows are the servos' motor torques
    for a load-dependent friction). The stiffest mode bounds the step of an integrator that holds the friction over
    it: |lambda| h < 2."""
    x0 = np.concatenate([np.asarray(q, dtype=float), np.zeros(7)])
    if tau_hold is None:
        tau_hold = plant.model.terms_nu(x0[:6], np.zeros(5)).G_bar

    def F(x: Array) -> Array:
        tau_m = np.concatenate(([0.0, 0.0], tau_hold[2:]))
        return plant._f(x, tau_hold + plant.friction_force(x, tau_m))[:11]  # noqa: SLF001 - the plant's own right-hand side

    A, eps = np.zeros((11, 11)), 1e-7
    for j in range(11):
        dx = np.zeros(13)
        dx[j] = eps
        A[:, j] = (F(x0 + dx) - F(x0 - dx)) / (2.0 * eps)
    return float(np.abs(np.linalg.eigvals(A)).max())
