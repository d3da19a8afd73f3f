"""The manipulator subsystem's law (eq. 22, 28-32).

e = q_r_des - q_r (eq. 22's e), e_dot = q_r_des_dot - q_r_dot, sliding surface r = e_dot + K e.
Joint angles [rad], rates [rad/s], torques [N m]; V_des = [v_des, w_des] [m/s, rad/s] is the platform's
kinematic command (eq. 17), which the arm law takes from the platform controller.
Per-tick results are plain (not frozen) dataclasses for speed, as in :mod:`mm_control.platform`; treat them
as read-only.

Batches: every law also takes N samples at once, each array with a leading batch axis (q_r (N, 3), K (3, 3) or
(N, 3, 3), the reference's arrays (N, 3), terms whose M_C_bar is (N, 5, 10) and G_bar (N, 5), e.g.
:class:`mm_description.batch_dynamics.BatchTerms`); the nodes call them on one sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mm_description.batch_kernels import mat_vec as batch_mat_vec
from mm_description.dynamics import V_DIM, Model, ModelTerms
from numpy.typing import NDArray

from mm_control.gains import ArmGains
from mm_control.reference import ArmReference

Array = NDArray[np.float64]


def mat_vec(A: Array, x: Array) -> Array:
    """A x for one sample (A (m, n), x (n,)) or a batch (A (m, n) or (N, m, n), x (N, n)) -> (m,) or (N, m).

    One sample takes ``ndarray.dot``, half the call overhead of ``@`` on operands this small (the nodes' hot path);
    a batch sums in a fixed order per sample (:func:`mm_description.batch_kernels.mat_vec`), so that a sample's
    torques do not depend on the size of its batch.
    """
    if x.ndim == 1 and A.ndim == 2:
        return A.dot(x)
    return batch_mat_vec(A, x)


@dataclass
class ArmErrors:
    """`e` = q_r_des - q_r [rad], `e_dot` [rad/s], `r` = e_dot + K e (eq. 22) [rad/s]."""

    e: Array
    e_dot: Array
    r: Array


def arm_errors(q_r: Array, q_r_dot: Array, arm_ref: ArmReference, K: Array) -> ArmErrors:
    """Position error, its rate and the sliding surface r of eq. 22 for measured `q_r` [rad], `q_r_dot` [rad/s]."""
    e = arm_ref.q_r_des - np.asarray(q_r, dtype=float)
    e_dot = arm_ref.q_r_des_dot - np.asarray(q_r_dot, dtype=float)
    return ArmErrors(e=e, e_dot=e_dot, r=e_dot + mat_vec(K, e))


def reference_motion(V_des: Array, V_des_dot: Array, errors: ArmErrors, arm_ref: ArmReference, K: Array) -> Array:
    """[nu_ref_dot; nu_ref] (10,): the motion both torque laws feed forward, in the admissible velocities
    nu = [V, q_r_dot] and their rates,

    nu_ref = [V_des, q_r_des_dot + K e] [m/s, rad/s, rad/s], nu_ref_dot = [V_des_dot, q_r_des_ddot + K e_dot]
    [m/s^2, rad/s^2, rad/s^2]. With eq. 22-23, q_r_des_dot + K e = q_r_dot + r and q_r_des_ddot + K e_dot
    = q_r_ddot + r_dot: the measured arm motion shifted by the sliding surface.
    """
    return np.concatenate((V_des_dot, arm_ref.q_r_des_ddot + mat_vec(K, errors.e_dot),
                           V_des, arm_ref.q_r_des_dot + mat_vec(K, errors.e)), axis=-1)


def reduced_model_force(terms: ModelTerms, motion: Array) -> Array:
    """M_bar nu_ref_dot + C_bar nu_ref + G_bar (5,) [N, N m, N m x3]: the reduced model (:class:`ModelTerms`) at
    the measured state, driven along the reference `motion` = [nu_ref_dot; nu_ref] of :func:`reference_motion`,
    as one product [M_bar, C_bar] [nu_ref_dot; nu_ref].

    Its first two rows are the feedforward of eq. 25, S^T (C12 K e + M12 K (r - K e)) + M11_bar V_des_dot
    + C11_bar V_des + f1_bar (eq. 24); its last three rows that of eq. 32, M22 K r + (C22 - M22 K) K e
    + f2_bar + M21 S V_des_dot + (M21 S_dot + C21 S) V_des (eq. 31; K r - K K e = K e_dot).
    """
    return mat_vec(terms.M_C_bar, motion) + terms.G_bar


def arm_torque(terms: ModelTerms, *, V_des: Array, V_des_dot: Array, errors: ArmErrors, arm_ref: ArmReference,
               K: Array, K_dr: Array) -> Array:
    """Eq. 32: tau_r = M22 K r + (C22 - M22 K) K e + f2_bar + M21 S V_des_dot + M21 S_dot V_des + C21 S V_des
    + K_dr r, with f2_bar = C22 q_r_des_dot + M22 q_r_des_ddot + G2 (eq. 31) [N m].

    `terms`: the model at the measured state; `V_des`, `V_des_dot` (arrays): the platform's eq. 17 output and
    its exact derivative. Closed loop: eq. 34. Evaluated as the arm rows of :func:`reduced_model_force`
    plus K_dr r (the same sum, regrouped).
    """
    motion = reference_motion(V_des, V_des_dot, errors, arm_ref, K)
    return reduced_model_force(terms, motion)[..., V_DIM:] + mat_vec(K_dr, errors.r)


@dataclass
class ArmOutput:
    """Everything the arm controller computes in one tick: `tau_r` [N m], the errors, z = V - V_des, terms."""

    tau_r: Array
    errors: ArmErrors
    z: Array
    terms: ModelTerms


class ArmController:
    """The arm side of the decentralized controller (eq. 22, 32) on the controller's `model`."""

    def __init__(self, model: Model, *, arm: ArmGains) -> None:
        self.model = model
        self.arm = arm

    def compute(self, q: Array, nu: Array, arm_ref: ArmReference, V_des: Array, V_des_dot: Array, *,
                terms: ModelTerms | None = None) -> ArmOutput:
        """One tick. `q` = [x, y, phi, q1, q2, q3] [m, rad]; `nu` = [v, w, q1_dot, q2_dot, q3_dot] measured.

        `terms`: the model at this very state, if the caller has it already (saves one evaluation).
        """
        q = np.asarray(q, dtype=float)
        nu = np.asarray(nu, dtype=float)
        V_des = np.asarray(V_des, dtype=float)
        V_des_dot = np.asarray(V_des_dot, dtype=float)
        errors = arm_errors(q[3:], nu[V_DIM:], arm_ref, self.arm.K)
        if terms is None:
            terms = self.model.terms_nu(q, nu)
        tau_r = arm_torque(terms, V_des=V_des, V_des_dot=V_des_dot, errors=errors, arm_ref=arm_ref,
                           K=self.arm.K, K_dr=self.arm.K_dr)
        return ArmOutput(tau_r=tau_r, errors=errors, z=nu[:V_DIM] - V_des, terms=terms)
