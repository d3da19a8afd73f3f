"""The supervisor: the `mm run` process's own rclpy node, which watches the graph it started.

It waits until every endpoint of the contract is visible in the ROS graph and collects the nodes'
last `/diagnostics` statuses (the bridge's tick counter drives the progress bar; the recorder's
per-topic counts tell when everything published has reached the bag; the arrival of the bridge's first
and final reports times the run's loop). It does not subscribe to
`/clock`: at 500 Hz that alone would cost the supervisor a tenth of a core. It publishes nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from mm_bringup.orchestration import interrupt
from mm_bringup.orchestration.graph import Endpoint, seen
from mm_bringup.orchestration.run_checks import loop_times
from mm_description import topics as T


class Supervisor:
    """A node in the calling process plus its executor; call :meth:`close` when done."""

    def __init__(self, *, name: str = "mm_supervisor", domain_id: int | None = None) -> None:
        """`domain_id`: the run's ROS domain (default: ROS_DOMAIN_ID, as rclpy reads it). Signals stay
        Python's (no rclpy handlers): Ctrl-C reaches `mm run` as KeyboardInterrupt, which stops the nodes."""
        #: Whether this supervisor initialised rclpy (and so shuts it down in :meth:`close`).
        self.owns_rclpy = not rclpy.ok()
        if self.owns_rclpy:
            rclpy.init(args=None, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.sim_time_s = 0.0
        #: time.monotonic() [s] of the bridge's first tick and of the arrival of its final report (after its last
        #: tick); None until then. The first tick is when its first report arrived, or earlier by the final
        #: report's ``loop.wall_s`` (first to last tick) if the supervisor matched the bridge's writer late.
        self.first_tick_at: float | None = None
        self.finished_at: float | None = None
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS.name, self._on_diagnostics, 100)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.sim_time_s = max(self.sim_time_s, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        for status in msg.status:
            values = self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            if status.name == T.BRIDGE_STATUS:
                now = time.monotonic()
                self.first_tick_at = self.first_tick_at or now
                if T.FINISHED in values and self.finished_at is None:
                    self.finished_at = now
                    self.first_tick_at = loop_times(self.first_tick_at, now, values)[0]

    def recorded(self, topic: str) -> int:
        """Messages of `topic` the recorder reported as written (its last /diagnostics)."""
        try:
            return int(self.diagnostics.get("recorder", {}).get(topic, "0"))
        except ValueError:
            return 0

    def missing(self, expected: Iterable[Endpoint]) -> list[Endpoint]:
        """Endpoints of `expected` not (yet) visible in the graph (:func:`mm_bringup.orchestration.graph.seen`)."""
        out = []
        cache: dict[tuple[str, bool], set[str]] = {}
        for ep in expected:
            key = (ep.topic, ep.publisher)
            if key not in cache:
                infos = (self.node.get_publishers_info_by_topic(ep.topic) if ep.publisher
                         else self.node.get_subscriptions_info_by_topic(ep.topic))
                cache[key] = {info.node_name for info in infos}
            if not seen(ep, cache[key]):
                out.append(ep)
        return out

    def spin_until(self, done: Callable[[], bool], *, timeout_s: float, period_s: float = 0.05,
                   on_tick: Callable[[], None] | None = None) -> bool:
        """Spin until `done()` or `timeout_s` of wall time; return whether `done()` became true. A stop asked by a
        signal (:mod:`mm_bringup.orchestration.interrupt`) raises KeyboardInterrupt, whichever exception rclpy
        turned it into."""
        deadline = time.monotonic() + timeout_s
        try:
            while True:
                if done():  # e.g. a graph query: rclpy calls, where a signal can land too
                    return True
                if time.monotonic() >= deadline:
                    return False
                self.executor.spin_once(timeout_sec=period_s)
                if on_tick is not None:
                    on_tick()
        except Exception as exc:
            if interrupt.stop_asked() is not None:
                raise KeyboardInterrupt from exc
            raise

    def close(self) -> None:
        """Shut the executor down and destroy the node; shut rclpy down only if this supervisor initialised it."""
        try:
            self.executor.remove_node(self.node)
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            if self.owns_rclpy:
                rclpy.try_shutdown()
