"""`mm run --without NODE`: one of our nodes left out, a node of the user's serving its topics instead.

The user's node is the example of examples/mm_example_controller (a PD law on the arm's joints, written
against ROS message types only), started by the test on the run's ROS domain; the run waits for it and
runs the same lockstep, recording and analysis. A name that cannot be left out exits 2 before any node
starts, listing the names that can.
"""

from __future__ import annotations

import numpy as np
import pytest

from mm_bringup.testing import stamp_ns
from mm_description import topics as T
from mm_example_controller.pd import pd_torque
from mm_sim.bridge_config import BridgeConfig

DURATION_S = 1.0
TICKS = round(DURATION_S * BridgeConfig.control_rate_hz)
#: The example node's default gains (its kp and kd parameters).
KP, KD = [20.0, 20.0, 10.0], [0.5, 0.5, 0.3]


def test_a_users_arm_controller_drives_the_arm_of_a_lockstep_run_in_place_of_ours(
        node_processes, mm_run) -> None:  # noqa: ANN001
    node_processes.start("pd_arm_controller", params=())
    run = mm_run("--without", "arm_controller", "--duration", str(DURATION_S))
    node_processes.assert_clean_exit()
    run.assert_ok()
    assert run.counts[T.CLOCK.name] == run.counts[T.ARM_EFFORT.name] == TICKS, run.counts
    assert not (run.out / "logs" / "arm_controller.log").exists()  # ours was not started
    # Every recorded command is the PD torque of the state and reference of its own tick: the example's.
    states = {stamp_ns(m): m for m in run.messages(T.JOINT_STATES.name)}
    references = {stamp_ns(m): m.points[0] for m in run.messages(T.REFERENCE_ARM.name)}
    efforts = run.messages(T.ARM_EFFORT.name)
    assert sorted(stamp_ns(m) for m in efforts) == sorted(states)
    for msg in efforts:
        state, ref = states[stamp_ns(msg)], references[stamp_ns(msg)]
        assert list(msg.name) == list(T.ARM_JOINTS)
        np.testing.assert_allclose(msg.effort, pd_torque(state.position[2:], state.velocity[2:], ref.positions,
                                                         ref.velocities, KP, KD), rtol=1e-12, atol=1e-12)
    # Analysed as any run, and labelled: metrics.json says whose arm law it was.
    assert run.info["without"] == run.metrics["without"] == "arm_controller"
    assert run.metrics["ticks"] == TICKS
    assert all(np.isfinite(run.metrics["rmse_true"][k]) for k in ("q1_deg", "q2_deg", "q3_deg")), run.metrics


PAPER_NODES = ("platform_controller", "arm_controller", "trajectory_generator")
BASELINE_NODES = ("computed_torque_controller", "trajectory_generator")


@pytest.mark.parametrize(("args", "allowed"), [
    (("--without", "bogus"), PAPER_NODES), (("--without", "bridge"), PAPER_NODES),
    (("--without", "arm_controller", "--controller", "computed_torque"), BASELINE_NODES)],
    ids=["bogus", "bridge", "not-in-this-graph"])
def test_a_node_that_cannot_be_left_out_exits_2_naming_those_that_can(
        args: tuple[str, ...], allowed: tuple[str, ...], mm_run) -> None:  # noqa: ANN001
    run = mm_run(*args)
    assert run.returncode == 2, run.output
    assert "--without" in run.output and args[1] in run.output, run.output
    allowed_text = run.output.split("allowed: ", 1)[1]
    for name in allowed:
        assert name in allowed_text, run.output
    assert not run.out.exists()  # nothing was started


def test_a_parameter_of_the_node_left_out_exits_2(mm_run) -> None:  # noqa: ANN001
    run = mm_run("--without", "arm_controller", "--param", "arm_controller.K:=[1.0, 1.0, 1.0]")
    assert run.returncode == 2, run.output
    assert "arm_controller.K" in run.output and "left out" in run.output, run.output
    assert not run.out.exists()
