"""The laws' test rig: continuous-time closed loops on the exact model (fixture `simulate`).

The plant is mm_description's constrained forward dynamics, Model.forward_dynamics, integrated with
classical RK4 on the state (q, nu), nu = [v, w, q_r_dot]. The control law is evaluated at every RK
stage (continuous-time control, as the paper's analysis of eq. 44 assumes), or once per step and held
(`hold=True`). The run of the graph and of the studies is the sampled loop of
:class:`mm_bringup.orchestration.inprocess.InProcessLoop`; this rig exists because the paper's identities hold for
continuous-time control only, which a sampled loop approximates to O(dt).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from mm_description.dynamics import Model
from numpy.typing import NDArray

from mm_control.reference import Reference, wrap_angle
from mm_control.trajectory import Trajectory

Array = NDArray[np.float64]

#: A control law: (t [s], q (6,), nu (5,), reference at t) -> (tau_v (2,), tau_r (3,)) [N m].
ControlLaw = Callable[[float, Array, Array, Reference], tuple[Array, Array]]


@dataclass(frozen=True)
class Run:
    """A closed-loop run sampled at the integration steps: `t` (n,), `q` (n, 6), `nu` (n, 5), the torques
    `tau_v` (n, 2), `tau_r` (n, 3) applied at the start of each step, and the references `q_ref` (n, 6)."""

    t: Array
    q: Array
    nu: Array
    tau_v: Array
    tau_r: Array
    q_ref: Array

    def errors(self) -> Array:
        """q_ref - q (n, 6), phi wrapped to (-pi, pi]."""
        e = self.q_ref - self.q
        e[:, 2] = [wrap_angle(a) for a in e[:, 2]]
        return e

    def rmse(self, *, t_from: float = 0.0) -> Array:
        """Root-mean-square of q_ref - q per coordinate (6,) over t >= `t_from` [m, rad]."""
        mask = self.t >= t_from
        return np.sqrt(np.mean(self.errors()[mask] ** 2, axis=0))


def _simulate(model: Model, trajectory: Trajectory, control: ControlLaw, *, dt: float, duration: float | None = None,
             q0: Array | None = None, nu0: Array | None = None, hold: bool = False,
             tau_extra: Callable[[Array, Array], Array] | None = None) -> Run:
    """Integrate the plant `model` under `control` from `q0`, `nu0` (default: the trajectory's initial state).

    `dt`: RK4 step [s]; `duration` [s] (default the trajectory's); `hold`: evaluate the law once per step
    (sampled loop) instead of at every stage; `tau_extra(q, q_dot)`: a further generalized force on q (6,).
    """
    T = trajectory.duration if duration is None else duration
    n = int(math.floor(T / dt + 1e-9))
    if q0 is None or nu0 is None:
        q_init, nu_init = trajectory.initial_state()
        q0 = q_init if q0 is None else q0
        nu0 = nu_init if nu0 is None else nu0
    q = np.asarray(q0, dtype=float).copy()
    nu = np.asarray(nu0, dtype=float).copy()
    ts, qs, nus, tvs, trs, refs = [], [], [], [], [], []

    def accel(t: float, q_: Array, nu_: Array, held: tuple[Array, Array] | None) -> tuple[Array, Array]:
        tau_v, tau_r = held if held is not None else control(t, q_, nu_, trajectory.reference(t))
        extra = tau_extra(q_, model.q_dot(q_, nu_)) if tau_extra is not None else None
        return model.q_dot(q_, nu_), model.forward_dynamics(q_, nu_, tau_v, tau_r, tau_extra=extra)

    for k in range(n + 1):
        t = k * dt
        ref = trajectory.reference(t)
        tau = control(t, q, nu, ref)
        ts.append(t)
        qs.append(q.copy())
        nus.append(nu.copy())
        tvs.append(np.asarray(tau[0], dtype=float))
        trs.append(np.asarray(tau[1], dtype=float))
        refs.append(np.concatenate([ref.platform.q_v_r, ref.arm.q_r_des]))
        if k == n:
            break
        held = tau if hold else None
        k1q, k1n = accel(t, q, nu, held if hold else tau)
        k2q, k2n = accel(t + dt / 2, q + dt / 2 * k1q, nu + dt / 2 * k1n, held)
        k3q, k3n = accel(t + dt / 2, q + dt / 2 * k2q, nu + dt / 2 * k2n, held)
        k4q, k4n = accel(t + dt, q + dt * k3q, nu + dt * k3n, held)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        nu = nu + dt / 6 * (k1n + 2 * k2n + 2 * k3n + k4n)
    return Run(t=np.array(ts), q=np.array(qs), nu=np.array(nus), tau_v=np.array(tvs), tau_r=np.array(trs),
               q_ref=np.array(refs))


@pytest.fixture(name="simulate")
def simulate_fixture() -> Callable[..., Run]:
    """:func:`_simulate`: integrate the plant under a control law (see its docstring)."""
    return _simulate
