"""The node-shell helpers every node uses: stamps, the contract's QoS, /diagnostics, throttled logs, and
the arm's mode rates."""

from __future__ import annotations

import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from mm_description import topics
from mm_description.arm_modes import arm_inertias, arm_mode_rates
from mm_description.runtime import diagnostics as diag
from mm_description.runtime.qos import contract_qos, wait_for_acks
from mm_description.runtime.stamps import cdr_stamp_ns, ns_to_s, ns_to_stamp, set_stamp, stamp_to_ns
from mm_description.params import PAPER


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 40_002_000_001])
def test_stamps_round_trip_integer_nanoseconds(ns: int) -> None:
    stamp = ns_to_stamp(ns)
    assert (stamp.sec, stamp.nanosec) == (ns // 1_000_000_000, ns % 1_000_000_000)
    assert stamp_to_ns(stamp) == ns
    into = Time()
    set_stamp(into, ns)
    assert into == stamp
    assert ns_to_s(ns) == pytest.approx(ns * 1e-9)


@pytest.mark.parametrize("ns", [0, 999_999_999, 40_002_000_001, 2**31 * 1_000_000_000 - 1])
def test_a_serialized_clock_is_read_at_its_offset_in_either_byte_order(ns: int) -> None:
    import struct

    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    raw = serialize_message(Clock(clock=ns_to_stamp(ns)))
    assert cdr_stamp_ns(raw) == ns
    big = b"\x00\x00\x00\x00" + struct.pack(">iI", ns // 1_000_000_000, ns % 1_000_000_000)
    assert cdr_stamp_ns(big) == ns
    assert cdr_stamp_ns(b"\x00\x07" + raw[2:]) is None  # another encapsulation: not read here
    assert cdr_stamp_ns(raw[:8]) is None


@pytest.mark.parametrize("topic", topics.ALL, ids=lambda t: t.name)
def test_contract_qos_is_reliable_keep_last_with_the_topics_depth_and_durability(topic: topics.Topic) -> None:
    qos = contract_qos(topic)
    assert qos.history is HistoryPolicy.KEEP_LAST and qos.depth == topic.depth
    assert qos.reliability is ReliabilityPolicy.RELIABLE
    latched = topic.durability is topics.Durability.TRANSIENT_LOCAL
    assert qos.durability is (DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def test_contract_qos_takes_another_depth_and_refuses_one_below_1() -> None:
    assert contract_qos(topics.JOINT_STATES, depth=2000).depth == 2000
    assert contract_qos(topics.ROBOT_DESCRIPTION, depth=5).durability is DurabilityPolicy.TRANSIENT_LOCAL
    with pytest.raises(ValueError, match="depth"):
        contract_qos(topics.ODOM, depth=0)


def test_diagnostics_msg_has_one_status_with_the_values_in_order() -> None:
    msg = diag.diagnostics_msg(name="arm_controller", level=DiagnosticStatus.WARN, message="running",
                               values={"rejected": 2, "V1": 1.0 / 3.0, "t": 0.5}, stamp_ns=3_000_000_007)
    assert stamp_to_ns(msg.header.stamp) == 3_000_000_007
    (status,) = msg.status
    assert (status.name, status.level, status.message, status.hardware_id) == ("arm_controller",
                                                                               DiagnosticStatus.WARN, "running", "")
    assert [(kv.key, kv.value) for kv in status.values] == [("rejected", "2"), ("V1", "0.333333333"), ("t", "0.5")]
    raw = diag.diagnostics_msg(name="bridge", level=DiagnosticStatus.OK, message="ok", values={"x": 1.0 / 3.0},
                               stamp_ns=0, hardware_id="mm_sim", float_digits=None)
    assert raw.status[0].hardware_id == "mm_sim" and raw.status[0].values[0].value == str(1.0 / 3.0)


def test_throttled_log_keeps_one_line_per_key_and_period(monkeypatch: pytest.MonkeyPatch) -> None:
    now = [100.0]
    monkeypatch.setattr(diag.time, "monotonic", lambda: now[0])
    lines: list[str] = []
    log = diag.ThrottledLog(lines.append, 2.0)
    assert log("/odom", "a") and log("/joint_states", "b")  # another key is not hidden by the first
    assert not log("/odom", "c")
    now[0] += 1.999
    assert not log("/odom", "d")
    now[0] += 0.001
    assert log("/odom", "e")
    assert lines == ["a", "b", "e"]
    with pytest.raises(ValueError, match="period_s"):
        diag.ThrottledLog(lines.append, -1.0)


def test_arm_mode_rates_are_the_sorted_eigenvalues_of_M22_inverse_K_dr() -> None:
    rates = arm_mode_rates(np.diag([2.0, 4.0, 0.5]), np.diag([1.0, 1.0, 2.0]))
    np.testing.assert_allclose(rates, [0.25, 0.5, 4.0])
    inertias = list(arm_inertias(PAPER, armature=True, grid=3))
    assert len(inertias) == 9 and all(M.shape == (3, 3) for M in inertias)


class _SlowWriter:
    """A publisher whose readers never acknowledge: it waits out what it is given, and says so."""

    def __init__(self, topic_name: str) -> None:
        self.topic_name = topic_name
        self.given_s: list[float] = []

    def wait_for_all_acked(self, timeout: Duration) -> bool:
        self.given_s.append(timeout.nanoseconds * 1e-9)
        time.sleep(self.given_s[-1])
        return False


def test_wait_for_acks_gives_all_writers_one_deadline_and_names_those_not_acknowledged() -> None:
    writers = [_SlowWriter("/clock"), _SlowWriter("/odom"), _SlowWriter("/joint_states")]
    assert wait_for_acks(writers, 0.2) == ["/clock", "/odom", "/joint_states"]
    given = [w.given_s[0] for w in writers]
    assert 0.0 < given[0] <= 0.2 and sum(given) <= 0.2 + 1e-9  # one budget for all, not one each
