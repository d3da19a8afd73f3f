"""builtin_interfaces/Time <-> integer nanoseconds, for every node shell (stamps are sim time [ns])."""

from __future__ import annotations

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Time) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) as a builtin_interfaces/Time."""
    return Time(sec=int(ns // NS_PER_S), nanosec=int(ns % NS_PER_S))


def set_stamp(stamp: Time, ns: int) -> None:
    """Write `ns` [ns] into an existing Time (a preallocated message's header.stamp) in place."""
    stamp.sec, stamp.nanosec = int(ns // NS_PER_S), int(ns % NS_PER_S)


def ns_to_s(ns: int) -> float:
    """Nanoseconds as seconds."""
    return ns * 1e-9
