"""smc: the paper's platform law (eq. 17 + 25) with a boundary-layer sliding-mode arm law. Not in the paper.

The arm law is eq. 32, the equivalent control on the sliding surface r = e_dot + K e (eq. 22), plus the robust
switching term of sliding-mode control in a boundary layer (Slotine and Li, *Applied Nonlinear Control*,
Prentice Hall 1991, ch. 7: control = equivalent control + k sat(s / Phi)):

    tau_r = tau_r(eq. 32) + eta sat(Phi^-1 r),   sat(x) = clip(x, -1, 1) per joint,

with `eta` = diag(eta_i) [N m] a bound on what the model does not predict (the servos' Coulomb friction, 0.05-0.25
N m over the plausible hardware) and `Phi` = diag(Phi_i) [rad/s] the boundary layer's thickness. Inside the layer
the term is the linear damping (eta / Phi) r; outside it a torque eta_i of the sign of r_i. The gains shipped
(eta = 0.25 N m, Phi = 0.5 rad/s) cover the whole plausible Coulomb range and keep eta / Phi = 0.5 N m s/rad, a
loop rate of about 100 1/s at the servos' smallest inertia (0.0048 kg m^2): 0.8 per tick at 125 Hz.
The platform node is the paper's (same node, same gains file sections).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mm_description.dynamics import Model
from numpy.typing import NDArray

from mm_control.arm import arm_errors, mat_vec
from mm_control.controller import (ARM_REFERENCE, DESIRED_VELOCITY, JOINT_EFFORT, ControllerGains, ControllerNode,
                                   ControllerSpec, NodeOutput, TickInputs)
from mm_control.decentralized import ARM_NODE, PLATFORM_NODE, ArmLaw, DecentralizedBatch
from mm_control.decentralized import CONTROLLER as PAPER_LAW
from mm_control.gains import GainSpec

Array = NDArray[np.float64]

ARM = "smc_arm_controller"

GAINS = (
    GainSpec("eta", 3, "N m", 10.0, "sliding-mode switching torque eta of tau = eq. 32 + eta sat(Phi^-1 r), a bound "
             "on the unmodelled joint torque (Slotine and Li 1991, ch. 7)"),
    GainSpec("Phi", 3, "rad/s", 100.0, "boundary-layer thickness Phi of sat(Phi^-1 r) on the sliding surface r of "
             "eq. 22"),
)


def switching_torque(r: Array, eta: Array, Phi_inv: Array) -> Array:
    """eta sat(Phi^-1 r) [N m]: one sample (r (3,)) or a batch (r (N, 3), gains (N, 3, 3))."""
    return mat_vec(eta, np.clip(mat_vec(Phi_inv, r), -1.0, 1.0))


class SlidingModeArmLaw(ArmLaw):
    """Eq. 32 plus eta sat(Phi^-1 r) (module docstring)."""

    def __init__(self, model: Model, gains: Mapping[str, Any]) -> None:
        super().__init__(model, gains)
        self.eta = np.asarray(gains["eta"], dtype=float)  # (3, 3), validated by the gain schema
        self.Phi_inv = np.linalg.inv(np.asarray(gains["Phi"], dtype=float))

    def step(self, x: TickInputs, shared: Any = None) -> NodeOutput:
        out = super().step(x, shared)
        r = arm_errors(x.q[3:], x.nu[2:], x.arm_ref, self.law.arm.K).r
        out.tau_r = out.tau_r + switching_torque(r, self.eta, self.Phi_inv)
        return out

    def describe(self) -> str:
        return f"{super().describe()}, eta={np.diag(self.eta).tolist()}, Phi^-1={np.diag(self.Phi_inv).tolist()}"


class SlidingModeBatch(DecentralizedBatch):
    """Eq. 17, 25 and the sliding-mode arm law over N samples."""

    def __init__(self, models: Sequence[Model], gains: Sequence[ControllerGains]) -> None:
        super().__init__(models, [{PLATFORM_NODE: g[PLATFORM_NODE], ARM_NODE: g[ARM]} for g in gains])
        self.eta = np.stack([np.asarray(g[ARM]["eta"], dtype=float) for g in gains])
        self.Phi_inv = np.stack([np.linalg.inv(np.asarray(g[ARM]["Phi"], dtype=float)) for g in gains])

    def step(self, x: TickInputs, terms: Any) -> tuple[Array, Array, Array, Array]:
        tau_v, tau_r, V_des, V_des_dot = super().step(x, terms)
        r = arm_errors(x.q[:, 3:], x.nu[:, 2:], x.arm_ref, self.K).r
        return tau_v, tau_r + switching_torque(r, self.eta, self.Phi_inv), V_des, V_des_dot


_paper_arm = PAPER_LAW.node(ARM_NODE)

#: The paper's platform law and a boundary-layer sliding-mode arm law (Slotine and Li 1991, ch. 7).
CONTROLLER = ControllerSpec(
    name="smc",
    summary="the paper's platform law (eq. 17 + 25) and a boundary-layer sliding-mode arm law, eq. 32 + eta "
            "sat(r / Phi) (Slotine and Li 1991, ch. 7; not in the paper)",
    nodes=(PAPER_LAW.node(PLATFORM_NODE),
           ControllerNode(ARM, reads=(ARM_REFERENCE, DESIRED_VELOCITY), writes=(JOINT_EFFORT,),
                          gains=(*_paper_arm.gains, "eta", "Phi"), build=SlidingModeArmLaw)),
    gain_schema={**PAPER_LAW.gain_schema, **{g.name: g for g in GAINS}},
    gains_file=Path(__file__).parent / "config" / "gains_smc.yaml",
    batch=SlidingModeBatch,
    lyapunov_K="K",
)
