"""The closed loop of `mm run` in one process, without DDS: the same numbers, tick by tick.

:class:`InProcessLoop` builds what the nodes build from the same defaults (the bridge's
:class:`mm_sim.sim.Simulator` on the preset's plant and hardware emulation, the trajectory
generator's :class:`mm_control.trajectory.Trajectory`, the registered controller's node laws composed as
:class:`mm_control.controller.ComposedLaw` on the controllers' :class:`mm_description.dynamics.Model`, gains
from its params file) and, per control tick t_k, computes exactly what the graph computes:

1. the bridge: ``Simulator.observe()``;
2. the trajectory generator: ``trajectory.reference(t_k - start_time)`` (its IK on the model);
3. the controller's nodes in tick order, each on the state as the messages carry it (the odometry heading
   and the reference heading pass through a yaw quaternion on the wire, so they do here too) and on what the
   earlier nodes wrote (V_des); a later node may reuse the model terms an earlier one evaluated at the same
   state (its own node evaluates the same model at the same state: the same numbers);
4. the bridge: ``Simulator.advance(tau_wheels, tau_arm)``.

The plant simulates `robot`; the controllers and the trajectory's IK use `model` (both Table I by
default, as in `mm run`). With ``record=True`` every tick's values are kept as the bag would hold
them, and :meth:`InProcessLoop.run_data` returns them as the analysis's
:class:`mm_bringup.analysis.tracking.RunData`, so that the metrics of a run are computed here exactly as
``mm analyze`` computes them from a bag.

No ROS is imported. Used by ``mm bench`` (the in-process row, the DDS cost by difference) and by the
studies (:mod:`mm_bringup.study`). Its batched twin, for studies on the exact-model plant:
:class:`mm_bringup.study.batch.BatchLoop` (src/mm_bringup/test/test_study_batch.py holds their metrics equal to
1e-9 relative).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mm_bringup.analysis.tracking import RunData
from mm_control.controller import ControllerGains
from mm_control.reference import ArmReference, PlatformReference
from mm_control.registry import get as get_controller
from mm_control.registry import DEFAULT, load_controller_gains
from mm_control.trajectory import Trajectory
from mm_control.trajectory_file import load_trajectory
from mm_description.dynamics import Model
from mm_description.params import PAPER, RobotParams
from mm_sim.bridge_config import BridgeConfig
from mm_sim.config import HardwareConfig, load_hardware_file, load_preset
from mm_sim.plant import PlantKind
from mm_sim.plant import physics_rate_hz as plant_physics_rate_hz
from mm_sim.sim import Simulator, make_plant

Array = NDArray[np.float64]

#: RunData's arrays in the order of a recorded row, with their widths (t_ns first).
ROW_COLUMNS = (("t_ns", 1), ("gt_odom", 5), ("odom", 5), ("gt_joints", 15), ("joints", 15), ("ref_platform", 7),
            ("ref_arm", 9), ("V_des", 7), ("ee_des", 3), ("wheel_effort", 2), ("arm_effort", 3))
#: The desired-velocity row of a tick without one (a controller that publishes none).
_NO_V_DES = [math.nan] * 7


def rows_run_data(rows: Array, info: dict[str, object] | None = None) -> RunData:
    """Recorded ticks (ticks, values) in :data:`ROW_COLUMNS` order as the analysis's RunData."""
    cols, at = {}, 0
    for name, width in ROW_COLUMNS:
        cols[name] = rows[:, at:at + width]
        at += width
    return RunData(t=np.round(cols.pop("t_ns")[:, 0]).astype(np.int64).astype(float) * 1e-9, **cols,
                   counts={}, info=dict(info or {}))


def run_data_rows(run: RunData) -> Array:
    """The ticks of `run` as rows (ticks, values) in :data:`ROW_COLUMNS` order, the inverse of :func:`rows_run_data`
    (what the study engine's divergence rules read: a bag's run checked as a sample is)."""
    t_ns = np.round(np.asarray(run.t, dtype=float) * 1e9)
    return np.column_stack([t_ns, *(np.asarray(getattr(run, name), dtype=float).reshape(len(t_ns), width)
                                    for name, width in ROW_COLUMNS[1:])]) if len(t_ns) else np.zeros((0, 0))


def wire_yaw(yaw: float) -> float:
    """`yaw` [rad] after the trip through a message: z-axis quaternion out, atan2 back (as the nodes do).

    On an array (a batch of samples), numpy's functions for each element; on a float, math's.
    """
    if isinstance(yaw, np.ndarray):
        z, w = np.sin(0.5 * yaw), np.cos(0.5 * yaw)
        return np.arctan2(2.0 * (w * z), 1.0 - 2.0 * (z * z))
    z, w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return math.atan2(2.0 * (w * z), 1.0 - 2.0 * (z * z))


@dataclass
class TickInputs:
    """What the controllers receive at t_k [s]: `q` = [x, y, phi, q1, q2, q3] [m, rad] and `nu` = [v, w, q1_dot,
    q2_dot, q3_dot] [m/s, rad/s] as measured (odometry, servos), and the references. Plain (not frozen), built at
    every tick: treat it as read-only."""

    t: float
    q: Array
    nu: Array
    platform_ref: PlatformReference
    arm_ref: ArmReference


@dataclass
class TickRecord:
    """The commands of one tick: `tau_wheels` (R, L) and `tau_arm` (q1..q3) [N m]."""

    t: float
    tau_wheels: Array
    tau_arm: Array


@dataclass
class InProcessLoop:
    """The `mm run` closed loop without DDS (see the module docstring).

    `control_rate_hz` [Hz], `physics_rate_hz` [Hz]: as the bridge's parameters. `hardware`: preset
    name, a hardware YAML file (as ``mm run --hardware``) or a :class:`HardwareConfig`. `gains_file`: a
    gains file (as ``mm run --gains``; None: the paper's), or `gains` directly. `robot`: the simulated
    robot (None: the hardware's); `model`: the controllers' and the IK's (None: Table I). `plant`:
    ``pybullet`` or ``model``. `trajectory`: name or file. `seed`: radio generator. `controller`: a registered
    controller (mm_control.registry); `gains`: its validated gains by node (None: from `gains_file`, else its
    own file). `record`: keep every tick (commands in `records`, the bag's values for :meth:`run_data`).
    `initial_state`: components of the trajectory's initial errors replaced (``arm_error[i]``, ...; a study's).
    """

    control_rate_hz: float = BridgeConfig.control_rate_hz
    physics_rate_hz: float = BridgeConfig.physics_rate_hz
    hardware: str | HardwareConfig = "paper"
    gains_file: str | None = None
    gains: ControllerGains | None = None
    robot: RobotParams | None = None
    model: RobotParams | None = None
    plant: str = "pybullet"
    trajectory: str = "paper"
    seed: int = 0
    controller: str = DEFAULT
    watchdog_timeout_s: float = BridgeConfig.watchdog_timeout_s
    armature: bool = True
    record: bool = False
    records: list[TickRecord] = field(default_factory=list)
    initial_state: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.hardware, HardwareConfig):
            hw = self.hardware
        elif Path(self.hardware).suffix in (".yaml", ".yml"):
            hw = load_hardware_file(self.hardware)
        else:
            hw = load_preset(self.hardware)
        if self.robot is not None:
            hw = replace(hw, robot=self.robot)
        model = self.model if self.model is not None else PAPER
        self.model = model
        self.control_dt = 1.0 / float(self.control_rate_hz)
        kind = PlantKind(self.plant)
        physics_hz = plant_physics_rate_hz(kind, float(self.control_rate_hz), float(self.physics_rate_hz))
        self.sim = Simulator(make_plant(kind, hw, physics_dt=1.0 / physics_hz), hw,
                             control_dt=self.control_dt, seed=self.seed, watchdog_timeout_s=self.watchdog_timeout_s)
        self.traj: Trajectory = load_trajectory(self.trajectory, params=model)
        if self.initial_state:
            self.traj = self.traj.with_initial_errors(self.initial_state)
        q0, _nu0 = self.traj.initial_state()
        self.sim.reset(np.array([float(v) for v in q0]))
        self.spec = get_controller(self.controller, option="controller")
        if self.gains is None:
            self.gains = load_controller_gains(self.spec, self.gains_file)
        self.controller_model = Model(model, armature=self.armature)
        self.law = self.spec.compose(self.controller_model, self.gains)
        self._dt_ns = round(1e9 / float(self.control_rate_hz))
        self._rows: list[list[float]] = []

    @property
    def k(self) -> int:
        """Ticks done."""
        return self.sim.k

    def inputs(self) -> TickInputs:
        """Steps 1-2 of a tick: what the controllers receive at t_k (the bridge's state, the references)."""
        ob = self.sim.observe()
        t = (ob.k * self._dt_ns) * 1e-9
        m = ob.measurement
        ref = self.traj.reference(max(0.0, min(t, self.traj.duration)))
        self._observation, self._reference = ob, ref
        x, y, phi = m.odom_pose.tolist()  # the measurement's float64 arrays: their values as Python floats
        q = np.array([x, y, wire_yaw(phi), *m.q_r.tolist()])
        nu = np.array(m.odom_twist.tolist() + m.q_r_dot.tolist())
        p = ref.platform
        platform_ref = PlatformReference(x_r=float(p.x_r), y_r=float(p.y_r), phi_r=wire_yaw(float(p.phi_r)),
                                         v_r=float(p.v_r), w_r=float(p.w_r), v_r_dot=float(p.v_r_dot),
                                         w_r_dot=float(p.w_r_dot))
        return TickInputs(t=t, q=q, nu=nu, platform_ref=platform_ref, arm_ref=ref.arm)

    def control(self, x: TickInputs) -> tuple[Array, Array]:
        """Step 3: the commands (tau_wheels (R, L), tau_arm (q1..q3)) [N m] the controller nodes publish."""
        out = self.law.step(x.t, x.q, x.nu, x.platform_ref, x.arm_ref)
        self._command = out  # V_des, V_des_dot (None for a law without them) for the bag row
        return np.asarray(out.tau_v, dtype=float), np.asarray(out.tau_r, dtype=float)

    def step(self) -> None:
        """One control tick: observe, reference, the controller's nodes, advance."""
        x = self.inputs()
        tau_wheels, tau_arm = self.control(x)
        if self.record:
            self.records.append(TickRecord(t=x.t, tau_wheels=tau_wheels.copy(), tau_arm=tau_arm.copy()))
            self._rows.append(self._bag_row(x, tau_wheels, tau_arm))
        self.sim.advance(tau_wheels, tau_arm)

    def _bag_row(self, x: TickInputs, tau_wheels: Array, tau_arm: Array) -> list[float]:
        """The tick's values as the analysis decodes them from the bag (:data:`ROW_COLUMNS` order)."""
        ob, ref = self._observation, self._reference
        truth, m = ob.truth, ob.measurement
        tau = [float(v) for v in ob.tau_applied]
        joints = []
        for pos, vel, eff in zip((*m.wheel_angles, *m.q_r), (*m.wheel_rates, *m.q_r_dot), tau):
            joints += [float(pos), float(vel), eff]
        gt_joints = []
        for pos, vel, eff in zip((*truth.wheel_angles, *truth.q[3:6]), (*truth.wheel_rates, *truth.q_r_dot),
                                 truth.tau_motor):
            gt_joints += [float(pos), float(vel), float(eff)]
        p, command = x.platform_ref, self._command
        V_des = _NO_V_DES if command.V_des is None else [0.0, 0.0, 0.0, *(float(v) for v in command.V_des),
                                                           *(float(v) for v in command.V_des_dot)]
        return [
            float(ob.k * self._dt_ns),
            float(truth.q[0]), float(truth.q[1]), wire_yaw(float(truth.q[2])), float(truth.V[0]), float(truth.V[1]),
            float(m.odom_pose[0]), float(m.odom_pose[1]), wire_yaw(float(m.odom_pose[2])), float(m.odom_twist[0]),
            float(m.odom_twist[1]),
            *gt_joints, *joints,
            p.x_r, p.y_r, p.phi_r, p.v_r, p.w_r, p.v_r_dot, p.w_r_dot,
            *(float(v) for v in x.arm_ref.q_r_des), *(float(v) for v in x.arm_ref.q_r_des_dot),
            *(float(v) for v in x.arm_ref.q_r_des_ddot),
            *V_des, *(float(v) for v in ref.p_des),
            *(float(v) for v in tau_wheels), *(float(v) for v in tau_arm),
        ]

    @property
    def recorded(self) -> int:
        """Ticks recorded (``record=True``)."""
        return len(self._rows)

    @property
    def last_row(self) -> list[float]:
        """The last recorded tick's values, in :data:`ROW_COLUMNS` order (t_ns first)."""
        return self._rows[-1]

    def rows_array(self) -> Array:
        """The recorded ticks (``record=True``) as an array (ticks, values) in :data:`ROW_COLUMNS` order."""
        return np.array(self._rows, dtype=float)

    def run_data(self, info: dict[str, object] | None = None) -> RunData:
        """The recorded ticks (``record=True``) as the analysis's RunData: what ``mm analyze`` reads from the bag."""
        if not self._rows:
            raise ValueError("no ticks recorded: construct the loop with record=True and run it")
        return rows_run_data(self.rows_array(), info)

    def run(self, ticks: int) -> None:
        """`ticks` control ticks."""
        for _ in range(int(ticks)):
            self.step()

    def close(self) -> None:
        """Release the plant."""
        self.sim.close()
