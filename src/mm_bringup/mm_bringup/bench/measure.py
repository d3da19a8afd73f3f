"""`mm bench`'s measurements without ROS: the bare plants, the in-process loop, the laws."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def _time_ticks(step: Callable[[], None], ticks: int) -> float:
    """Wall seconds of `ticks` calls of `step`."""
    t0 = time.perf_counter()
    for _ in range(ticks):
        step()
    return time.perf_counter() - t0




def bench_physics(rate_hz: float, ticks: int, *, plant: str = "pybullet", physics_rate_hz: float | None = None
                  ) -> tuple[float, float]:
    """(us per control tick, RTF) of the bare `plant` (``pybullet`` or ``model``) at control rate `rate_hz` [Hz]
    and physics rate `physics_rate_hz` [Hz] (None: the bridge's default for that plant), with constant torques:
    the wheels driven, the arm held against gravity."""
    from mm_sim.config import load_preset
    from mm_sim.plant import PlantKind
    from mm_sim.plant import physics_rate_hz as plant_physics_rate_hz
    from mm_sim.sim import make_plant

    from mm_description.dynamics import Model

    hw = load_preset("paper")
    if physics_rate_hz is None:
        physics_rate_hz = plant_physics_rate_hz(PlantKind(plant), rate_hz)
    p = make_plant(PlantKind(plant), hw, physics_dt=1.0 / physics_rate_hz)
    try:
        q0 = np.array([0.0, 0.0, 0.0, 0.3, 0.5, 0.5])
        p.reset(q0)
        # The arm held against gravity (G2 at q0): it stays near q0 as in a tracking run. Arbitrary constant arm
        # torques drive it into a joint limit, where the contact solver costs about twice as much per step.
        arm = Model(hw.robot, armature=hw.actuators.armature).terms(q0, np.zeros(6)).G_bar[2:]
        wheels, dt = np.array([0.2, 0.15]), 1.0 / rate_hz
        wall = _time_ticks(lambda: p.step(wheels, arm, dt), ticks)
    finally:
        p.close()
    return wall / ticks * 1e6, ticks * dt / wall


def bench_inprocess(rate_hz: float, ticks: int, *, plant: str = "pybullet", physics_rate_hz: float | None = None
                    ) -> tuple[float, float]:
    """(us per control tick, RTF) of the in-process closed loop at `rate_hz` [Hz] on `plant` at `physics_rate_hz`."""
    from mm_bringup.orchestration.inprocess import InProcessLoop

    rates = {} if physics_rate_hz is None else {"physics_rate_hz": physics_rate_hz}  # None: the bridge's default
    loop = InProcessLoop(control_rate_hz=rate_hz, plant=plant, **rates)
    try:
        wall = _time_ticks(loop.step, ticks)
    finally:
        loop.close()
    return wall / ticks * 1e6, ticks / rate_hz / wall


def bench_laws(ticks: int) -> dict[str, list[float]]:
    """Per-tick cost [us] of each law, on the inputs of `ticks` ticks of an in-process run at the default rate.

    The parts of the paper's law: ``kinematic`` eq. 17 (with the Kanayama errors, eq. 15-16); ``model`` the
    reduced model M_bar, C_bar, G_bar at the measured state (Pinocchio, :meth:`Model.terms_nu`, as the
    controllers call it); ``platform`` eq. 20-25 given the model terms; ``arm`` eq. 22, 28-32 given the terms;
    ``reference`` the trajectory bloc (IK). Then one tick of every registered controller, all its nodes in
    process (:meth:`ControllerSpec.compose`, model included), under its registered name.
    """
    from mm_bringup.orchestration.inprocess import InProcessLoop
    from mm_control.arm import arm_errors, arm_torque
    from mm_control.decentralized import paper_gains
    from mm_control.platform import kinematic_control, platform_torque
    from mm_control.registry import DEFAULT, controllers, get, load_controller_gains

    loop = InProcessLoop(controller=DEFAULT)
    model = loop.controller_model
    params = model.params
    g = paper_gains(load_controller_gains(get(DEFAULT)))
    laws = {name: spec.compose(model, load_controller_gains(spec)) for name, spec in controllers().items()}
    out: dict[str, list[float]] = {k: [] for k in ("reference", "kinematic", "model", "platform", "arm", *laws)}
    clock = time.perf_counter_ns
    try:
        for _ in range(ticks):
            x = loop.inputs()
            q, nu, V = x.q, x.nu, x.nu[:2]
            t0 = clock()
            command = kinematic_control(q[:3], V, x.platform_ref, g.kinematic, d=params.d)
            t1 = clock()
            terms = model.terms_nu(q, nu)
            t2 = clock()
            errs = arm_errors(q[3:], nu[2:], x.arm_ref, g.arm.K)
            platform_torque(terms, V=V, V_des=command.V_des, V_des_dot=command.V_des_dot, arm_errors=errs,
                            arm_ref=x.arm_ref, K=g.arm.K, K_dv=g.platform.K_dv, params=params)
            t3 = clock()
            arm_torque(terms, V_des=command.V_des, V_des_dot=command.V_des_dot, errors=errs, arm_ref=x.arm_ref,
                       K=g.arm.K, K_dr=g.arm.K_dr)
            t4 = clock()
            t_ref = loop.traj.reference(min(x.t, loop.traj.duration))
            t5 = clock()
            del t_ref
            out["kinematic"].append((t1 - t0) * 1e-3)
            out["model"].append((t2 - t1) * 1e-3)
            out["platform"].append((t3 - t2) * 1e-3)
            out["arm"].append((t4 - t3) * 1e-3)
            out["reference"].append((t5 - t4) * 1e-3)
            applied = None
            for name, law in laws.items():
                t6 = clock()
                o = law.step(x.t, q, nu, x.platform_ref, x.arm_ref)
                out[name].append((clock() - t6) * 1e-3)
                if name == DEFAULT:
                    applied = o
            assert applied is not None
            loop.sim.advance(np.asarray(applied.tau_v, dtype=float), np.asarray(applied.tau_r, dtype=float))
    finally:
        loop.close()
    return out


def percentiles(samples: list[float]) -> tuple[float, float]:
    """(median, p99) of `samples`."""
    a = np.asarray(samples, dtype=float)
    return float(np.median(a)), float(np.percentile(a, 99.0))


