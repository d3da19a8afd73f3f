"""The rclpy QoS of a topic of the contract (:mod:`mm_description.topics`), for every publisher and
subscription of the graph: reliable, keep-last `depth`, the topic's durability."""

from __future__ import annotations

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
