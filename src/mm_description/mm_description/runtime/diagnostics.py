"""/diagnostics messages and throttled per-key log lines, for every node shell."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from mm_description.runtime.stamps import ns_to_stamp


def diagnostics_msg(*, name: str, level: bytes, message: str, values: Mapping[str, object], stamp_ns: int,
                    hardware_id: str = "", float_digits: int | None = 9) -> DiagnosticArray:
    """A DiagnosticArray stamped `stamp_ns` [ns] with one status `name` (`level`: DiagnosticStatus.OK/WARN/ERROR)
    whose key/values are `values` in their order; floats with `float_digits` significant digits (None: ``str``)."""
    def fmt(v: object) -> str:
        return f"{v:.{float_digits}g}" if float_digits is not None and isinstance(v, float) else str(v)

    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=fmt(v)) for k, v in values.items()])
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.status = [status]
    return msg


class ThrottledLog:
    """Log lines throttled per key (a topic, a kind of event): at most one every `period_s` of wall time
    (time.monotonic) for each key, so one busy key never hides another (rclpy's ``throttle_duration_sec``
    throttles per call site). `log` writes one line, e.g. ``node.get_logger().warning``."""

    def __init__(self, log: Callable[[str], object], period_s: float) -> None:
        if not (math.isfinite(period_s) and period_s >= 0.0):
            raise ValueError(f"period_s = {period_s!r}; allowed: a finite number of seconds >= 0")
        self._log = log
        self.period_s = float(period_s)
        self._logged_at: dict[str, float] = {}  # key -> time.monotonic() of its last line

    def __call__(self, key: str, text: str) -> bool:
        """Log `text` unless a line of `key` was logged in the last period_s; whether it was logged."""
        now = time.monotonic()
        if now - self._logged_at.get(key, -math.inf) < self.period_s:
            return False
        self._logged_at[key] = now
        self._log(text)
        return True
