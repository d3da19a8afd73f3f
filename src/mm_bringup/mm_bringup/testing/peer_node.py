"""The peer of a topic-level test: one rclpy node that plays every neighbour of the nodes under test.

On its own rclpy context and ROS domain, it publishes their inputs with the contract's QoS
(mm_description.topics), collects every message of their outputs, and keeps the latest /diagnostics
status of each node. Waits are bounded by a failure timeout, never a timing assertion.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from mm_bringup.nodes import message_class
from mm_description import topics as T
from mm_description.runtime.qos import contract_qos as topic_qos

#: Upper bound to wait for a message [s]: a failure, never a timing assertion.
TIMEOUT_S = 30.0


def reporting_nodes() -> tuple[str, ...]:
    """The nodes that report their readers' matched writers (``matched_publishers:<topic>``) on /diagnostics:
    the trajectory generator, the recorder and every node of every registered controller (the controller host
    reports them)."""
    from mm_control.registry import controller_nodes  # noqa: PLC0415

    return ("trajectory_generator", *controller_nodes(), "recorder")


#: Node names the ROS graph gives an endpoint whose node it does not know yet (rmw_dds_common's placeholder, or
#: none): such an endpoint may belong to a reporting node whose report must be waited for.
UNKNOWN_NODE = ("_NODE_NAME_UNKNOWN_", "")
#: Topics of the contract by name.
_CONTRACT = {t.name: t for t in T.ALL}

#: Topics with their message type: a class, a ``pkg/msg/Type`` string, or only contract names (type from it).
Topics = Mapping[str, "type | str"] | Iterable[str]


def contract_qos(topic: str) -> QoSProfile:
    """The QoS mm_description.topics gives `topic` (reliable, keep-last depth, its durability); a topic outside
    the contract gets the per-tick topics' (volatile, depth 500)."""
    return topic_qos(_CONTRACT.get(topic, T.JOINT_STATES))  # a per-tick topic's QoS for a remapped one


def _typed(items: Topics) -> dict[str, type]:
    """{topic: message class}; a bare name must be a contract topic (its type comes from the contract)."""
    if isinstance(items, Mapping):
        pairs = list(items.items())
    else:
        pairs = []
        for name in items:
            if name not in _CONTRACT:
                raise ValueError(f"topic {name!r} is not in the contract (mm_description.topics); give its type: "
                                 f"{{{name!r}: MessageClass}}; contract topics: {sorted(_CONTRACT)}")
            pairs.append((name, _CONTRACT[name].type))
    return {topic: message_class(kind) if isinstance(kind, str) else kind for topic, kind in pairs}


class Peer:
    """A test node named `name` on ROS domain `domain`.

    `publishers`, `subscriptions`: topics with their type (a mapping topic -> message class or ``pkg/msg/Type``),
    or a list of contract topic names. One publisher per topic in ``pub``; every message received on a
    subscribed topic in ``received[topic]`` (arrival order); each node's last /diagnostics status in
    ``diagnostics`` (key -> value) and ``diagnostic_messages``. Call :meth:`close` (or use ``with``).
    """

    def __init__(self, name: str, domain: int, publishers: Topics = (), subscriptions: Topics = (), *,
                 reporting: Iterable[str] | None = None) -> None:
        pubs, subs = _typed(publishers), _typed(subscriptions)
        #: Nodes that report their readers' matched writers on /diagnostics (:meth:`wait_matched`).
        self.reporting = frozenset(reporting_nodes() if reporting is None else reporting)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[Any]] = defaultdict(list)
        self.diagnostics: dict[str, dict[str, str]] = {}  # node -> key -> value, of its last status
        self.diagnostic_messages: dict[str, str] = {}  # node -> message of its last status
        self.diagnostic_values_seen: list[str] = []  # every value of every status
        for topic, kind in subs.items():
            self.node.create_subscription(kind, topic, self.received[topic].append, contract_qos(topic))
        self.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS.name, self._on_diagnostics,
                                      contract_qos(T.DIAGNOSTICS.name))
        self.pub = {t: self.node.create_publisher(k, t, contract_qos(t)) for t, k in pubs.items()}

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            self.diagnostic_messages[status.name] = status.message
            self.diagnostic_values_seen += [kv.value for kv in status.values]

    def publish(self, topic: str, msg: Any) -> None:
        """Publish `msg` on `topic` (one of the publishers)."""
        self.pub[topic].publish(msg)

    def by_stamp(self, topic: str) -> dict[int, Any]:
        """The messages of `topic` by header stamp [ns] (the last one of a stamp)."""
        return {int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec): m
                for m in self.received[topic]}

    def spin_until(self, predicate: Callable[[], bool], what: str, *, timeout_s: float = TIMEOUT_S) -> None:
        """Spin until `predicate()`; an AssertionError naming `what` after `timeout_s` [s]."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}; "
                                     f"diagnostics: {self.diagnostics}")
            self.executor.spin_once(timeout_sec=0.02)

    def wait_matched(self, publishers: Iterable[str] = (), subscriptions: Iterable[str] = (), *,
                     timeout_s: float = TIMEOUT_S) -> None:
        """Spin until each of `publishers` has a subscriber, matched by this peer's writer (every reader the graph
        holds: a volatile writer sends nothing to a reader it has not matched), and each topic of `subscriptions`
        a publisher.

        The contract's topics are volatile: a message sent before a reader matched this writer is lost. So each
        node subscribed to one of `publishers` that reports its readers (``matched_publishers:<topic>`` in its
        /diagnostics, as every mm node does) must also report this writer matched (every writer of the topic); a
        node that has reported without that key does not read the topic itself (rclpy's own /clock reader), and
        a node that never reports (one not in `reporting`, e.g. a user's node or the bridge) is taken as matched
        once its reader is seen. Likewise a volatile writer sends nothing to a reader it has not matched itself,
        even one that has matched it: each reporting node that publishes one of `subscriptions` must report as
        many matched readers (``matched_subscriptions:<topic>``) as the graph holds, and this peer's own readers
        must have matched every writer of the topic."""
        pubs, subs = list(publishers), list(subscriptions)
        me = self.node.get_name()

        def reported(infos: Iterable[Any], key: str, needed: int) -> bool:
            """Whether every reporting node among the endpoints `infos` reports at least `needed` under `key`."""
            for info in infos:
                if info.node_name in UNKNOWN_NODE:  # the endpoint is known, its node not yet
                    return False
                if info.node_name == me or info.node_name not in self.reporting:
                    continue
                status = self.diagnostics.get(info.node_name)
                if status is None or int(status.get(key, str(needed))) < needed:
                    return False
            return True

        def readers_matched(topic: str) -> bool:
            return reported(self.node.get_subscriptions_info_by_topic(topic), f"{T.MATCHED_PUBLISHERS}{topic}",
                            self.node.count_publishers(topic))

        def writers_matched(topic: str) -> bool:
            writers = self.node.count_publishers(topic)
            if any(sub.get_publisher_count() < writers for sub in self.node.subscriptions if sub.topic_name == topic):
                return False
            return reported(self.node.get_publishers_info_by_topic(topic), f"{T.MATCHED_SUBSCRIPTIONS}{topic}",
                            self.node.count_subscribers(topic))

        self.spin_until(lambda: all(0 < self.pub[t].get_subscription_count() >= self.node.count_subscribers(t)
                                    and readers_matched(t) for t in pubs)
                        and all(self.node.count_publishers(t) >= 1 and writers_matched(t) for t in subs),
                        f"discovery of {pubs} and {subs}", timeout_s=timeout_s)

    def counter(self, node: str, key: str) -> int:
        """Counter `key` of `node`'s last /diagnostics status (0 before it reports it)."""
        return int(self.diagnostics.get(node, {}).get(key, "0"))

    def close(self) -> None:
        """Destroy the node and shut its context down (idempotent)."""
        if self.context.ok():
            self.executor.shutdown()
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> Peer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
