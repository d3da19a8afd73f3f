"""The reduced model of N robots at once: M_bar, C_bar, G_bar (eq. 9-11, 28-31) as arrays over a batch.

:class:`BatchModel` evaluates the closed form of :mod:`mm_description.closed_form` (generated once by
:mod:`mm_description.closed_form_gen` from the URDF's kinematic tree) on the parameters of each sample, read
from that sample's own Pinocchio model (:func:`parameters`: the numbers Pinocchio uses, as the URDF prints
them), so a batch may mix robots (mass scale, payload, armature, d, ...). The arrays' axis 0 is the sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from mm_description.batch_kernels import cholesky_solve, mass_and_rhs, mat_vec, reduced_terms, rk4_step
from mm_description.dynamics import M_R, N_NU, V_DIM, Model
from mm_description.params import PAPER
from mm_description.topics import ARM_JOINTS, WHEEL_JOINTS

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Joint:
    """One joint of Pinocchio's tree: `kind` (planar, revolute), `parent` (index in the tree, -1 the world), its
    velocity `columns`, revolute `axis` in its frame, `arm_index` (0..2 for q1..q3, None for the root and the
    wheels, which are evaluated at their neutral pose)."""

    kind: str
    parent: int
    iv: int
    columns: tuple[int, ...]
    axis: tuple[float, float, float]
    arm_index: int | None


@dataclass(frozen=True)
class Layout:
    """The kinematic tree and the parameter names of the closed form (see :func:`layout`)."""

    tree: tuple[Joint, ...]
    support: tuple[tuple[int, ...], ...]
    nv: int
    iv_base: int
    iv_wheels: tuple[int, int]
    iv_arm: tuple[int, int, int]
    gravity: float
    names: tuple[str, ...]
    free: frozenset[str]

    def signature(self) -> tuple[tuple[object, ...], ...]:
        return tuple((j.kind, j.parent, j.iv, j.axis, j.arm_index) for j in self.tree)


def _body_names(b: int) -> list[str]:
    return ([f"b{b}.m"] + [f"b{b}.c{k}" for k in range(3)]
            + [f"b{b}.I{i}{k}" for i in range(3) for k in range(i, 3)] + [f"b{b}.p{k}" for k in range(3)])


def _tree(model: Model) -> tuple[Joint, ...]:
    m = model.pin_model
    arm = {m.getJointId(n): k for k, n in enumerate(ARM_JOINTS)}
    out = []
    for j in range(1, m.njoints):
        jm = m.joints[j]
        if not np.array_equal(m.jointPlacements[j].rotation, np.eye(3)):
            raise ValueError(f"joint {m.names[j]}: the closed form assumes joint placements without rotation")
        if jm.shortname() == "JointModelPlanar":
            kind, axis = "planar", (0.0, 0.0, 1.0)
        else:
            jd = jm.createData()
            jm.calc(jd, np.array([1.0, 0.0]) if jm.nq == 2 else np.zeros(1))
            S = np.asarray(jd.S).reshape(6)
            if np.abs(S[:3]).max() > 0.0 or sorted(np.abs(S[3:]).tolist()) != [0.0, 0.0, 1.0]:
                raise ValueError(f"joint {m.names[j]}: the closed form supports planar and axis-aligned revolute "
                                 "joints")
            kind, axis = "revolute", tuple(float(a) for a in S[3:])
        out.append(Joint(kind=kind, parent=int(m.parents[j]) - 1, iv=int(jm.idx_v),
                         columns=tuple(range(jm.idx_v, jm.idx_v + jm.nv)), axis=axis, arm_index=arm.get(j)))
    return tuple(out)


def parameters(model: Model) -> Array:
    """The closed form's parameter vector of `model` (len(:attr:`Layout.names`)), from its Pinocchio model:
    per body mass [kg], centre of mass in the joint frame [m], rotational inertia about it [kg m^2], joint
    placement [m]; the armature of each velocity [kg m^2]; d, r, L [m]."""
    m = model.pin_model
    values: list[float] = []
    for j in range(1, m.njoints):
        Y = m.inertias[j]
        I_c = np.asarray(Y.inertia)
        values += [float(Y.mass), *map(float, Y.lever), *(float(I_c[i, k]) for i in range(3) for k in range(i, 3)),
                   *map(float, m.jointPlacements[j].translation)]
    values += [float(a) for a in m.armature]
    p = model.params
    values += [p.d, p.r, p.L]
    return np.array(values)


@lru_cache(maxsize=1)
def layout() -> Layout:
    """The tree of the paper's robot (with a payload and d != 0, so that their parameters are free) and which
    parameters the closed form keeps: those not zero in that robot."""
    model = Model(PAPER.with_overrides(payload_mass=0.1, d=0.05))
    m = model.pin_model
    tree = _tree(model)
    support = []
    for b in range(len(tree)):
        path, k = [], b
        while k >= 0:
            path.append(k)
            k = tree[k].parent
        support.append(tuple(sorted(path)))
    names = [n for b in range(len(tree)) for n in _body_names(b)] + [f"armature{k}" for k in range(m.nv)]
    names += ["d", "r", "L"]
    values = parameters(model)
    free = frozenset(n for n, v in zip(names, values) if v != 0.0) | {"d"}
    g = np.asarray(m.gravity.linear, dtype=float)
    if g[0] != 0.0 or g[1] != 0.0:
        raise ValueError(f"gravity {g.tolist()}: the closed form assumes gravity along z")
    return Layout(tree=tree, support=tuple(support), nv=int(m.nv), iv_base=tree[0].iv,
                  iv_wheels=tuple(int(m.joints[m.getJointId(n)].idx_v) for n in WHEEL_JOINTS),
                  iv_arm=tuple(int(m.joints[m.getJointId(n)].idx_v) for n in ARM_JOINTS),
                  gravity=float(g[2]), names=tuple(names), free=free)


def solve_spd(A: Array, b: Array) -> Array:
    """x with A x = b for symmetric positive definite A (n, n, N) and b (n, N), batch axis last, by Cholesky
    (:func:`mm_description.batch_kernels.cholesky_solve`).

    Hand-written over the batch axis: numpy's batched solve calls LAPACK once per 5x5 system (a few microseconds
    each, and one singular sample raises for the whole batch); here a sample whose matrix is not positive
    definite gets NaN alone.
    """
    return cholesky_solve(A, b)


#: A parameter the closed form has at 0 may be this much of its body's scale (Pinocchio's merge of the fixed
#: casters into the chassis leaves off-diagonal inertias of 1e-20 kg m^2 from rounding): the term it drops is
#: that much of the others.
ZERO_TOLERANCE = 1e-14


def _scales(names: Sequence[str], values: Array) -> list[float]:
    """The scale each parameter is compared against: its body's largest inertia for an inertia [kg m^2], 1 m for
    a length, 1 for the rest."""
    largest: dict[str, float] = {}
    for name, value in zip(names, values):
        if ".I" in name:
            body = name.split(".")[0]
            largest[body] = max(largest.get(body, 0.0), abs(float(value)))
    return [largest.get(n.split(".")[0], 1.0) if ".I" in n else 1.0 for n in names]


class BatchTerms(NamedTuple):
    """The reduced model of a batch: `M_C_bar` = [M_bar, C_bar] (N, 5, 10), `G_bar` (N, 5) (what the laws of
    :mod:`mm_control` read from :class:`~mm_description.dynamics.ModelTerms`)."""

    M_C_bar: Array
    G_bar: Array


class BatchModel:
    """The reduced model of the robots of `models` (one :class:`Model` per sample; every one the same tree).

    :attr:`P` (N, n_parameters): each sample's :func:`parameters`. :meth:`terms` and :meth:`forward_dynamics`
    take the arm angles q_r (N, 3) [rad] and the admissible velocities nu = [v, w, q_r_dot] (N, 5).
    """

    def __init__(self, models: Sequence[Model]) -> None:
        from mm_description import closed_form  # noqa: PLC0415

        if not models:
            raise ValueError("models: at least one Model")
        self._cf = closed_form
        lay = layout()
        self.models = list(models)
        self.n = len(self.models)
        rows = []
        for i, model in enumerate(self.models):
            if tuple((j.kind, j.parent, j.iv, j.axis, j.arm_index) for j in _tree(model)) != closed_form.TREE:
                raise ValueError(f"models[{i}]: its kinematic tree is not the one mm_description.closed_form was "
                                 "generated for")
            row = parameters(model)
            for name, value, scale in zip(lay.names, row, _scales(lay.names, row)):
                if name not in closed_form.FREE and abs(value) > ZERO_TOLERANCE * scale:
                    raise ValueError(f"models[{i}]: parameter {name} = {value!r}; the closed form has it at 0")
            rows.append(row)
        self.P = np.array(rows)
        self._P_T = np.ascontiguousarray(self.P.T)  # the closed form's layout: batch axis last
        self._K = closed_form.constants(self._P_T)
        self._iv_wheels = list(lay.iv_wheels)
        self._iv_arm = list(lay.iv_arm)
        self.Q = np.stack([m.Q for m in self.models])  # (N, nv, 5)
        self._E_T = np.ascontiguousarray(np.swapaxes(self.Q[:, self._iv_wheels, :V_DIM], 1, 2))  # (N, 2, 2)
        p = [m.params for m in self.models]
        #: The kinematics' constants of each sample (N,): d [m], 1 / r [1/m], L / r.
        self.d = np.array([x.d for x in p])
        self.inv_r = np.array([1.0 / x.r for x in p])
        self.L_r = np.array([x.L / x.r for x in p])

    def _inputs(self, q_r: Array, nu: Array) -> tuple[Array, tuple[Array, ...], Array, Array, Array]:
        q_r_T = np.ascontiguousarray(np.asarray(q_r, dtype=float).reshape(self.n, M_R).T)
        nu_T = np.ascontiguousarray(np.asarray(nu, dtype=float).reshape(self.n, N_NU).T)
        return self._P_T, self._K, np.cos(q_r_T), np.sin(q_r_T), nu_T

    def terms(self, q_r: Array, nu: Array) -> BatchTerms:
        """([M_bar, C_bar] (N, 5, 10), G_bar (N, 5)) at the arm angles `q_r` (N, 3) [rad] and the admissible
        velocities `nu` (N, 5): for each sample what :attr:`ModelTerms.M_C_bar` and :attr:`ModelTerms.G_bar` hold."""
        P, K, c, s, nu_T = self._inputs(q_r, nu)
        fused = reduced_terms(self._cf, K, c, s, nu_T)  # one compiled call, or the closed form in numpy
        M_C_bar, G_bar = fused if fused is not None else self._cf.reduced_terms(P, K, c, s, nu_T)
        return BatchTerms(np.moveaxis(M_C_bar, -1, 0), G_bar.T)

    def tau_bar(self, tau: Array) -> Array:
        """S_f^T B tau (N, 5) [N, N m] for the joint torques `tau` = [tau_R, tau_L, tau_1, tau_2, tau_3] (N, 5) [N m]:
        Q^T tau_8 with the torques on Pinocchio's wheel and arm velocities, i.e. E^T tau_v (= S^T B_v tau_v; E^T is
        the wheel rows of Q, transposed) and tau_r."""
        tau = np.asarray(tau, dtype=float)
        out = np.empty_like(tau)
        out[:, :V_DIM] = mat_vec(self._E_T, tau[:, :V_DIM])
        out[:, V_DIM:] = tau[:, V_DIM:]
        return out

    def rk4_step(self, q: Array, nu: Array, theta: Array, tau: Array, h: float) -> tuple[Array, Array, Array] | None:
        """One classical RK4 step of h [s] of q = [x, y, phi, q_r] (6, N), nu (5, N) and the wheel angles theta
        (2, N) (batch axis last) under the joint torques `tau` (5, N) [N m] held over it, in one compiled call
        (:func:`mm_description.batch_kernels.rk4_step`): q_dot = S_f nu, nu_dot of :meth:`forward_dynamics`,
        theta_dot = E V. None when the kernels are not compiled (the caller steps with numpy)."""
        return rk4_step(self._cf, self._K, self._E_T, self.d, self.inv_r, self.L_r, q, nu, theta, tau, h)

    def bias(self, q_r: Array, nu: Array) -> Array:
        """h_bar = C_bar nu + G_bar (N, 5) [N, N m] at the arm angles `q_r` (N, 3) [rad] and the admissible velocities
        `nu` (N, 5): the generalized force that holds the robot's state without acceleration."""
        P, K, c, s, nu_T = self._inputs(q_r, nu)
        fused = mass_and_rhs(self._cf, K, c, s, nu_T, self._E_T, np.zeros((N_NU, self.n)))
        if fused is not None:  # the compiled right-hand side with no torque: -h_bar
            return -fused[1].T
        return self._cf.mass_and_bias(P, K, c, s, nu_T)[1].T

    def forward_dynamics(self, q_r: Array, nu: Array, tau: Array) -> Array:
        """nu_dot (N, 5) of eq. 9, M_bar nu_dot = S_f^T B tau - C_bar nu - G_bar (the constraint force drops out),
        for the joint torques `tau` (N, 5) [N m]: :meth:`Model.forward_dynamics` over the batch."""
        P, K, c, s, nu_T = self._inputs(q_r, nu)
        tau = np.asarray(tau, dtype=float)
        fused = mass_and_rhs(self._cf, K, c, s, nu_T, self._E_T, np.ascontiguousarray(tau.reshape(self.n, N_NU).T))
        if fused is not None:  # one compiled call for the model terms and the right-hand side
            return solve_spd(*fused).T
        M_bar, h_bar = self._cf.mass_and_bias(P, K, c, s, nu_T)
        return solve_spd(M_bar, self.tau_bar(tau).T - h_bar).T
