"""builtin_interfaces/Time <-> integer nanoseconds, for every node shell (stamps are sim time [ns])."""

from __future__ import annotations

import struct

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000
#: (sec int32, nanosec uint32) after a plain CDR encapsulation header, by its second byte: 0 big-, 1 little-endian.
_CDR_TIME = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}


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


def cdr_stamp_ns(raw: bytes) -> int | None:
    """The time [ns] at the start of a serialized message whose first field is a builtin_interfaces/Time or a
    std_msgs/Header (a rosgraph_msgs/Clock, every stamped message), plain CDR of either byte order; None for another
    encapsulation. Hand-written: ``deserialize_message`` builds whole Python messages for these 8 bytes."""
    if len(raw) < 12 or raw[0] != 0 or raw[1] not in _CDR_TIME:
        return None
    sec, nanosec = _CDR_TIME[raw[1]].unpack_from(raw, 4)
    return sec * NS_PER_S + nanosec
