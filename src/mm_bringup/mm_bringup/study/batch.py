"""Many samples of a study stepped together on the exact-model plant: the in-process loop over a batch.

:class:`BatchLoop` runs N samples tick by tick as :class:`mm_bringup.orchestration.inprocess.InProcessLoop` runs one
(same order of the steps, same recorded row, same divergence rules, same metrics), with every stage on arrays whose
axis 0 is the sample: the plant (:class:`mm_sim.batched_plant.BatchModelPlant`), the microcontrollers
(:class:`mm_sim.batched_hardware.BatchMicrocontrollers`), the radio and the motor drivers' watchdog
(:class:`mm_sim.batched_link.BatchRadio`: latency, jitter, loss and send period on both links, each sample's draws
those of its seed on the scalar engine), the controllers' model
(:class:`mm_description.batch_dynamics.BatchModel`) and the controller's batched step
(:class:`mm_control.controller.BatchLaw`, one controller per batch).
The references are each sample's :class:`~mm_control.trajectory.Trajectory`, evaluated once per tick for each
distinct (trajectory, model). :func:`unsupported` names what a sample needs that the batch does not do (it then
runs on the scalar engine). No ROS and no Ray.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mm_bringup.orchestration.inprocess import ROW_COLUMNS, InProcessLoop, rows_run_data, wire_yaw
from mm_bringup.study.engine import (BATCHED, DivergenceMonitor, SampleConfig, load_sample_gains, located,
                                    robot_and_model, sample_metrics, scalar_loop)
from mm_control.controller import TickInputs
from mm_control.reference import ArmReference, PlatformReference
from mm_control.registry import get as get_controller
from mm_control.trajectory_file import load_trajectory
from mm_description.batch_dynamics import BatchModel
from mm_description.dynamics import Model
from mm_description.params import PAPER, as_dict
from mm_sim.batched_hardware import BatchMicrocontrollers, BatchTruth
from mm_sim.batched_link import BatchRadio
from mm_sim.batched_plant import BatchModelPlant
from mm_sim.plant import PlantKind, substeps
from mm_sim.plant import physics_rate_hz as plant_physics_rate_hz

Array = NDArray[np.float64]

#: The motor drivers' watchdog timeout [s] (InProcessLoop's default, the bridge's).
WATCHDOG_TIMEOUT_S = InProcessLoop.watchdog_timeout_s
#: Values in a recorded row (InProcessLoop's order).
ROW_WIDTH = sum(width for _, width in ROW_COLUMNS)


def wire_yaws(yaw: Array) -> Array:
    """:func:`mm_bringup.orchestration.inprocess.wire_yaw` on each element of `yaw` [rad] (N,)."""
    return wire_yaw(np.asarray(yaw, dtype=float))


def watchdog_ticks(control_rate: float) -> int:
    """The motor drivers' timeout in ticks at `control_rate` [Hz], as :class:`mm_sim.sim.Simulator` rounds it."""
    return max(1, math.ceil(WATCHDOG_TIMEOUT_S / (1.0 / float(control_rate)) - 1e-9))


def unsupported(cfg: SampleConfig, hardware: Any = None) -> str:
    """What of `cfg` the batched engine does not do ('' when it runs it): the plant, the controller. ConfigError
    for a sample whose hardware, robot or model is not valid."""
    if cfg.plant != "model":
        return f"plant {cfg.plant!r} (the batched engine steps the exact model only)"
    if get_controller(cfg.controller, option="controller").batch is None:
        return f"controller {cfg.controller!r} (it has no batched step: ControllerSpec.batch)"
    if hardware is None:
        robot_and_model(cfg)
    return ""


class Unsupported(ValueError):
    """A sample the batched engine does not run; the message names the feature."""


@dataclass
class _Sample:
    cfg: SampleConfig
    hw: Any
    robot: Any
    model: Any
    gains: Any
    traj: Any
    ticks: int


def _reference_table(traj: Any, ticks: int, dt_ns: int) -> Array:
    """Each tick's reference as InProcessLoop reads it (ticks, 19): platform 7 (wire heading), arm 9, p_des 3."""
    out = np.empty((ticks, 19))
    for k in range(ticks):
        t = (k * dt_ns) * 1e-9
        ref = traj.reference(max(0.0, min(t, traj.duration)))
        p, a = ref.platform, ref.arm
        out[k] = (float(p.x_r), float(p.y_r), wire_yaw(float(p.phi_r)), float(p.v_r), float(p.w_r),
                  float(p.v_r_dot), float(p.w_r_dot), *map(float, a.q_r_des), *map(float, a.q_r_des_dot),
                  *map(float, a.q_r_des_ddot), *map(float, ref.p_des))
    return out


class BatchLoop:
    """N samples of a study, each to its own end or divergence, in one loop over arrays (module docstring).

    `configs`: the samples (every one with the same controller and control rate, each :func:`unsupported` empty).
    `root`: the folder of their relative file names (:func:`mm_bringup.study.engine.located`).
    """

    def __init__(self, configs: Sequence[SampleConfig], *, root: str | Path | None = None) -> None:
        if not configs:
            raise ValueError("configs: at least one sample")
        rates = {float(c.control_rate) for c in configs}
        if len(rates) != 1:
            raise ValueError(f"configs: one control rate per batch, got {sorted(rates)}")
        self.control_rate = rates.pop()
        controllers = {c.controller for c in configs}
        if len(controllers) != 1:
            raise ValueError(f"configs: one controller per batch, got {sorted(controllers)}")
        self.controller = get_controller(controllers.pop(), option="controller")
        self.control_dt = 1.0 / self.control_rate
        self._dt_ns = round(1e9 / self.control_rate)
        samples: list[_Sample] = []
        trajectories: dict[tuple[str, tuple[tuple[str, float], ...]], Any] = {}
        for i, cfg in enumerate(configs):
            files = located(cfg, root)
            hw, robot, model = robot_and_model(files)
            why = unsupported(cfg, hw)
            if why:
                raise Unsupported(f"sample {i}: {why}")
            key = (files.trajectory, tuple(sorted(as_dict(model).items())), tuple(sorted(cfg.initial_state.items())))
            if key not in trajectories:
                traj = load_trajectory(files.trajectory, params=model)
                trajectories[key] = traj.with_initial_errors(cfg.initial_state) if cfg.initial_state else traj
            traj = trajectories[key]
            duration = float(cfg.duration if cfg.duration is not None else traj.duration)
            samples.append(_Sample(cfg=cfg, hw=hw, robot=robot, model=model, gains=load_sample_gains(files), traj=traj,
                                   ticks=round(duration * cfg.control_rate)))
        self.samples = samples
        self.n = n = len(samples)
        self.ticks = np.array([s.ticks for s in samples])
        horizon = int(self.ticks.max(initial=0))
        tables: dict[tuple[int, int], Array] = {}
        self._refs = np.empty((horizon, n, 19))
        for i, s in enumerate(samples):
            if (id(s.traj), s.ticks) not in tables:
                tables[(id(s.traj), s.ticks)] = _reference_table(s.traj, horizon, self._dt_ns)
            self._refs[:, i] = tables[(id(s.traj), s.ticks)]
        self.plant = BatchModelPlant([s.robot for s in samples], [s.hw.actuators for s in samples],
                                     physics_dt=1.0 / plant_physics_rate_hz(PlantKind.MODEL, 1.0 / self.control_dt,
                                                                            InProcessLoop.physics_rate_hz))
        self.micro = BatchMicrocontrollers([s.robot for s in samples], [s.hw.sensors for s in samples],
                                           dt=self.control_dt)
        models: dict[Any, Model] = {}  # samples of one model share its (read-only) Model
        for s in samples:
            if s.model not in models:
                models[s.model] = Model(s.model, armature=True)
        self.controller_model = BatchModel([models[s.model] for s in samples])
        assert self.controller.batch is not None  # unsupported() refused the others
        self.law = self.controller.batch([models[s.model] for s in samples], [s.gains for s in samples])
        # the three values before V_des in a recorded row: zeros beside a V_des, NaN without one (InProcessLoop's)
        self._V_des_pad = np.full((self.n, 3), 0.0 if self.controller.writes_desired_velocity else math.nan)
        self.radio = BatchRadio([s.hw.link.in_ticks(self.control_dt) for s in samples], [s.cfg.seed for s in samples],
                                ticks=horizon, watchdog_ticks=watchdog_ticks(self.control_rate))
        q0 = np.array([[float(v) for v in s.traj.initial_state()[0]] for s in samples])
        self._q0 = q0
        self.plant.reset(q0)
        self.micro.reset(self._truth())
        self.k = 0
        self.rows = np.full((horizon, n, ROW_WIDTH), math.nan)
        self.recorded = np.zeros(n, dtype=np.int64)
        self.active = self.ticks > 0
        self.reasons = [""] * n
        self.ticks_run = np.zeros(n, dtype=np.int64)
        self.saturations = np.zeros(n, dtype=np.int64)  # each sample's plant count when it ended
        self._monitor = DivergenceMonitor(self.control_dt, np.zeros(n, dtype=np.int64))

    def _truth(self) -> BatchTruth:
        p = self.plant
        return BatchTruth(q=p.q.copy(), V=p.nu[:, :2].copy(), q_r_dot=p.nu[:, 2:].copy(), wheel_angles=p.theta.copy(),
                          wheel_rates=p.wheel_rates(p.nu), tau_motor=p.tau_m.copy())

    def step(self) -> None:
        """One control tick of every sample: observe, reference, the controller's batched step, record, advance."""
        k, n = self.k, self.n
        truth = self._truth()
        m = self.micro.sample(truth)
        packed = np.concatenate((m.wheel_angles, m.wheel_rates, m.q_r, m.q_r_dot, m.odom_pose, m.odom_twist), axis=1)
        active = self.active
        seen = self.radio.observe(k, packed, active)
        wa, wr, q_r, q_r_dot, pose, twist = (seen[:, 0:2], seen[:, 2:4], seen[:, 4:7], seen[:, 7:10], seen[:, 10:13],
                                             seen[:, 13:15])
        q = np.column_stack((pose[:, :2], wire_yaws(pose[:, 2]), q_r))
        nu = np.concatenate((twist, q_r_dot), axis=1)
        ref = self._refs[k]
        pref = PlatformReference(*(ref[:, j] for j in range(7)))
        aref = ArmReference(ref[:, 7:10], ref[:, 10:13], ref[:, 13:16])
        terms = self.controller_model.terms(q[:, 3:], nu)
        tau_v, tau_r, V_des, V_des_dot = self.law.step(
            TickInputs(t=k * self._dt_ns * 1e-9, q=q, nu=nu, platform_ref=pref, arm_ref=aref), terms)
        tau_m = truth.tau_motor
        gt_joints = np.stack((np.concatenate((truth.wheel_angles, truth.q[:, 3:6]), axis=1),
                              np.concatenate((truth.wheel_rates, truth.q_r_dot), axis=1), tau_m), axis=2).reshape(n, 15)
        joints = np.stack((np.concatenate((wa, q_r), axis=1), np.concatenate((wr, q_r_dot), axis=1), tau_m),
                          axis=2).reshape(n, 15)
        row = np.concatenate((np.full((n, 1), float(k * self._dt_ns)), truth.q[:, :2],
                              wire_yaws(truth.q[:, 2])[:, None], truth.V, pose[:, :2], q[:, 2:3], twist, gt_joints,
                              joints, ref[:, :16], self._V_des_pad, V_des, V_des_dot, ref[:, 16:19], tau_v, tau_r),
                             axis=1)
        self.rows[k, active] = row[active]
        self.recorded[active] += 1
        applied_v, applied_r = self.radio.drive(k, tau_v, tau_r, active)
        self.plant.step(applied_v, applied_r, self.control_dt)
        self.k += 1
        self.ticks_run[active] += 1
        saturations = self.plant.saturations.copy()
        finite = self.plant.finite()
        reasons = self._monitor.update(row, saturations)
        going = finite & (self.ticks_run < self.ticks) & np.array([not r for r in reasons])
        for i in np.flatnonzero(active & ~going):
            if not finite[i]:
                self.reasons[i] = (f"error: PlantError: exact-model plant state became non-finite at "
                                   f"t = {self.plant.t:.6f} s")
                self.recorded[i] = -1  # as the scalar engine: no metrics for a run whose plant raised
            else:
                self.reasons[i] = reasons[i]
            if self.reasons[i] or self.ticks_run[i] >= self.ticks[i]:
                active[i] = False
                self.saturations[i] = saturations[i]
        if not finite.all():  # a diverged sample restarts from its initial state, so that the batch stays finite
            bad = ~finite
            self.plant.q[bad], self.plant.nu[bad], self.plant.theta[bad] = self._q0[bad], 0.0, 0.0

    def run(self) -> None:
        """Every sample to its end or divergence."""
        while self.active.any():
            self.step()

    def metrics(self, i: int, wall_s: float = math.nan) -> dict[str, Any]:
        """Sample `i`'s metrics.json content, as :func:`mm_bringup.study.engine.run_sample` writes it."""
        s = self.samples[i]
        cfg = s.cfg
        metrics: dict[str, Any] = {"controller": cfg.controller}
        if self.recorded[i] >= 0:
            info = {"controller": cfg.controller, "trajectory": cfg.trajectory, "hardware": cfg.hardware,
                    "plant": cfg.plant, "robot": as_dict(s.robot), "model": as_dict(s.model)}
            metrics = sample_metrics(_Recorded(self.rows[:self.recorded[i], i]), info, s.gains, s.robot)
            metrics.update({"ticks": int(self.ticks_run[i]), "saturations": int(self.saturations[i]),
                            **self.radio.counters(i)})
        metrics["diverged"] = bool(self.reasons[i])
        metrics["reason"] = self.reasons[i]
        metrics["engine"] = BATCHED
        metrics["wall_s"] = wall_s
        return metrics


class _Recorded:
    """A sample's recorded rows, with the two members :func:`mm_bringup.study.engine.sample_metrics` reads."""

    def __init__(self, rows: Array) -> None:
        self._rows = rows
        self.recorded = len(rows)

    def run_data(self, info: dict[str, Any]) -> Any:
        return rows_run_data(self._rows, info)


def engine_gap(cfg: SampleConfig, *, period_s: float = 1.0) -> list[tuple[float, float]]:
    """(end of each `period_s` [s] of the run, the largest relative difference of the recorded rows of the
    in-process and the batched engine over it): where rounding that the two engines do differently grows in
    the loop (docs/findings.md). Relative to max(|in-process value|, 1e-9); NaN in both is no difference.
    `cfg`'s files as paths this process can read (:func:`mm_bringup.study.engine.located`)."""
    scalar = scalar_loop(cfg)[0]
    try:
        batch = BatchLoop([cfg])
        ticks = int(batch.ticks[0])
        scalar.run(ticks)
        batch.run()
        a, b = scalar.rows_array()[:ticks], batch.rows[:ticks, 0]
    finally:
        scalar.close()
    gap = np.abs(a - b) / np.maximum(np.abs(a), 1e-9)
    gap = np.where(np.isnan(a) & np.isnan(b), 0.0, gap)
    per = max(1, round(period_s * cfg.control_rate))
    return [(min(k + per, ticks) / cfg.control_rate, float(np.nanmax(gap[k:k + per]))) for k in range(0, ticks, per)]


def run_samples(configs: Sequence[SampleConfig], *, root: str | Path | None = None) -> list[dict[str, Any]]:
    """Run the samples on one :class:`BatchLoop` (`root`: as its); their metrics in order (the wall time shared
    equally)."""
    start = time.perf_counter()
    loop = BatchLoop(configs, root=root)
    loop.run()
    wall = (time.perf_counter() - start) / len(configs)
    return [loop.metrics(i, wall) for i in range(len(configs))]


#: The radio's loss on each link of the bench's samples [probability per frame] (:func:`bench_configs`).
BENCH_LOSS = 0.05


def bench_configs(controller: str, n: int, duration: float, *, loss: float = BENCH_LOSS,
                  first_seed: int = 0) -> list[SampleConfig]:
    """`n` samples of `controller` as the bench times them: the exact-model plant, the ``paper`` hardware with
    `loss` on both radio links (command and sensor), `duration` [s] of the paper's trajectory, sample i with
    seed `first_seed` + i (its own draws of the loss)."""
    link = {"command_loss": float(loss), "sensor_loss": float(loss)}
    return [SampleConfig(controller=controller, hardware="paper", hardware_overrides={"link": link}, plant="model",
                         duration=duration, seed=first_seed + i) for i in range(n)]


def batched_bench_rows(sizes: Sequence[int] = (1, 16, 256), *, duration: float = 0.1, repeats: int = 2,
                       controllers: Sequence[str] | None = None, loss: float = BENCH_LOSS) -> list[dict[str, Any]]:
    """The cost of one robot-tick on the scalar engine (:func:`mm_bringup.study.engine.scalar_loop`, the
    :class:`mm_bringup.orchestration.inprocess.InProcessLoop` of a study sample) and on :class:`BatchLoop`, for each
    of `controllers` (default: the paper's proposed law and its baseline), on the samples of :func:`bench_configs`
    (the scalar engine runs the first of them). Every size of `sizes` for the first controller, the largest for
    the others. Rows of name, value [us of CPU per robot-tick], unit, detail and, for the batched rows, ratio (the
    scalar tick over the batched one, "x cheaper").

    CPU time of this process (time.process_time), the least of `repeats` runs interleaved (per controller: scalar,
    then each size), over the robot-ticks run (a sample that diverges stops early); on a shared machine the wall
    clock also counts the time spent waiting for a core.
    """
    from mm_bringup.analysis.tracking import paper_law  # noqa: PLC0415

    names = tuple(controllers) if controllers is not None else (paper_law("proposed"), paper_law("baseline"))
    largest = max(sizes)
    plan = [(c, tuple(sizes) if i == 0 else (largest,)) for i, c in enumerate(names)]
    ticks = round(duration * SampleConfig().control_rate)
    best: dict[tuple[str, int], float] = {}
    diverged: dict[tuple[str, int], int] = {}
    for controller, _ in plan:  # this process's imports and first calls (numba's kernels), not timed
        warm = bench_configs(controller, 1, 2.0 / SampleConfig().control_rate, loss=loss)
        BatchLoop(warm).run()
        loop = scalar_loop(warm[0])[0]
        loop.run(2)
        loop.close()
    for _ in range(max(1, int(repeats))):
        for controller, ns in plan:
            loop = scalar_loop(bench_configs(controller, 1, duration, loss=loss)[0])[0]
            try:
                start = time.process_time()
                loop.run(ticks)
                us = (time.process_time() - start) / ticks * 1e6
            finally:
                loop.close()
            best[(controller, 0)] = min(best.get((controller, 0), math.inf), us)
            for n in ns:
                batch = BatchLoop(bench_configs(controller, n, duration, loss=loss))
                start = time.process_time()
                batch.run()
                us = (time.process_time() - start) / max(1, int(batch.ticks_run.sum())) * 1e6
                best[(controller, n)] = min(best.get((controller, n), math.inf), us)
                diverged[(controller, n)] = sum(bool(r) for r in batch.reasons)
    what = f"exact-model plant, paper hardware, {100 * loss:g} % loss on both links"
    rows: list[dict[str, Any]] = []
    for controller, ns in plan:
        scalar_us = best[(controller, 0)]
        rows.append({"name": f"study.scalar_tick:{controller}", "value": scalar_us, "unit": "us CPU/robot-tick",
                     "detail": f"InProcessLoop of a study sample ({what}, seed 0), {ticks} ticks, least of "
                               f"{repeats}"})
        for n in ns:
            us = best[(controller, n)]
            stopped = diverged[(controller, n)]
            seeds = "seed 0" if n == 1 else f"seeds 0-{n - 1}"
            rows.append({"name": f"study.batched_tick:{controller}.N{n}", "value": us, "unit": "us CPU/robot-tick",
                         "ratio": scalar_us / us,
                         "detail": f"BatchLoop of {n} sample{'' if n == 1 else 's'} ({what}, {seeds}), {ticks} ticks, "
                                   f"least of {repeats}{f', {stopped} diverged' if stopped else ''}; "
                                   f"{scalar_us / us:.1f}x cheaper than study.scalar_tick:{controller}"})
    rows.append(model_bound_row(largest, min(best[(c, 0)] for c, _ in plan), repeats=repeats))
    return rows


def model_bound_row(n: int, scalar_us: float, *, repeats: int = 2, calls: int = 200) -> dict[str, Any]:
    """The forward dynamics alone at batch size `n` (:meth:`BatchModel.forward_dynamics`, the closed form and the
    Cholesky solve, on random states of the paper's robot) as CPU per robot-tick: one call's cost per sample
    times the RK4 evaluations a tick takes (four per physics step) at the default rate. What the batched tick
    cannot go below, so `scalar_us` [us] over it bounds the ratio of the batched tick to the scalar one."""
    rate = SampleConfig().control_rate
    physics_hz = plant_physics_rate_hz(PlantKind.MODEL, rate, InProcessLoop.physics_rate_hz)
    evaluations = 4 * substeps(1.0 / rate, 1.0 / physics_hz)
    model = BatchModel([Model(PAPER)] * n)
    rng = np.random.default_rng(0)
    q_r, nu, tau = rng.uniform(-1.0, 1.0, (n, 3)), rng.normal(0.0, 0.3, (n, 5)), rng.normal(0.0, 1.0, (n, 5))
    model.forward_dynamics(q_r, nu, tau)  # numba's first call
    per_call = math.inf
    for _ in range(max(1, int(repeats))):
        start = time.process_time()
        for _ in range(calls):
            model.forward_dynamics(q_r, nu, tau)
        per_call = min(per_call, (time.process_time() - start) / calls)
    us = per_call / n * 1e6 * evaluations
    return {"name": f"study.batched_model.N{n}", "value": us, "unit": "us CPU/robot-tick",
            "detail": f"BatchModel.forward_dynamics of {n} samples, {per_call / n * 1e9:.0f} ns per sample a call, "
                      f"{evaluations} calls a tick (RK4 at {physics_hz:g} Hz, {rate:g} Hz control): the floor of the "
                      f"batched tick, which bounds its ratio to the scalar tick at {scalar_us / us:.0f}x"}
