"""rclpy shell ``container``: several nodes of the graph in one process, on one executor.

The single-process composition mode of ``mm run --compose``, ROS 2's component container for these
Python nodes. The nodes are the same classes their own executables run, with the same names,
parameters (``--ros-args --params-file FILE``), topics and QoS; only the transport changes: one
process, one DDS participant, Fast DDS's intra-process delivery, and one rclpy C++
``EventsExecutor`` dispatching every callback on one thread, so a lockstep tick costs no process
switch (figures: ``mm bench``).

    container --nodes recorder,trajectory_generator,platform_controller,arm_controller,bridge \\
        --ros-args --params-file params.yaml

End of the run. A container that hosts the bridge ends when the bridge has stepped its
``duration_s`` (as the bridge's own process does); one that hosts the recorder with ``exit_at_run_end``
but not the bridge, when its recorder holds every tick of the bridge's last report (a launch's end of
the run). If it hosts both the bridge and the recorder, it first spins
until the recorder holds every per-tick message of every published tick (at most
:data:`DRAIN_TIMEOUT_S` of wall time), then finalizes the bag and exits 0. SIGINT and SIGTERM stop
it at any time: the executor stops between two callbacks, a hosted recorder takes what DDS has
already delivered to it (until nothing new comes for :data:`QUIET_S`, at most
:data:`QUIESCE_TIMEOUT_S`; a second signal cuts this short), every node is destroyed in reverse
start order (the recorder, started first, last: its bag is finalized with everything it took), exit 0.
The signals are handled in Python (:mod:`mm_description.nodes.process`), not by rclpy nor by the
EventsExecutor: each of those shuts the context down under the running executor, which lost whole topics
from the recorder's bag (tests/test_recorder_node.py).

Exit status: 0 done or stopped; 2 a bad argument or parameter (the message names it).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from collections.abc import Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from mm_bringup.graph import Controller, per_tick_topics
from mm_description.errors import MmError
from mm_description.nodes.process import StopSignals, spin_until

#: The class behind each node name ("module:Class"), imported only when hosted.
NODE_CLASSES = {
    "bridge": "mm_sim.nodes.bridge:Bridge",
    "trajectory_generator": "mm_control.nodes.trajectory_generator:TrajectoryGeneratorNode",
    "platform_controller": "mm_control.nodes.platform_controller:PlatformControllerNode",
    "arm_controller": "mm_control.nodes.arm_controller:ArmControllerNode",
    "computed_torque_controller": "mm_control.nodes.computed_torque_controller:ComputedTorqueControllerNode",
    "recorder": "mm_bringup.nodes.recorder:Recorder",
}
#: Wall seconds the recorder gets, after the bridge's last tick, to take every message of the run.
DRAIN_TIMEOUT_S = 10.0
#: Wall seconds without a new message after which the recorder is deemed to have taken everything.
QUIET_S = 0.05
#: Wall seconds the recorder gets at the end (or after a signal) to take what DDS has delivered.
QUIESCE_TIMEOUT_S = 2.0


def parse_nodes(text: str) -> list[str]:
    """``a,b,c`` → node names, each known (NODE_CLASSES) and given once. Raises ValueError naming the bad one."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError(f"--nodes: empty; allowed: a comma-separated list of {sorted(NODE_CLASSES)}")
    for name in names:
        if name not in NODE_CLASSES:
            raise ValueError(f"--nodes: unknown node {name!r}; allowed: {sorted(NODE_CLASSES)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--nodes: a node is listed twice in {names}")
    return names


def make_node(name: str) -> Node:
    """An instance of the class that node `name`'s own executable runs."""
    module, cls = NODE_CLASSES[name].split(":")
    return getattr(importlib.import_module(module), cls)()


class Container:
    """The hosted nodes, in start order, on one EventsExecutor; `signals.stop` completes on SIGINT/SIGTERM."""

    def __init__(self) -> None:
        self.nodes: dict[str, Node] = {}
        self.executor = EventsExecutor()
        # Installed after the executor is constructed (mm_description.nodes.process): `signals.stop` completes
        # on the first SIGINT/SIGTERM, `signals.abort` on a second one (no more waiting for the recorder).
        self.signals = StopSignals().install()

    def add(self, name: str) -> None:
        """Construct node `name` (its parameters come from the process's --ros-args) and add it."""
        node = make_node(name)
        self.nodes[name] = node
        self.executor.add_node(node)

    def spin_until(self, done: Future) -> bool:
        """Dispatch callbacks until `done` or `signals.stop` completes; True if `done`."""
        spin_until(self.executor, next(iter(self.nodes.values()), None), [done, self.signals.stop])
        return done.done()

    def run(self) -> None:
        """Spin until the hosted bridge is done (or, without a bridge, until stopped); then let a hosted
        recorder take every message of the run and whatever DDS has delivered to it."""
        bridge, recorder = self.nodes.get("bridge"), self.nodes.get("recorder")
        done = self.signals.stop if bridge is None else bridge.finished  # type: ignore[attr-defined]
        if bridge is None and recorder is not None and recorder.config.exit_at_run_end:  # type: ignore[attr-defined]
            done = recorder.finished  # type: ignore[attr-defined]
        finished = self.spin_until(done)
        if recorder is None:
            return
        if finished and bridge is not None:
            self._wait_for_ticks(recorder, ticks=int(bridge.sim.k),  # type: ignore[attr-defined]
                                 published=dict(bridge.published))  # type: ignore[attr-defined]
        self._quiesce(recorder)

    def _wait_for_ticks(self, recorder: Node, *, ticks: int, published: dict[str, int] | None = None) -> None:
        """Spin until `recorder` holds `ticks` messages of every per-tick topic of the hosted graph (of a topic in
        `published`, the bridge's count: fewer in real time)."""
        controller = (Controller.COMPUTED_TORQUE if "computed_torque_controller" in self.nodes
                      else Controller.DECENTRALIZED)
        realtime = self.nodes["bridge"].cfg.mode.value == "realtime"  # type: ignore[attr-defined]
        expected = per_tick_topics(controller, realtime=realtime)
        want = {t: (published or {}).get(t, ticks) for t in expected}
        deadline = time.monotonic() + DRAIN_TIMEOUT_S
        while not self.signals.stop.done() and time.monotonic() < deadline:
            counts = recorder.counts  # type: ignore[attr-defined]
            if all(counts.get(t, 0) >= want[t] for t in expected):
                return
            self.executor.spin_until_future_complete(self.signals.stop, timeout_sec=0.01)
        counts = recorder.counts  # type: ignore[attr-defined]
        short = {t: f"{counts.get(t, 0)} of {want[t]}" for t in expected if counts.get(t, 0) < want[t]}
        if short:
            recorder.get_logger().warning(f"the bag misses messages of {short}")

    def _quiesce(self, recorder: Node) -> None:
        """Spin until `recorder` takes nothing new for QUIET_S (at most QUIESCE_TIMEOUT_S, or until a second
        signal): the messages DDS delivered before the end, such as the nodes' last /diagnostics."""
        deadline = time.monotonic() + QUIESCE_TIMEOUT_S
        before = -1
        while not self.signals.abort.done() and time.monotonic() < deadline:
            total = sum(recorder.counts.values())  # type: ignore[attr-defined]
            if total == before:
                return
            before = total
            self.executor.spin_until_future_complete(self.signals.abort, timeout_sec=QUIET_S)

    def close(self) -> None:
        """Destroy every node, last started first (the recorder finalizes its bag last)."""
        self.executor.shutdown()
        for node in reversed(list(self.nodes.values())):
            node.destroy_node()
        self.signals.restore()


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``container``: host the ``--nodes`` until the run ends or a signal stops it."""
    argv = list(sys.argv if args is None else args)
    prog = os.path.basename(argv[0]) if argv else "container"
    user_args = rclpy.utilities.remove_ros_args(argv)[1:]
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", required=True, help=f"comma-separated, in start order; of {sorted(NODE_CLASSES)}")
    try:
        names = parse_nodes(parser.parse_args(user_args).nodes)
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    container = Container()
    code = 0
    try:
        for name in names:
            container.add(name)
        container.run()
    except (MmError, ParameterException) as exc:  # a bad parameter of a hosted node: say which
        print(f"{prog}: invalid parameter: {exc}", file=sys.stderr)
        code = 2
    finally:
        container.close()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
