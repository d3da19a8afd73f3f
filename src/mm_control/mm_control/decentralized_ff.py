"""decentralized_ff: the paper's laws (eq. 17 + 25, eq. 32) plus a Coulomb-friction feed-forward. Not in the paper.

The paper's laws compensate no joint friction, and the plant has Coulomb friction at every actuator (the
findings: the arm's steady error and the platform's lag). This law adds, to each actuator's torque, the
friction its model predicts at the desired velocity, smoothed as the plant's friction is
(:mod:`mm_sim.actuators`: tau_f = -tau_c tanh(omega / omega_s)):

    tau_ff = tau_c tanh(omega_des / omega_s),

with tau_c the model's ``wheel_coulomb`` / ``servo_coulomb`` [N m], omega_des the wheels' rates of V_des
(E V_des, :func:`mm_description.kinematics.wheel_map`) and the arm's q_r_des_dot [rad/s], and omega_s the gain
``omega_s`` [rad/s] (the plant's ``coulomb_velocity_scale`` of the hardware file, 0.05 rad/s for every preset).
With tau_c = 0 it is eq. 25 and eq. 32 exactly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mm_description import kinematics as kin
from mm_description.batch_kernels import mat_vec
from mm_description.dynamics import Model
from numpy.typing import NDArray

from mm_control.controller import (ARM_REFERENCE, DESIRED_VELOCITY, JOINT_EFFORT, PLATFORM_REFERENCE, WHEEL_EFFORT,
                                   ControllerGains, ControllerNode, ControllerSpec, NodeOutput, TickInputs)
from mm_control.decentralized import ARM_NODE, PLATFORM_NODE, ArmLaw, DecentralizedBatch, PlatformLaw
from mm_control.decentralized import CONTROLLER as PAPER_LAW
from mm_control.gains import GainSpec

Array = NDArray[np.float64]

PLATFORM, ARM = "ff_platform_controller", "ff_arm_controller"

#: The smoothing of the feed-forward's Coulomb term.
OMEGA_S = GainSpec("omega_s", 1, "rad/s", 10.0, "velocity scale of the Coulomb feed-forward tau_c tanh(omega_des / "
                   "omega_s) (the plant's coulomb_velocity_scale: 0.05)")


def coulomb_feedforward(tau_c: float, omega_des: Array, omega_s: Any) -> Array:
    """tau_c tanh(omega_des / omega_s) [N m] per actuator (one sample or a batch: omega_s a float or (N, 1))."""
    return tau_c * np.tanh(np.asarray(omega_des, dtype=float) / omega_s)


class FFPlatformLaw(PlatformLaw):
    """Eq. 17 + 25 plus the wheels' Coulomb feed-forward at the wheel rates of V_des."""

    def __init__(self, model: Model, gains: Mapping[str, Any]) -> None:
        super().__init__(model, gains)
        p = model.params
        self.tau_c, self.omega_s, self.E = float(p.wheel_coulomb), float(gains["omega_s"]), kin.wheel_map(p.r, p.L)

    def step(self, x: TickInputs, shared: Any = None) -> NodeOutput:
        out = super().step(x, shared)
        out.tau_v = out.tau_v + coulomb_feedforward(self.tau_c, self.E.dot(out.V_des), self.omega_s)
        return out

    def describe(self) -> str:
        return f"{super().describe()}, wheel_coulomb={self.tau_c} N m, omega_s={self.omega_s} rad/s"


class FFArmLaw(ArmLaw):
    """Eq. 32 plus the servos' Coulomb feed-forward at q_r_des_dot."""

    def __init__(self, model: Model, gains: Mapping[str, Any]) -> None:
        super().__init__(model, gains)
        self.tau_c, self.omega_s = float(model.params.servo_coulomb), float(gains["omega_s"])

    def step(self, x: TickInputs, shared: Any = None) -> NodeOutput:
        out = super().step(x, shared)
        out.tau_r = out.tau_r + coulomb_feedforward(self.tau_c, x.arm_ref.q_r_des_dot, self.omega_s)
        return out

    def describe(self) -> str:
        return f"{super().describe()}, servo_coulomb={self.tau_c} N m, omega_s={self.omega_s} rad/s"


class FFBatch(DecentralizedBatch):
    """Eq. 17, 25, 32 and both feed-forwards over N samples."""

    def __init__(self, models: Sequence[Model], gains: Sequence[ControllerGains]) -> None:
        renamed = [{PLATFORM_NODE: g[PLATFORM], ARM_NODE: g[ARM]} for g in gains]
        super().__init__(models, renamed)
        self.wheel_c = np.array([m.params.wheel_coulomb for m in models])[:, None]
        self.servo_c = np.array([m.params.servo_coulomb for m in models])[:, None]
        self.omega_s_v = np.array([float(g[PLATFORM]["omega_s"]) for g in gains])[:, None]
        self.omega_s_r = np.array([float(g[ARM]["omega_s"]) for g in gains])[:, None]
        self.E = np.stack([kin.wheel_map(m.params.r, m.params.L) for m in models])

    def step(self, x: TickInputs, terms: Any) -> tuple[Array, Array, Array, Array]:
        tau_v, tau_r, V_des, V_des_dot = super().step(x, terms)
        wheels = mat_vec(self.E, V_des)
        tau_v = tau_v + self.wheel_c * np.tanh(wheels / self.omega_s_v)
        tau_r = tau_r + self.servo_c * np.tanh(x.arm_ref.q_r_des_dot / self.omega_s_r)
        return tau_v, tau_r, V_des, V_des_dot


_paper_platform, _paper_arm = PAPER_LAW.node(PLATFORM_NODE), PAPER_LAW.node(ARM_NODE)

#: Eq. 17, 25, 32 (Fareh et al. 2019) plus Coulomb-friction feed-forward on the wheels and the servos.
CONTROLLER = ControllerSpec(
    name="decentralized_ff",
    summary="the paper's laws plus the model's Coulomb friction fed forward at the desired velocities (not in the "
            "paper)",
    nodes=(ControllerNode(PLATFORM, reads=(PLATFORM_REFERENCE, ARM_REFERENCE), writes=(WHEEL_EFFORT, DESIRED_VELOCITY),
                          gains=(*_paper_platform.gains, "omega_s"), build=FFPlatformLaw),
           ControllerNode(ARM, reads=(ARM_REFERENCE, DESIRED_VELOCITY), writes=(JOINT_EFFORT,),
                          gains=(*_paper_arm.gains, "omega_s"), build=FFArmLaw)),
    gain_schema={**PAPER_LAW.gain_schema, "omega_s": OMEGA_S},
    gains_file=Path(__file__).parent / "config" / "gains_decentralized_ff.yaml",
    batch=FFBatch,
    lyapunov_K="K",
)
