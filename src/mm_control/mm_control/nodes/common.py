"""What every mm_control node shares: parameters with descriptors, live gains, rejection counters with
throttled logs, /diagnostics, and the controllers' robot interface (frames, joints, /odom and /joint_states).

QoS, stamps, the /diagnostics builder and the throttled log come from :mod:`mm_description.runtime`.

Their ``main()`` is :func:`mm_description.runtime.process.run_node`."""

from __future__ import annotations

import json
from abc import ABCMeta, abstractmethod
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mm_description import topics
from mm_description.errors import ConfigError
from mm_description.schema import Schema
from mm_description.runtime.diagnostics import ThrottledLog, diagnostics_msg
from mm_description.runtime.parameters import declare_schema
from mm_description.runtime.qos import contract_qos
from mm_description.runtime.stamps import ns_to_s, stamp_to_ns
from mm_description.runtime.sync import StampSync
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState

from mm_control import conversions as conv
from mm_control.conversions import MessageError
from mm_control.gains import GainSpec

#: Seconds between two log lines about rejected messages of one topic (and about failed ticks).
REJECT_LOG_PERIOD_S = 2.0
#: What a law may raise on a tick whose inputs passed every check (a singular matrix, a non-finite
#: command; MessageError is a ValueError): the tick publishes nothing and counts as ``failed_ticks``.
TICK_ERRORS = (ArithmeticError, np.linalg.LinAlgError, ValueError)
#: Wall-clock seconds after which a node that published no diagnostics publishes them anyway.
IDLE_DIAGNOSTICS_PERIOD_S = 1.0
#: Wall-clock seconds between two checks, before the first tick, of the readers' matched writers: a change is
#: reported at once, since the bridge's first tick waits for it.
MATCH_CHECK_PERIOD_S = 0.05
#: An input stamped more than this after the node's /clock is from the far future: rejected and counted
#: (``rejected_future_stamp``) [ns]. In lockstep an input is at most one tick ahead of /clock.
MAX_FUTURE_NS = 1_000_000_000


#: The controllers' input names of /odom, /joint_states, /mm/reference/platform and /mm/reference/arm.
ODOM, JOINTS, PLATFORM_REF, ARM_REF = "odom", "joint_states", "platform_reference", "arm_reference"


class MmNode(Node):
    """Base of the mm_control nodes.

    use_sim_time defaults to true (a command-line or params-file value still wins). The parameters of
    `schema` (mm_control.parameters) are declared in one call and validated (``self.params``); rejected messages are
    counted per topic and logged at most every REJECT_LOG_PERIOD_S; ``publish_diagnostics`` sends one
    DiagnosticStatus named after the node. Gains, in the schema from the gains schema, may change while
    the node runs (:meth:`enable_live_gains`).
    """

    def __init__(self, node_name: str, schema: Schema, *, gain_specs: Mapping[str, GainSpec] | None = None,
                 gain_defaults: Mapping[str, Any] | None = None, shared_gains: Mapping[str, str] | None = None
                 ) -> None:
        super().__init__(node_name)
        # rclpy gives constructor overrides precedence over the command line; set the default only
        # when neither the command line nor a params file chose a value.
        if "use_sim_time" not in getattr(self, "_parameter_overrides", {}):
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self.rejected: Counter[str] = Counter()
        self._reject_log = ThrottledLog(self.get_logger().warning, REJECT_LOG_PERIOD_S)  # per topic
        self.counters: Counter[str] = Counter()
        # The last tick's monitor values (Lyapunov, errors) for /diagnostics, computed only when reported.
        self.monitors: Callable[[], dict[str, object]] = dict
        # Every parameter of the node's schema in one call, validated; the gains' defaults from the gains file.
        # `shared_gains`: gain name -> what to warn of when it changes live here only (other nodes declare it).
        self.gain_specs: Mapping[str, GainSpec] = gain_specs if gain_specs is not None else {}
        self.shared_gains: Mapping[str, str] = shared_gains or {}
        gains = [name for name in schema if name in self.gain_specs]
        file_values = dict(gain_defaults or {})
        self.params: dict[str, Any] = declare_schema(self, schema.values(),
                                                     defaults={name: file_values[name] for name in gains})
        self.diagnostics_period = int(self.params["diagnostics_period"])
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, self.params["diagnostics_topic"], contract_qos(topics.DIAGNOSTICS))
        self.last_stamp_ns = 0
        self._published_since_idle_check = False
        #: (topic name, subscription) of every input, for the matched-writer counts in /diagnostics.
        self.inputs: list[tuple[str, Subscription]] = []
        #: (topic name, publisher) of every per-tick output, for the matched-reader counts in /diagnostics.
        self.outputs: list[tuple[str, Publisher]] = []
        self._reported_matches: tuple[int, ...] = ()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Live gains (enable_live_gains): the current values by name, how to build the law from them, the
        # law the ticks read, and the changes it carries that /diagnostics has not reported yet.
        self.gain_values: dict[str, float | list[float]] = {}
        self._build_law: Callable[[dict[str, float | list[float]]], Any] | None = None
        self.law: Any = None
        self._unreported_gains: dict[str, float | list[float]] = {}  # name -> value before the first change
        # A node that gets no complete tick (no inputs, or only rejected ones) still reports, once per
        # second of wall time: sim time may not be running.
        self.create_timer(IDLE_DIAGNOSTICS_PERIOD_S, self._idle_diagnostics, clock=steady)
        self._match_timer = self.create_timer(MATCH_CHECK_PERIOD_S, self._report_new_matches, clock=steady)

    def subscribe(self, msg_type: type, name: str, callback: Callable[[Any], None], topic: topics.Topic) -> None:
        """Subscribe `callback` to `name` with `topic`'s contract QoS; its matched writers are reported."""
        self.inputs.append((name, self.create_subscription(msg_type, name, callback, contract_qos(topic))))

    def advertise(self, msg_type: type, name: str, topic: topics.Topic) -> Publisher:
        """A publisher on `name` with `topic`'s contract QoS; its matched readers are reported."""
        publisher = self.create_publisher(msg_type, name, contract_qos(topic))
        self.outputs.append((name, publisher))
        return publisher

    # -- live gains ------------------------------------------------------------------------------------

    def gains(self) -> dict[str, float | list[float]]:
        """The node's gain parameters (those of its schema in its gain specs) as declared, not yet validated by the
        law (:meth:`enable_live_gains` does)."""
        self.gain_values = {name: _gain_value(value) for name, value in self.params.items() if name in self.gain_specs}
        return dict(self.gain_values)

    def enable_live_gains(self, build: Callable[[dict[str, float | list[float]]], Any]) -> Any:
        """Build the law from the declared gains (ConfigError for a bad one: the node does not start), keep it
        in ``self.law``, and accept changes of live gains from then on.

        A change is validated by the gains schema and by `build` before it is accepted (a refusal's reason
        names the gain and its range); an accepted one replaces ``self.law`` by `build` of the new values in
        one assignment, between two callbacks, so a tick reads either the old law or the new one. The next
        completed tick reports it on /diagnostics (:meth:`finish_tick`).
        """
        self._build_law = build
        self.law = build(self.gains())
        self.add_on_set_parameters_callback(self._validate_gains)
        self.add_post_set_parameters_callback(self._apply_gains)
        return self.law

    def _gain_changes(self, parameters: Sequence[Parameter]) -> dict[str, float | list[float]]:
        return {p.name: _gain_value(p.value) for p in parameters if p.name in self.gain_values}

    def _validate_gains(self, parameters: list[Parameter]) -> SetParametersResult:
        """on-set callback: refuse a gain change that the schema or the law refuses; no side effect."""
        changes = self._gain_changes(parameters)
        if not changes or self._build_law is None:
            return SetParametersResult(successful=True)
        try:
            for name, value in changes.items():
                self.gain_specs[name].check(value, source=self.get_name())
            self._build_law({**self.gain_values, **changes})
        except (ConfigError, *TICK_ERRORS) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_gains(self, parameters: list[Parameter]) -> None:
        """post-set callback: swap in the law of the accepted gains and remember the change for /diagnostics."""
        changes = self._gain_changes(parameters)
        if not changes or self._build_law is None:
            return
        for name, value in changes.items():
            self._unreported_gains.setdefault(name, self.gain_values[name])
        self.gain_values.update(changes)
        self.law = self._build_law(dict(self.gain_values))
        self.get_logger().info("gains changed: " + ", ".join(f"{n} = {v}" for n, v in changes.items()))
        for name in changes:
            if name in self.shared_gains:
                self.get_logger().warning(f"{name} = {changes[name]}: {self.shared_gains[name]}")

    # -- rejections and diagnostics ----------------------------------------------------------------

    def reject(self, topic: str, reason: str) -> None:
        """Count a rejected message of `topic` and log it, at most once every REJECT_LOG_PERIOD_S per topic
        (rclpy's ``throttle_duration_sec`` throttles per call site: one topic would hide the others)."""
        self.rejected[topic] += 1
        self._reject_log(topic, f"rejected a message on {topic} ({self.rejected[topic]} so far): {reason}")

    def diagnostic_values(self) -> dict[str, object]:
        """Counters every node reports: rejected (total and per topic) and the node's own counters."""
        values: dict[str, object] = {"rejected": sum(self.rejected.values())}
        values.update({f"rejected.{t}": n for t, n in sorted(self.rejected.items())})
        values.update(sorted(self.counters.items()))
        values.update(self.monitors())
        values.update({f"{topics.MATCHED_PUBLISHERS}{name}": sub.get_publisher_count() for name, sub in self.inputs})
        values.update({f"{topics.MATCHED_SUBSCRIPTIONS}{name}": pub.get_subscription_count()
                       for name, pub in self.outputs})
        return values

    def fail_tick(self, stamp_ns: int, exc: Exception) -> None:
        """Count a tick that publishes nothing because its law raised `exc` (one of TICK_ERRORS), and log it."""
        self.counters["failed_ticks"] += 1
        self.get_logger().error(f"no command at t = {ns_to_s(stamp_ns):.4f} s: {exc}",
                                throttle_duration_sec=REJECT_LOG_PERIOD_S)

    def finish_tick(self, stamp_ns: int, monitors: Callable[[], dict[str, object]], law: Any = None) -> None:
        """Count a completed tick, keep its `monitors` for /diagnostics, publish them every diagnostics_period ticks,
        and at the first tick computed by a law whose gains changed (`law`: the one this tick read).

        `monitors` computes the tick's monitor values when a report needs them (every diagnostics_period
        ticks, or an idle report), not at every tick: the Lyapunov functions cost as much as a law. A gain
        change is reported as ``gain.<name>`` (the new value) and ``gain.<name>.old``, as JSON numbers or
        lists, with the message "gains changed"."""
        self.counters["ticks"] += 1
        self.monitors = monitors
        if self._unreported_gains and law is not None and law is self.law:
            extra: dict[str, object] = {}
            for name, old in self._unreported_gains.items():
                extra[f"gain.{name}"] = json.dumps(self.gain_values[name])
                extra[f"gain.{name}.old"] = json.dumps(old)
            self._unreported_gains = {}
            self.publish_diagnostics(stamp_ns, message="gains changed", extra=extra)
        elif self.counters["ticks"] % self.diagnostics_period == 0:
            self.publish_diagnostics(stamp_ns, message="running")

    def publish_diagnostics(self, stamp_ns: int, *, message: str, extra: dict[str, object] | None = None,
                            level: bytes | None = None) -> None:
        """Publish one status named after the node; WARN when any message was rejected, unless `level` says."""
        self._published_since_idle_check = True
        values = self.diagnostic_values()
        if extra:
            values.update(extra)
        if level is None:
            level = DiagnosticStatus.WARN if values["rejected"] else DiagnosticStatus.OK
        self.diagnostics_pub.publish(diagnostics_msg(name=self.get_name(), level=level, message=message,
                                                     values=values, stamp_ns=stamp_ns))


    def idle_message(self) -> str:
        """The status message of a diagnostics report sent while no tick completes."""
        return "waiting for a complete set of inputs"

    def _report_new_matches(self) -> None:
        if self.counters["ticks"]:
            self._match_timer.cancel()
            return
        matches = (tuple(sub.get_publisher_count() for _, sub in self.inputs)
                   + tuple(pub.get_subscription_count() for _, pub in self.outputs))
        if matches != self._reported_matches:
            self._reported_matches = matches
            self.publish_diagnostics(self.last_stamp_ns, message=self.idle_message())

    def _idle_diagnostics(self) -> None:
        if not self._published_since_idle_check:
            self.publish_diagnostics(self.last_stamp_ns, message=self.idle_message())
        self._published_since_idle_check = False


def _gain_value(value: Any) -> float | list[float]:
    """A gain parameter's value as a float or a list of floats (rclpy gives arrays as array('d'))."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return [float(v) for v in value]


class SyncedNode(MmNode, metaclass=ABCMeta):
    """A node that computes once per control tick, when every input stamped t_k is in (exact-stamp match).

    Subclasses call :meth:`subscribe_input` per input and implement :meth:`tick`. A message that fails its
    conversion, or whose stamp is not after the last completed tick, or lies more than MAX_FUTURE_NS after
    /clock, or repeats a stamp, is rejected and counted under its topic; StampSync's discarded incomplete
    stamps are reported as ``dropped``.
    """

    def __init__(self, node_name: str, schema: Schema, inputs: Sequence[str], *,
                 gain_specs: Mapping[str, GainSpec] | None = None, gain_defaults: Mapping[str, Any] | None = None,
                 shared_gains: Mapping[str, str] | None = None) -> None:
        super().__init__(node_name, schema, gain_specs=gain_specs, gain_defaults=gain_defaults,
                         shared_gains=shared_gains)
        self.sync: StampSync[object] = StampSync(inputs)
        self.topic_of: dict[str, str] = {}

    def subscribe_input(self, name: str, msg_type: type, parameter: str, topic: topics.Topic,
                        convert: Callable[[Any], object]) -> None:
        """Subscribe input `name` on the topic named by `parameter` (default `topic`), converted by `convert`."""
        self.topic_of[name] = self.params[parameter]

        def callback(msg: Any) -> None:
            try:
                value = convert(msg)
            except MessageError as exc:
                self.reject(self.topic_of[name], str(exc))
                return
            self._put(name, stamp_to_ns(msg.header.stamp), value)

        self.subscribe(msg_type, self.topic_of[name], callback, topic)

    def _put(self, name: str, stamp_ns: int, value: object) -> None:
        last = self.sync.last_released
        if last is not None and stamp_ns <= last:
            self.reject(self.topic_of[name], f"stamp {stamp_ns} ns is not after the last tick {last} ns")
            return
        if (last is None or stamp_ns > last + MAX_FUTURE_NS) and self._in_future(stamp_ns, last):
            self.counters["rejected_future_stamp"] += 1
            self.reject(self.topic_of[name], f"stamp {stamp_ns} ns lies more than {MAX_FUTURE_NS} ns after /clock")
            return
        self.last_stamp_ns = max(self.last_stamp_ns, stamp_ns)
        before = self.sync.duplicates
        ready = self.sync.put(name, stamp_ns, value)
        if self.sync.duplicates != before:
            self.reject(self.topic_of[name], f"second message for stamp {stamp_ns} ns")
        if ready is not None:
            self.tick(stamp_ns, ready)

    def _in_future(self, stamp_ns: int, last_tick_ns: int | None) -> bool:
        """Whether `stamp_ns` lies more than MAX_FUTURE_NS after the node's clock (/clock), or, before any
        /clock arrived, after the last completed tick (neither yet: no check).

        Only asked when the stamp is far from the last tick, so a normal tick never reads the clock."""
        now_ns = self.get_clock().now().nanoseconds
        reference = now_ns if now_ns > 0 else last_tick_ns
        return reference is not None and stamp_ns > reference + MAX_FUTURE_NS

    @abstractmethod
    def tick(self, stamp_ns: int, inputs: dict[str, object]) -> None:
        """Compute and publish the commands of tick `stamp_ns` from the converted `inputs`."""

    def diagnostic_values(self) -> dict[str, object]:
        return super().diagnostic_values() | {"dropped": self.sync.dropped}


def robot_interface(node: SyncedNode) -> tuple[str, str, list[str], list[str], bool]:
    """odom_frame, base_frame, arm_joints, wheel_joints and armature parameters shared by the controllers."""
    p = node.params
    return p["odom_frame"], p["base_frame"], list(p["arm_joints"]), list(p["wheel_joints"]), p["armature"]


def subscribe_state(node: SyncedNode, odom_frame: str, base_frame: str, arm: list[str], wheels: list[str]) -> None:
    """The /odom and /joint_states inputs of a controller (names ODOM, JOINTS)."""
    node.subscribe_input(ODOM, Odometry, "odom_topic", topics.ODOM,
                         lambda m: conv.odometry_from_msg(m, frame_id=odom_frame, child_frame_id=base_frame))
    node.subscribe_input(JOINTS, JointState, "joint_states_topic", topics.JOINT_STATES,
                         lambda m: conv.joint_state_from_msg(m, arm_joints=arm, wheel_joints=wheels))


def robot_state(inputs: dict[str, object]) -> tuple[np.ndarray, np.ndarray]:
    """q = [x, y, phi, q1, q2, q3] [m, rad] and nu = [v, w, q1_dot, q2_dot, q3_dot] [m/s, rad/s] of a tick's
    /odom and /joint_states inputs (names ODOM, JOINTS)."""
    q_v, V = inputs[ODOM]  # type: ignore[misc]
    q_r, q_r_dot = inputs[JOINTS]  # type: ignore[misc]
    return np.concatenate([q_v, q_r]), np.concatenate([V, q_r_dot])
