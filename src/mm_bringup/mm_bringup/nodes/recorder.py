"""rclpy shell ``recorder``: every topic of the contract into one rosbag2/MCAP bag.

Subscribes, with ``raw=True``, to every topic of :data:`mm_description.topics.ALL` (QoS of the
contract: reliable, keep-last, transient local for ``/robot_description``) and writes the exact
received CDR bytes to a :class:`mm_bringup.bag.BagWriter` at the ``output`` directory.

Log time. Each message's MCAP log time (and rosbag2 receive time) is the latest value received
on the clock topic (``/clock``, sim time) when the recorder takes the message, in [ns]; before
the first ``/clock`` it is 0. A ``/clock`` message is logged at its own value. Log time is
therefore sim time and the bag is independent of CPU speed; messages taken between two clock
ticks share a log time. The header stamps inside the messages stay the authoritative sample
times: analysis should use them, not the log time.

Durability. Chunks are closed every ``flush_period`` seconds of wall time (and every
``chunk_size`` bytes) and handed to the OS, so a SIGKILL loses at most about ``flush_period``
seconds (:func:`mm_bringup.bag.recover` rebuilds the bag). SIGINT and SIGTERM finalize the bag
(summary and ``metadata.yaml``).

Topics:
- subscribes: every contract topic (names: parameters ``topics.<name>``, see below);
- publishes: ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), one status named ``recorder``
  every ``diagnostics_period`` seconds of wall time: per-topic message counts (key = topic),
  per-topic publishers matched by the recorder's subscription (key ``matched_publishers:<topic>``;
  DDS discovery is asymmetric, so a publisher should wait for this before it counts on being
  recorded), ``messages_total``, ``messages_flushed`` (on disk), ``log_time_ns``, ``files`` (MCAP
  files so far), ``output``.

Parameters (read at start, read-only):
- ``output`` (string): bag directory, must not exist or be empty; default
  ``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the working directory, as ``ros2 bag record`` names it.
- ``topics.<default name with '/' as '.'>`` (string), e.g. ``topics.ground_truth.odom``: the
  name to record that contract topic under; ``""`` skips it (not allowed for the clock).
- ``chunk_size`` (int, [B], 1024 .. 64 MiB, default 4 MiB): at 4 MiB the flush period closes
  most chunks (a 500 Hz run writes about 330 kB per second of sim time).
- ``flush_period`` (double, [s] wall, 0.05 .. 60, default 1.0).
- ``max_bagfile_duration`` (double, [s] of log time, i.e. sim time, 0 .. 86400, default 300;
  0 = never) and ``max_bagfile_size`` (int, [B], 0 .. 2^62, default 0 = never): rosbag2's
  splitting (``ros2 bag record --max-bag-duration / --max-bag-size``): a file is left once it
  spans the duration of log time, or once its data on disk reaches the size (it ends past it by at
  most a chunk and its summary). The bag goes on in ``<name>_1.mcap``, ``<name>_2.mcap``, ...
  each finalized as it is left, so it opens alone. Duration needs ``/clock`` to advance.
  Splitting bounds the recorder's memory: the MCAP writer keeps an index of about 1.2 kB per
  closed chunk until its file is finalized, and a chunk closes about every ``flush_period`` of
  wall time (4.3 MB in an hour-long unsplit run). 300 s of sim keeps it under about 1 MB down to
  0.35x real time. rosbag2's default is 0.
- ``diagnostics_period`` (double, [s] wall, 0.05 .. 60, default 1.0).
- ``queue_depth`` (int, [messages], 1 .. 100000, default 10000): history depth of each
  subscription (keep-last), so that bursts are not dropped while a callback runs: a reader's
  history overwrites samples not yet taken, so this bounds how far the recorder may fall behind
  (10 s of a 1 kHz topic; the writers' own depth, 500, only holds samples not yet acknowledged,
  which DDS does on receipt, not when the recorder takes them). A loss is counted by ``mm run``.
- ``compression`` (string: zstd, lz4, none; default zstd): chunk compression.
- ``exit_at_run_end`` (bool, default false): end by itself at the end of the run, for a launch: once
  the bridge's last ``/diagnostics`` report (``finished``) has arrived and the bag holds its ``ticks``
  messages of every per-tick topic recorded (:data:`mm_bringup.graph.PER_TICK_TOPICS` and the desired
  velocity, those with at least one message; in real time, where a late tick publishes the newest
  state only, the report's ``published.<topic>`` messages of the bridge's topics), or
  :data:`RUN_END_DRAIN_S` of wall time after that report, the bag is finalized and the process exits 0.
- ``use_sim_time`` defaults to true for this node.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any, NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from mm_bringup.bag import BagError, BagWriter, QosProfile
from mm_bringup.graph import PER_TICK_TOPICS
from mm_bringup.nodes import message_class
from mm_description import topics
from mm_description.errors import ConfigError
from mm_description.nodes.diagnostics import diagnostics_msg
from mm_description.nodes.qos import contract_qos
from mm_description.nodes.stamps import stamp_to_ns
from mm_description.topics import Topic

NODE_NAME = "recorder"
COMPRESSIONS = ("zstd", "lz4", "none")
#: With exit_at_run_end: wall seconds after the bridge's last report within which every tick must arrive.
RUN_END_DRAIN_S = 10.0
#: The node whose last /diagnostics report (key ``finished``) ends the run, and that report's tick count key.
BRIDGE, FINISHED, TICKS = "bridge", "finished", "ticks"
#: Key prefix, in that report, of the messages the bridge published per topic.
PUBLISHED = "published."


def topic_parameter(topic: Topic) -> str:
    """Name of the parameter that renames `topic`: ``topics.`` + its default name, '/' → '.'."""
    return "topics." + topic.name.strip("/").replace("/", ".")


def default_output() -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` (local time), the directory name ``ros2 bag record`` uses."""
    return datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class NumericParameter(NamedTuple):
    """A numeric parameter of the recorder: its name, type, allowed range [low, high] in `unit`, and what it does."""

    name: str
    kind: type
    low: float
    high: float
    unit: str
    description: str


#: The numeric parameters, in declaration order (defaults: :class:`RecorderConfig`).
NUMERIC_PARAMETERS = (
    NumericParameter("chunk_size", int, 1024, 64 * 1024 * 1024, "bytes",
                     "MCAP chunk size [bytes]: a chunk is closed when its messages reach it."),
    NumericParameter("flush_period", float, 0.05, 60.0, "s",
                     "Wall-clock period [s] of closing the chunk in progress; bounds what a SIGKILL loses."),
    NumericParameter("max_bagfile_duration", float, 0.0, 86_400.0, "s of log time (0: never)",
                     "Split the bag into a new file once a file spans this much log (sim) time [s]; 0 = never."),
    NumericParameter("max_bagfile_size", int, 0, 2**62, "bytes (0: never)",
                     "Split the bag into a new file once a file's data reaches this size [bytes]; 0 = never."),
    NumericParameter("diagnostics_period", float, 0.05, 60.0, "s",
                     "Wall-clock period [s] of the per-topic counts published on /diagnostics."),
    NumericParameter("queue_depth", int, 1, 100_000, "messages",
                     "History depth [messages] of each subscription (keep-last), against bursts."),
)


@dataclass(frozen=True)
class RecorderConfig:
    """Validated parameters of the recorder (see the module docstring for units and ranges).

    `topic_names`: for each contract topic, in :data:`mm_description.topics.ALL` order, the name
    it is recorded under, ``""`` to skip it.
    """

    output: str
    topic_names: tuple[tuple[Topic, str], ...]
    chunk_size: int = 4 * 1024 * 1024
    flush_period: float = 1.0
    max_bagfile_duration: float = 300.0
    max_bagfile_size: int = 0
    diagnostics_period: float = 1.0
    queue_depth: int = 10_000
    compression: str = "zstd"
    exit_at_run_end: bool = False

    def __post_init__(self) -> None:
        if not self.output:
            raise ConfigError("output", self.output, "a non-empty directory path")
        for parameter in NUMERIC_PARAMETERS:
            value = getattr(self, parameter.name)
            if not parameter.low <= value <= parameter.high:
                low, high = (f"{v:g}" if parameter.kind is float else str(v) for v in (parameter.low, parameter.high))
                raise ConfigError(parameter.name, value, f"[{low}, {high}] {parameter.unit}")
        if self.compression not in COMPRESSIONS:
            raise ConfigError("compression", self.compression, " | ".join(COMPRESSIONS))
        seen: dict[str, str] = {}
        for topic, name in self.topic_names:
            parameter = topic_parameter(topic)
            if not name:
                if topic is topics.CLOCK:
                    raise ConfigError(parameter, name, "an absolute topic name (the clock sets log time)")
                continue
            if not name.startswith("/") or name.endswith("/") or " " in name:
                raise ConfigError(parameter, name, "an absolute topic name such as /odom, or '' to skip")
            if name in seen:
                raise ConfigError(parameter, name, f"a name not already used by {seen[name]}")
            seen[name] = parameter


class Recorder(Node):
    """The ``recorder`` node: raw subscriptions → :class:`~mm_bringup.bag.BagWriter`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)  # type: ignore[arg-type]
        # Sim time by default; a command-line or params-file value (or a constructor override) wins.
        if "use_sim_time" not in self._parameter_overrides:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self._writer: BagWriter | None = None
        self._failure = ""  # why recording stopped, once a write failed
        self.config = self._read_parameters()
        self._clock_ns = 0
        #: Completed at the end of the run (exit_at_run_end): the bag holds every tick the bridge reported.
        self.finished: Future = Future()
        self._run_end_ticks: int | None = None
        self._run_end_want: dict[str, int] = {}
        self._run_end_timer: Any = None
        per_tick = {*PER_TICK_TOPICS, topics.PLATFORM_DESIRED_VELOCITY.name}
        self._per_tick_names = tuple(n for t, n in self.config.topic_names if n and t.name in per_tick)
        self._writer = BagWriter(
            self.config.output,
            chunk_size=self.config.chunk_size,
            flush_period=self.config.flush_period,
            max_bagfile_duration=self.config.max_bagfile_duration,
            max_bagfile_size=self.config.max_bagfile_size,
            compression=self.config.compression,  # type: ignore[arg-type]
        )
        self._raw_subscriptions: list[tuple[str, Subscription]] = []
        for topic, name in self.config.topic_names:
            if not name:
                continue
            self._writer.add_topic(name, topic.type, offered_qos_profiles=[QosProfile.from_topic(topic)])
            qos = contract_qos(topic, depth=max(topic.depth, self.config.queue_depth))
            if topic is topics.CLOCK:
                callback = self._make_clock_callback(name, topic.type)
            elif topic is topics.DIAGNOSTICS and self.config.exit_at_run_end:
                callback = self._make_diagnostics_callback(name, topic.type)
            else:
                callback = self._make_callback(name, topic.type)
            self._raw_subscriptions.append(
                (name, self.create_subscription(message_class(topic.type), name, callback, qos, raw=True))
            )
        diagnostics_name = dict((t.name, n) for t, n in self.config.topic_names).get(topics.DIAGNOSTICS.name)
        self._diagnostics = self.create_publisher(
            DiagnosticArray,
            diagnostics_name or topics.DIAGNOSTICS.name,
            contract_qos(topics.DIAGNOSTICS),
        )
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(self.config.flush_period, self._on_flush_timer, clock=wall)
        self._diagnostics_timer = self.create_timer(
            self.config.diagnostics_period, self._on_diagnostics_timer, clock=wall
        )
        self.get_logger().info(
            f"recording {len(self._raw_subscriptions)} topics to {self._writer.path} "
            f"(log time = latest /clock, flush every {self.config.flush_period} s)"
        )

    # ------------------------------------------------------------------ parameters

    def _read_parameters(self) -> RecorderConfig:
        def declare(name: str, default: object, description: str, **ranges: object) -> object:
            descriptor = ParameterDescriptor(description=description, read_only=True, **ranges)  # type: ignore[arg-type]
            return self.declare_parameter(name, default, descriptor).value

        output = declare(
            "output",
            "",
            "Bag directory to create (must not exist or be empty); '' = rosbag2_YYYY_MM_DD-HH_MM_SS.",
        )
        topic_names = []
        for topic in topics.ALL:
            name = declare(
                topic_parameter(topic),
                topic.name,
                f"Name under which the contract topic {topic.name} ({topic.type}) is recorded; '' skips it.",
            )
            topic_names.append((topic, str(name)))
        numbers: dict[str, Any] = {}
        for parameter in NUMERIC_PARAMETERS:
            if parameter.kind is int:
                ranges: dict[str, object] = {"integer_range": [
                    IntegerRange(from_value=int(parameter.low), to_value=int(parameter.high), step=0)]}
            else:
                ranges = {"floating_point_range": [
                    FloatingPointRange(from_value=parameter.low, to_value=parameter.high, step=0.0)]}
            default = getattr(RecorderConfig, parameter.name)
            numbers[parameter.name] = parameter.kind(declare(parameter.name, default, parameter.description, **ranges))
        compression = declare(
            "compression",
            RecorderConfig.compression,
            "MCAP chunk compression: zstd | lz4 | none.",
            additional_constraints="one of: zstd, lz4, none",
        )
        exit_at_run_end = declare(
            "exit_at_run_end",
            RecorderConfig.exit_at_run_end,
            "End the process once the bag holds every tick of the bridge's last /diagnostics report (for a launch).",
        )
        return RecorderConfig(
            output=str(output) or default_output(),
            topic_names=tuple(topic_names),
            compression=str(compression),
            exit_at_run_end=bool(exit_at_run_end),
            **numbers,
        )

    # ------------------------------------------------------------------ callbacks

    def _make_callback(self, name: str, type_name: str) -> Callable[[bytes], None]:
        def on_message(raw: bytes) -> None:
            self._write(name, type_name, raw)

        return on_message

    def _make_clock_callback(self, name: str, type_name: str) -> Callable[[bytes], None]:
        def on_clock(raw: bytes) -> None:
            stamp = deserialize_message(raw, ClockMsg).clock
            self._clock_ns = stamp_to_ns(stamp)
            self._write(name, type_name, raw)

        return on_clock

    def _make_diagnostics_callback(self, name: str, type_name: str) -> Callable[[bytes], None]:
        def on_diagnostics(raw: bytes) -> None:
            self._write(name, type_name, raw)
            if self._run_end_ticks is None:
                for status in deserialize_message(raw, DiagnosticArray).status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.name == BRIDGE and values.get(FINISHED) == "1" and values.get(TICKS, "").isdigit():
                        self._on_run_end(int(values[TICKS]), published={
                            k[len(PUBLISHED):]: int(v) for k, v in values.items()
                            if k.startswith(PUBLISHED) and v.isdigit()})

        return on_diagnostics

    def _on_run_end(self, ticks: int, *, published: dict[str, int] | None = None) -> None:
        """The bridge has stepped its last tick (`ticks`; `published`: messages per topic, fewer than `ticks` in
        real time, where a late tick publishes the newest state only): end once the bag holds them all."""
        self._run_end_ticks = ticks
        published = published or {}
        # Real time (fewer published than ticks): only the bridge's own topics are one message per published tick.
        lockstep = all(n == ticks for n in published.values())
        self._run_end_want = {n: published.get(n, ticks if lockstep else 0) for n in self._per_tick_names}
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._run_end_timer = self.create_timer(RUN_END_DRAIN_S, lambda: self._end_run(timed_out=True), clock=wall)
        self._check_run_end()

    def _check_run_end(self) -> None:
        counts = self.counts
        want = self._run_end_want
        if all(counts.get(n, 0) >= want[n] for n in self._per_tick_names if counts.get(n, 0) > 0):
            self._end_run(timed_out=False)

    def _end_run(self, *, timed_out: bool) -> None:
        if self.finished.done():
            return
        if self._run_end_timer is not None:
            self._run_end_timer.cancel()
        if timed_out:
            counts = self.counts
            want = self._run_end_want
            short = {n: f"{counts.get(n, 0)} of {want[n]}" for n in self._per_tick_names
                     if 0 < counts.get(n, 0) < want[n]}
            self.get_logger().warning(f"the run ended; the bag misses ticks of {short} "
                                      f"(waited {RUN_END_DRAIN_S} s)")
        self.finished.set_result(True)

    def _write(self, name: str, type_name: str, raw: bytes) -> None:
        """Append one message to the bag, unless recording has failed (then it is dropped: see _fail)."""
        if self._writer is None or self._writer.closed or self._failure:
            return
        try:
            self._writer.write(name, type_name, raw, self._clock_ns)
        except (BagError, OSError) as exc:
            self._fail(exc)
        if self._run_end_ticks is not None:
            self._check_run_end()

    def _fail(self, exc: Exception) -> None:
        """Stop recording after a write error (disk full, a file that cannot be created): said once on the log,
        then on every /diagnostics report (level ERROR); the node stays up, the bag keeps what was written."""
        self._failure = str(exc)
        self.get_logger().error(f"recording stopped: {exc}")

    def _on_flush_timer(self) -> None:
        if self._writer is None or self._writer.closed or self._failure:
            return
        try:
            self._writer.flush()
        except (BagError, OSError) as exc:
            self._fail(exc)

    def _on_diagnostics_timer(self) -> None:
        if self._writer is None:
            return
        values: dict[str, object] = dict(self._writer.counts)
        values.update({f"{topics.MATCHED_PUBLISHERS}{name}": subscription.get_publisher_count()
                       for name, subscription in self._raw_subscriptions})
        values.update(messages_total=self._writer.message_count, messages_flushed=self._writer.flushed_message_count,
                      log_time_ns=self._clock_ns, files=len(self._writer.files), output=self._writer.path)
        self._diagnostics.publish(diagnostics_msg(
            name=NODE_NAME, level=DiagnosticStatus.ERROR if self._failure else DiagnosticStatus.OK,
            message=(f"recording stopped: {self._failure}" if self._failure
                     else f"{self._writer.message_count} messages recorded"),
            values=values, stamp_ns=self.get_clock().now().nanoseconds))

    # ------------------------------------------------------------------ shutdown

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded so far, per topic."""
        return {} if self._writer is None else self._writer.counts

    def close_bag(self) -> None:
        """Finalize the bag (idempotent): last chunk, summary, ``metadata.yaml``."""
        writer, self._writer = self._writer, None
        if writer is None or writer.closed:
            return
        writer.close()
        text = f"bag finalized: {writer.path}, {writer.message_count} messages {writer.counts}"
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after a signal the context is shut down and /rosout is gone
            print(f"[{NODE_NAME}] {text}", file=sys.stderr)

    def destroy_node(self) -> None:
        """Finalize the bag, then destroy the node."""
        self.close_bag()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``recorder``: record until SIGINT/SIGTERM, then finalize the bag.

    The recorder is a :mod:`mm_bringup.nodes.container` hosting this one node: rclpy's C++
    EventsExecutor, and the signals handled by the container (the executor stops between two
    callbacks, then the bag is finalized with everything taken), not by rclpy."""
    from mm_bringup.nodes.container import main as container_main  # noqa: PLC0415 - container imports this module

    argv = list(sys.argv if args is None else args)
    return container_main([argv[0] if argv else NODE_NAME, "--nodes", NODE_NAME, *argv[1:]])


if __name__ == "__main__":
    sys.exit(main())
