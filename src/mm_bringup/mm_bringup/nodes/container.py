"""rclpy shell ``container``: several nodes of the graph in one process, on one executor.

The single-process composition mode of ``mm run --compose``, ROS 2's component container for these
Python nodes. The nodes are the same classes their own executables run, with the same names,
parameters (``--ros-args --params-file FILE``), topics and QoS; only the transport changes: one
process, one DDS participant, Fast DDS's intra-process delivery, and one rclpy C++
``EventsExecutor`` dispatching every callback on one thread, so a lockstep tick costs no process
switch (figures: ``mm bench``).

    container --controller NAME --nodes recorder,trajectory_generator,<its nodes>,bridge \\
        --ros-args --params-file params.yaml

A controller's nodes (``--controller``, a registered one: mm_control.registry) are hosted by
:class:`mm_control.nodes.controller_node.ControllerHost`.

End of the run. A container that hosts the bridge ends when the bridge has stepped its
``duration_s`` (as the bridge's own process does); one that hosts the recorder with ``exit_at_run_end``
but not the bridge, when its recorder holds every tick of the bridge's last report (a launch's end of
the run). If it hosts both the bridge and the recorder, it first spins
until the recorder holds every per-tick message of every published tick (while its counts grow: the
recorder's ``RUN_END_IDLE_S``), then finalizes the bag and exits 0. SIGINT and SIGTERM stop
it at any time: the executor stops between two callbacks, a hosted recorder takes what DDS has
already delivered to it (:class:`mm_description.runtime.process.Host`), every node is destroyed in reverse
start order (the recorder, started first, last: its bag is finalized with everything it took), exit 0.
The hosting is :func:`mm_description.runtime.process.host`, which the recorder's own process runs too; the
nodes take part through the interface of :mod:`mm_description.runtime.hosted` (the bridge a ``RunClock``, the
recorder a ``RunRecorder``). The signals are handled in Python, not by rclpy nor by the
EventsExecutor: each of those shuts the context down under the running executor, which lost whole topics
from the recorder's bag (tests/test_recorder_node.py).

Exit status: 0 done or stopped; 2 a bad argument or parameter (the message names it).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.node import Node

from mm_description.errors import ConfigError
from mm_description.runtime.process import host

#: The class behind each node name outside the controllers ("module:Class"), imported only when hosted.
NODE_CLASSES = {
    "bridge": "mm_sim.nodes.bridge:Bridge",
    "trajectory_generator": "mm_control.nodes.trajectory_generator:TrajectoryGeneratorNode",
    "recorder": "mm_bringup.nodes.recorder:Recorder",
}


def known_nodes(controller: str | None) -> list[str]:
    """The nodes a container may host: :data:`NODE_CLASSES` and the nodes of `controller`."""
    from mm_control.registry import get  # noqa: PLC0415

    return sorted({*NODE_CLASSES, *(get(controller).node_names if controller else ())})


def parse_nodes(text: str, controller: str | None = None) -> list[str]:
    """``a,b,c`` → node names, each known (:func:`known_nodes`) and given once. Raises ValueError naming the bad one."""
    known = known_nodes(controller)
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError(f"--nodes: empty; allowed: a comma-separated list of {known}")
    for name in names:
        if name not in known:
            raise ValueError(f"--nodes: unknown node {name!r}; allowed: {known}"
                             + ("" if controller else " (a controller's nodes with --controller NAME)"))
    if len(set(names)) != len(names):
        raise ValueError(f"--nodes: a node is listed twice in {names}")
    return names


def node_class(name: str, controller: str | None = None) -> Callable[[], Node]:
    """What node `name`'s own executable runs: its class, or the controller host of `controller`'s node."""
    if name not in NODE_CLASSES:
        from mm_control.nodes.controller_node import ControllerHost  # noqa: PLC0415

        return lambda: ControllerHost(str(controller), name)
    module, cls = NODE_CLASSES[name].split(":")
    return getattr(importlib.import_module(module), cls)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``container``: host the ``--nodes`` until the run ends or a signal stops it."""
    argv = list(sys.argv if args is None else args)
    prog = os.path.basename(argv[0]) if argv else "container"
    user_args = rclpy.utilities.remove_ros_args(argv)[1:]
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", required=True, help=f"comma-separated, in start order; of {sorted(NODE_CLASSES)} "
                        "and the controller's nodes")
    parser.add_argument("--controller", help="the registered controller whose nodes are hosted")
    parsed = parser.parse_args(user_args)
    try:
        names = parse_nodes(parsed.nodes, parsed.controller)
    except (ValueError, ConfigError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    return host([node_class(name, parsed.controller) for name in names], argv, prog=prog)


if __name__ == "__main__":
    sys.exit(main())
