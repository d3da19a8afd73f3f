"""rclpy shells of mm_bringup (``recorder``, ``replay``) and the two helpers they share.

The helpers turn a ``pkg/msg/Type`` string into its generated message class and a
:class:`mm_bringup.bag.QosProfile` (a bag's offered QoS) into an rclpy ``QoSProfile``; a topic of the
contract gets its QoS from :func:`mm_description.runtime.qos.contract_qos`.
"""

from __future__ import annotations

import importlib

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from mm_bringup.bag import INFINITE_DURATION_NS, BagUsageError
from mm_bringup.bag import DurabilityPolicy as BagDurability
from mm_bringup.bag import History as BagHistory
from mm_bringup.bag import Liveliness as BagLiveliness
from mm_bringup.bag import QosProfile as BagQos
from mm_bringup.bag import Reliability as BagReliability

__all__ = ["message_class", "rclpy_qos"]


def message_class(type_name: str) -> type:
    """The generated Python class of ``pkg/msg/Type`` (e.g. ``nav_msgs/msg/Odometry``).

    Raises :class:`mm_bringup.bag.BagUsageError` if the name is malformed or the package is not
    installed.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagUsageError(f"message type {type_name!r} is not of the form 'pkg/msg/Type'")
    package, namespace, name = parts
    try:
        module = importlib.import_module(f"{package}.{namespace}")
        cls = getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise BagUsageError(f"message type {type_name} is not installed: {exc}") from exc
    return cls


def _duration(ns: int) -> Duration:
    """rclpy Duration of `ns` [ns]; rmw's infinite stays the default (unset) 0."""
    return Duration(nanoseconds=0 if ns >= INFINITE_DURATION_NS else ns)


def rclpy_qos(profile: BagQos, *, min_depth: int = 1) -> QoSProfile:
    """rclpy QoS equivalent to `profile` (as stored in a bag); unknown policies become defaults.

    `min_depth`: lower bound of the keep-last depth [messages] (graph-reported profiles carry
    depth 0).
    """
    history = HistoryPolicy.KEEP_ALL if profile.history is BagHistory.KEEP_ALL else HistoryPolicy.KEEP_LAST
    reliability = (
        ReliabilityPolicy.BEST_EFFORT if profile.reliability is BagReliability.BEST_EFFORT
        else ReliabilityPolicy.RELIABLE
    )
    durability = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if profile.durability is BagDurability.TRANSIENT_LOCAL
        else DurabilityPolicy.VOLATILE
    )
    liveliness = (
        LivelinessPolicy.MANUAL_BY_TOPIC
        if profile.liveliness is BagLiveliness.MANUAL_BY_TOPIC
        else LivelinessPolicy.AUTOMATIC
    )
    return QoSProfile(
        history=history,
        depth=max(min_depth, profile.depth),
        reliability=reliability,
        durability=durability,
        deadline=_duration(profile.deadline_ns),
        lifespan=_duration(profile.lifespan_ns),
        liveliness=liveliness,
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )
