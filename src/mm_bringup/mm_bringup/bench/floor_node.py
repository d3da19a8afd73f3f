"""The graph's floor: the lockstep chain of `mm run` with nodes that do no work.

bridge -> trajectory generator -> platform controller -> arm controller -> bridge, recorder beside: the
same nodes, the same topics, message types and QoS (:mod:`mm_description.topics`,
:func:`mm_description.runtime.qos.contract_qos`), the same subscriptions per node (``use_sim_time`` on
every node but the bridge, so each has its /clock TimeSource), each node on an EventsExecutor
(:mod:`mm_description.runtime.process`). A node publishes its outputs, stamped t_k, as soon as it holds
every input of tick k; no model, no law, no plant, no bag. The bridge's wall time per tick is the
cost of the messages alone: the floor under the ``graph`` rows.

    python -m mm_bringup.bench.floor_node ROLE --ticks N --rate HZ   one node (ROLE of :data:`ROLES`)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

#: The chain's nodes, in start order (the bridge last: it waits for the others' subscriptions).
ROLES = ("recorder", "trajectory_generator", "platform_controller", "arm_controller", "bridge")
#: Wall seconds after discovery before the first tick (matching follows discovery by a little).
GRACE_S = 1.0
#: Wall seconds without a completed tick after which the floor run fails.
STALL_S = 20.0
#: Wall seconds after which the bridge sends tick 0 again while no node has answered it: the topics are
#: volatile, so a reader that matches the bridge's writer only after tick 0 went out never gets it (the real
#: graph waits for its nodes' matched-writer reports instead; the floor has none). A node that has answered
#: tick 0 answers a repeated one again, so the repeat reaches a reader that missed any node's tick 0; the
#: bridge takes the commands of a tick once.
RESEND_S = 1.0


def _topics():  # noqa: ANN202 - the contract's topics used by the chain, imported late (rclpy-free caller)
    from mm_description import topics as T

    return T


def inputs(role: str) -> tuple[str, ...]:
    """Topic names node `role` subscribes, as its real counterpart does (recorder: every per-tick topic)."""
    T = _topics()
    state = (T.ODOM.name, T.JOINT_STATES.name)
    return {
        "bridge": (T.WHEEL_EFFORT.name, T.ARM_EFFORT.name),
        "trajectory_generator": (T.CLOCK.name,),
        "platform_controller": (*state, T.REFERENCE_PLATFORM.name, T.REFERENCE_ARM.name),
        "arm_controller": (*state, T.REFERENCE_ARM.name, T.PLATFORM_DESIRED_VELOCITY.name),
        "recorder": tuple(t.name for t in T.ALL if t not in (T.DIAGNOSTICS, T.ROBOT_DESCRIPTION)),
    }[role]


def outputs(role: str) -> tuple[str, ...]:
    """Topic names node `role` publishes once per tick."""
    T = _topics()
    return {
        "bridge": (T.CLOCK.name, T.JOINT_STATES.name, T.ODOM.name, T.GROUND_TRUTH_ODOM.name,
                   T.GROUND_TRUTH_JOINT_STATES.name),
        "trajectory_generator": (T.REFERENCE_END_EFFECTOR.name, T.REFERENCE_PLATFORM.name, T.REFERENCE_ARM.name),
        "platform_controller": (T.PLATFORM_DESIRED_VELOCITY.name, T.WHEEL_EFFORT.name),
        "arm_controller": (T.ARM_EFFORT.name,),
        "recorder": (),
    }[role]


def _message(topic_name: str):  # noqa: ANN202
    """A message of the topic's type, filled as the real node fills it (names, one trajectory point)."""
    import importlib

    from mm_description import topics as T

    topic = next(t for t in T.ALL if t.name == topic_name)
    package, namespace, name = topic.type.split("/")
    msg = getattr(importlib.import_module(f"{package}.{namespace}"), name)()
    if topic.type == "sensor_msgs/msg/JointState":
        names = ([*T.WHEEL_JOINTS, *T.ARM_JOINTS] if topic in (T.JOINT_STATES, T.GROUND_TRUTH_JOINT_STATES)
                 else list(T.WHEEL_JOINTS if topic is T.WHEEL_EFFORT else T.ARM_JOINTS))
        msg.name = names
        msg.position = [0.0] * len(names) if topic is not T.WHEEL_EFFORT and topic is not T.ARM_EFFORT else []
        msg.velocity = list(msg.position)
        msg.effort = [0.0] * len(names)
    elif topic.type == "nav_msgs/msg/Odometry":
        msg.header.frame_id, msg.child_frame_id = T.ODOM_FRAME, T.BASE_FRAME
    elif topic.type == "trajectory_msgs/msg/MultiDOFJointTrajectory":
        from geometry_msgs.msg import Transform, Twist
        from trajectory_msgs.msg import MultiDOFJointTrajectoryPoint

        msg.joint_names = [T.PLATFORM_JOINT]
        msg.points = [MultiDOFJointTrajectoryPoint(transforms=[Transform()], velocities=[Twist()],
                                                   accelerations=[Twist()])]
    elif topic.type == "trajectory_msgs/msg/JointTrajectory":
        from trajectory_msgs.msg import JointTrajectoryPoint

        msg.joint_names = list(T.ARM_JOINTS)
        msg.points = [JointTrajectoryPoint(positions=[0.0] * 3, velocities=[0.0] * 3, accelerations=[0.0] * 3)]
    return msg


def make_node(role: str, *, ticks: int, rate_hz: float):  # noqa: ANN201
    """The floor node `role`: publishes its outputs for tick k once every input of tick k is in.

    The bridge starts tick 0 when the graph holds every other node's subscriptions and publishers (plus
    :data:`GRACE_S`), sends it again every :data:`RESEND_S` until it is answered, publishes tick k+1 from the
    callback that completes tick k, and completes ``finished`` after `ticks` ticks; ``us_per_tick`` is then its
    wall time per tick [us]."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from mm_description import topics as T
    from mm_description.runtime.qos import contract_qos
    from mm_description.runtime.stamps import set_stamp, stamp_to_ns

    def _time(msg):  # noqa: ANN001, ANN202 - the tick stamp: Clock's clock, every other message's header stamp
        return msg.clock if hasattr(msg, "clock") else msg.header.stamp

    by_name = {t.name: t for t in T.ALL}
    overrides = [] if role == "bridge" else [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
    node = Node(f"floor_{role}", parameter_overrides=overrides)
    pubs = [(node.create_publisher(type(_message(name)), name, contract_qos(by_name[name])), _message(name))
            for name in outputs(role)]
    want = inputs(role)
    latest: dict[str, int] = {}
    node.finished = Future()  # type: ignore[attr-defined]
    node.us_per_tick = float("nan")  # type: ignore[attr-defined]
    state = {"done_stamp": -1, "k": 0, "t0": 0.0, "last": time.monotonic()}
    period_ns = round(1e9 / rate_hz)

    def publish(ns: int) -> None:
        for pub, msg in pubs:
            set_stamp(_time(msg), ns)
            pub.publish(msg)

    def on_input(name: str):  # noqa: ANN202
        def callback(msg) -> None:  # noqa: ANN001
            if role == "recorder":
                latest[name] = latest.get(name, 0) + 1  # raw bytes: counted, as the recorder would write them
                return
            ns = stamp_to_ns(_time(msg))
            latest[name] = max(ns, latest.get(name, -1))  # a late repeat of tick 0 does not hide a newer tick
            if role != "bridge" and ns == state["done_stamp"] == 0 and all(latest.get(t) == 0 for t in want):
                publish(0)  # the bridge sent tick 0 again (RESEND_S): so does every node after it
                return
            if ns <= state["done_stamp"] or any(latest.get(t) != ns for t in want):
                return
            state["done_stamp"] = ns
            if role != "bridge":
                publish(ns)
                return
            state["k"] += 1
            state["last"] = time.monotonic()
            if state["k"] >= ticks:
                node.us_per_tick = (time.perf_counter() - state["t0"]) / ticks * 1e6  # type: ignore[attr-defined]
                node.finished.set_result(True)  # type: ignore[attr-defined]
            else:
                publish(state["k"] * period_ns)
        return callback

    raw = role == "recorder"
    for name in want:
        node.create_subscription(type(_message(name)), name, on_input(name), contract_qos(by_name[name]), raw=raw)

    if role == "bridge":
        expected = _expected_endpoints()

        def start() -> None:
            if state["t0"] == 0.0:
                ready = all(node.count_subscribers(n) >= s and node.count_publishers(n) >= p
                            for n, (p, s) in expected.items())
                if not ready:
                    state["ready_at"] = None
                    return
                if state.get("ready_at") is None:
                    state["ready_at"] = time.monotonic()
                if time.monotonic() - state["ready_at"] < GRACE_S:
                    return
                state["t0"] = time.perf_counter()
                state["last"] = state["sent"] = time.monotonic()
                publish(0)
            elif state["k"] == 0 and time.monotonic() - state["sent"] > RESEND_S:
                state["t0"] = time.perf_counter()  # the chain's first tick starts with the tick 0 that arrives
                state["sent"] = time.monotonic()
                publish(0)
            elif not node.finished.done() and time.monotonic() - state["last"] > STALL_S:  # type: ignore[attr-defined]
                node.finished.set_exception(RuntimeError(  # type: ignore[attr-defined]
                    f"floor chain stalled at tick {state['k']} of {ticks} (no commands for {STALL_S:g} s)"))

        node.create_timer(0.01, start, clock=_wall_clock())
    return node


def _wall_clock():  # noqa: ANN202
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def _expected_endpoints() -> dict[str, tuple[int, int]]:
    """Per topic of the chain: (publishers, subscriptions) the graph holds once every floor node is up
    (the /clock TimeSource of each of the four sim-time nodes included)."""
    T = _topics()
    out: dict[str, tuple[int, int]] = {}
    for role in ROLES:
        for name in outputs(role):
            p, s = out.get(name, (0, 0))
            out[name] = (p + 1, s)
        for name in inputs(role):
            p, s = out.get(name, (0, 0))
            out[name] = (p, s + 1)
    p, s = out[T.CLOCK.name]
    out[T.CLOCK.name] = (p, s + sum(1 for r in ROLES if r != "bridge"))
    return out


def run_floor(ticks: int, rate_hz: float, *, composed: bool, timeout_s: float = 600.0) -> float:
    """Wall time per tick [us] of the floor chain: one process per node (as `mm run`), or, `composed`, the five
    nodes in one process on one EventsExecutor (as `mm run --compose`). Each node process is a fresh one."""
    roles = ("composed",) if composed else ROLES
    procs = {role: subprocess.Popen([sys.executable, "-m", "mm_bringup.bench.floor_node", role, "--ticks", str(ticks),
                                     "--rate", f"{rate_hz:g}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True)
             for role in roles}
    last = procs["composed" if composed else "bridge"]
    try:
        out, err = last.communicate(timeout=timeout_s)
        if last.returncode != 0:
            raise RuntimeError(f"floor chain failed ({last.returncode}): {err[-2000:]}")
        return float(json.loads(out.strip().splitlines()[-1])["us_per_tick"])
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.terminate()
        for proc in procs.values():
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()


def main(argv: list[str] | None = None) -> int:
    """One floor node in this process (or all five, ``composed``) until the bridge has run its ticks; the
    other node processes until SIGTERM. The bridge's process prints ``{"us_per_tick": ...}``."""
    parser = argparse.ArgumentParser(prog="python -m mm_bringup.bench.floor_node")
    parser.add_argument("role", choices=(*ROLES, "composed"))
    parser.add_argument("--ticks", type=int, default=1000)
    parser.add_argument("--rate", type=float, required=True)
    args = parser.parse_args(argv)
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from mm_description.runtime.process import StopSignals, spin_until

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        executor = EventsExecutor()
        signals = StopSignals().install()
        nodes = {role: make_node(role, ticks=args.ticks, rate_hz=args.rate)
                 for role in (ROLES if args.role == "composed" else (args.role,))}
        for node in nodes.values():
            executor.add_node(node)
        bridge = nodes.get("bridge")
        first = next(iter(nodes.values()))
        spin_until(executor, first, [signals.stop] + ([] if bridge is None else [bridge.finished]))
        if bridge is not None:
            bridge.finished.result()  # raises a stall
            print(json.dumps({"us_per_tick": bridge.us_per_tick}), flush=True)
        executor.shutdown()
        for node in nodes.values():
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
