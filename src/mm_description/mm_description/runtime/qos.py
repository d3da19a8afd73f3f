"""The rclpy QoS of a topic of the contract (:mod:`mm_description.topics`), for every publisher and
subscription of the graph: reliable, keep-last `depth`, the topic's durability; and the bounded wait for a
reliable writer's last samples to be acknowledged before its node goes."""

from __future__ import annotations

import time
from collections.abc import Iterable

from rclpy.duration import Duration
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mm_description.topics import Durability, Topic


def contract_qos(topic: Topic, *, depth: int | None = None) -> QoSProfile:
    """The QoS the contract gives `topic`; `depth` [messages, >= 1] replaces its keep-last depth."""
    if depth is not None and depth < 1:
        raise ValueError(f"QoS depth of {topic.name} = {depth!r}; allowed: >= 1")
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if topic.durability is Durability.TRANSIENT_LOCAL
                  else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=topic.depth if depth is None else depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


def wait_for_acks(publishers: Iterable[Publisher], timeout_s: float) -> list[str]:
    """Wait until every reader has acknowledged every sample of `publishers`, at most `timeout_s` [s] in all (one
    deadline, not one per writer: Fast DDS readers acknowledge on the writer's periodic heartbeat, every 0.1 s with
    the graph's profile (:mod:`mm_description.runtime.dds`), 3 s without); the topics not fully acknowledged by
    then. The data itself left in
    ``publish``: this only leaves time for retransmissions."""
    deadline = time.monotonic() + timeout_s
    pending = []
    for publisher in publishers:
        remaining = max(0.0, deadline - time.monotonic())
        if not publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
            pending.append(publisher.topic_name)
    return pending
