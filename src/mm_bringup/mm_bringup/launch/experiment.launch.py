"""The paper's experiment for a full ROS 2 Jazzy install: the graph `mm run` starts, with its parameters.

    ros2 launch mm_bringup experiment.launch.py controller:=computed_torque hardware:=ideal

Arguments: see ARGUMENTS (``ros2 launch mm_bringup experiment.launch.py --show-args``); they are
validated by :func:`mm_bringup.orchestration.launch_args.plan` before any node starts (an unknown value fails the
launch with a message listing the allowed ones). Gains, initial state and duration are those of
`mm run` (mm_control's ``config/gains.yaml``; the trajectory's length when ``duration_s`` is 0).

End and failure (docs/graph.md, "ros2 launch"): the bridge exits 0 once it has stepped the run, the
recorder once its bag holds every tick of it (``exit_at_run_end``), finalized; both exits (the bridge's
alone when ``record`` is false) end the run. The bag is then checked as `mm run` checks it
(:func:`mm_bringup.orchestration.launch_args.end_of_run`: counts per tick, lost messages, a second writer on a topic,
the real-time verdict, a divergence): the launch shuts down, exit status 0 ("run complete"), or 1 naming each
failure. Any node that exits otherwise fails the launch: the node and its exit code are logged, the launch
shuts down and exits 1. Each node gets the graph's Fast DDS profile unless the environment names one
(:mod:`mm_description.runtime.dds`). With
``record`` on, the bridge's first tick waits for the recorder (``wait_for_recorder``), so a recorder
that cannot record stops the launch before it.
Without a ROS install, use `mm run`.
"""

from __future__ import annotations

import os
import signal

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.events.process import ProcessExited
from launch.logging import get_logger
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from mm_bringup.orchestration.launch_args import (CONTROLLERS, DEFAULTS, HARDWARE_PRESETS, OBSERVERS, PLANTS,
                                                  REPLACEABLE, LaunchPlan, end_of_run, one_of, plan, trajectory_names)
from mm_bringup.orchestration.run_checks import BUDGET_CHOICES, FAILING_SHARE
from mm_description.runtime.dds import PROFILES_VARIABLE, dds_environment

ARGUMENTS = {
    "controller": (DEFAULTS["controller"], f"control strategy: {one_of(CONTROLLERS)}"),
    "trajectory": (DEFAULTS["trajectory"], f"trajectory name ({one_of(trajectory_names())}) or a YAML/CSV file"),
    "hardware": (DEFAULTS["hardware"], f"hardware preset of the bridge ({one_of(HARDWARE_PRESETS)}) "
                                       "or a hardware YAML file"),
    "plant": (DEFAULTS["plant"], f"physics: {one_of(PLANTS)} (pybullet: contacts; model: the exact "
                                 "constrained model)"),
    "seed": (DEFAULTS["seed"], "seed of the radio link's random generator, an integer in [0, 2147483647]"),
    "duration_s": (DEFAULTS["duration_s"], "run length [s] of sim time, at most the trajectory's; "
                                           "0 = the trajectory's duration"),
    "realtime": (DEFAULTS["realtime"], "true: the plant follows the wall clock (late commands are stale, as on "
                                       "the robot); false: lockstep, every tick waits for its commands"),
    "record": (DEFAULTS["record"], "start the MCAP recorder: true | false"),
    "bag": (DEFAULTS["bag"], "output directory of the recorder, a rosbag2 directory that must not exist "
                             "or be empty; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"),
    "without": (DEFAULTS["without"], f"one of our nodes to leave out for yours ({one_of(REPLACEABLE)}); "
                                     "'' = none (docs/extending.md)"),
    "foxglove": (DEFAULTS["foxglove"], "serve the run live to Foxglove on ws://127.0.0.1:PORT, a port in "
                                       "[1, 65535]; 0 = no live view (docs/foxglove.md)"),
    "realtime_budget": (DEFAULTS["realtime_budget"], f"{one_of(BUDGET_CHOICES)}; on: a real-time run whose "
                        f"stale-command or missed-deadline share exceeds {100 * FAILING_SHARE:g} % fails the launch; "
                        "off: its verdict is logged only (docs/reliability.md)"),
}


class NodeFailed(RuntimeError):
    """A node of the launch exited when it should not have, or with a non-zero status."""


class RunFailed(RuntimeError):
    """The run's bag failed a check of `mm run` (mm_bringup.orchestration.launch_args.end_of_run)."""


def _fail_with(error: RuntimeError):  # noqa: ANN202 - an OpaqueFunction's function
    """Shutdown alone leaves `ros2 launch` with status 0 (launch.LaunchService.run returns 1 only when an
    exception reaches its loop): the function raises `error` after the Shutdown event."""
    def fail(_context: LaunchContext) -> None:
        raise error

    return fail


def _exit_text(name: str, code: int) -> str:
    how = f" (killed by {signal.Signals(-code).name})" if code < 0 and -code in signal.valid_signals() else ""
    return f"node {name} exited with code {code}{how}"


def _on_exit(run: LaunchPlan, name: str, ended: set[str]):  # noqa: ANN202 - launch's handler signature
    """OnProcessExit handler of node `name`: the end of the run, or a failure of the launch. `ended`: the
    nodes whose exit 0 ends the run (the bridge, and the recorder when recording) that have exited so far."""
    def handle(event: ProcessExited, context: LaunchContext):  # noqa: ANN202
        code = int(event.returncode)
        if name in OBSERVERS and not context.is_shutdown:  # the live view may die; the run goes on
            get_logger("experiment").warning(f"{_exit_text(name, code)}; the run goes on without it")
            return None
        if context.is_shutdown:  # stopping (the run ended, a node died, or ctrl-c): only a bad exit counts
            if code == 0:
                return None
            raise NodeFailed(f"{_exit_text(name, code)} while the launch was stopping")
        if code == 0 and name in ("bridge", "recorder"):
            # The bridge exits once it has stepped duration_s; the recorder once its bag holds every tick.
            ended.add(name)
            if ended < ({"bridge", "recorder"} if run.record else {"bridge"}):
                return None
            ok, message = end_of_run(run)  # the checks of `mm run` on the bag
            if ok:
                get_logger("experiment").info(message)
                return [EmitEvent(event=Shutdown(reason="run complete"))]
            get_logger("experiment").error(message)
            return [EmitEvent(event=Shutdown(reason=message.splitlines()[1])),
                    OpaqueFunction(function=_fail_with(RunFailed(message)))]
        reason = f"{_exit_text(name, code)} before the end of the run"
        get_logger("experiment").error(reason)
        return [EmitEvent(event=Shutdown(reason=reason)), OpaqueFunction(function=_fail_with(NodeFailed(reason)))]

    return handle


def _typed(parameters: dict) -> dict:
    """String values kept strings: launch_ros reads a plain one as YAML (a bag named ``1`` would be an int)."""
    return {k: ParameterValue(v, value_type=str) if isinstance(v, str) else v for k, v in parameters.items()}


def _nodes(context: LaunchContext) -> list:
    run = plan({name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS})
    actions: list = []
    ended: set[str] = set()
    env = dds_environment({PROFILES_VARIABLE: os.environ.get(PROFILES_VARIABLE, "")})  # a user's profile wins
    for spec in run.nodes:
        node = Node(package=spec.package, executable=spec.executable, name=spec.name,
                    arguments=list(spec.arguments), parameters=[_typed(spec.parameters)], output="screen",
                    additional_env=dict(env))
        on_exit = OnProcessExit(target_action=node, on_exit=_on_exit(run, spec.name, ended))
        actions += [RegisterEventHandler(on_exit), node]
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()]
        + [OpaqueFunction(function=_nodes)]
    )
