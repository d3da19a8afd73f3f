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

Parameters (read at start, read-only): :data:`mm_bringup.orchestration.recorder_config.PARAMETERS`, tabled in the
package README; ``use_sim_time`` defaults to true for this node. Splitting (``max_bagfile_duration``,
``max_bagfile_size``, as ``ros2 bag record``'s): a file is left once it spans the duration of log time,
or once its data on disk reaches the size (it ends past it by at most a chunk and its summary). The bag
goes on in ``<name>_1.mcap``, ``<name>_2.mcap``, ... each finalized as it is left, so it opens alone.
Duration needs ``/clock`` to advance. Splitting bounds the recorder's memory: the MCAP writer keeps an
index of about 1.2 kB per closed chunk until its file is finalized, and a chunk closes about every
``flush_period`` of wall time (4.3 MB in an hour-long unsplit run). 300 s of sim keeps it under about
1 MB down to 0.35x real time. The process's mmap threshold is held
(:func:`mm_description.runtime.allocator.hold_mmap_threshold`), so the chunk buffers do not raise its RSS in
steps. ``queue_depth`` bounds how far the recorder may fall behind: a reader's history overwrites
samples not yet taken (10 s of a 1 kHz topic at the default; the writers' own depth (10000,
``mm_description.topics``) only holds samples not yet acknowledged, which DDS does on receipt, not
when the recorder takes them). A loss is counted by ``mm run``.

End of the run (:class:`mm_description.runtime.hosted.RunRecorder`). With ``exit_at_run_end``, once the bridge's
last ``/diagnostics`` report (``finished``) has arrived, and in a process that also hosts the bridge once
it has stepped its last tick (:meth:`Recorder.drain`): when the bag holds its ``ticks`` messages of every
per-tick topic recorded (:data:`mm_bringup.orchestration.graph.PER_TICK_TOPICS` and the desired velocity, those with at
least one message; in real time, where a late tick publishes the newest state only, the
``published.<topic>`` messages of the bridge's topics), or once those counts have not grown for
:data:`RUN_END_IDLE_S` of wall time (a loss, warned), `finished` completes; the process then finalizes the
bag and exits 0.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from mm_bringup.bag import BagError, BagWriter, QosProfile
from mm_bringup.orchestration.graph import PER_TICK_TOPICS
from mm_bringup.nodes import message_class
from mm_bringup.orchestration.recorder_config import NODE_NAME, PARAMETERS, RecorderConfig
from mm_description import topics
from mm_description.runtime.allocator import hold_mmap_threshold
from mm_description.runtime.hosted import Progress, done_or_stalled
from mm_description.runtime.parameters import declare_schema
from mm_description.runtime.diagnostics import diagnostics_msg
from mm_description.runtime.process import host
from mm_description.runtime.qos import contract_qos
from mm_description.runtime.stamps import cdr_stamp_ns, stamp_to_ns

#: With exit_at_run_end, or after drain(): the wait for the bridge's last ticks ends when the per-tick counts have
#: not grown for this many wall seconds (a recorder behind the bridge on a loaded machine is waited for).
RUN_END_IDLE_S = 3.0
#: How often [s] of wall time the recorder looks whether its counts have stalled after the bridge's end.
RUN_END_POLL_S = 0.25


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
        #: Completed at the end of the run (exit_at_run_end, or drain()): the bag holds every tick of the bridge.
        self.finished: Future = Future()
        self._run_end_ticks: int | None = None
        self._run_end_want: dict[str, int] = {}
        self._run_end_timer: Any = None
        per_tick = {*PER_TICK_TOPICS, topics.PLATFORM_DESIRED_VELOCITY.name}
        self._per_tick_names = tuple(n for t, n in self.config.topic_names if n and t.name in per_tick)
        # chunk buffers mapped and unmapped: a flat RSS (mm_description.runtime.allocator)
        if not hold_mmap_threshold():
            self.get_logger().debug("no glibc mallopt: the allocator keeps its own mmap threshold")
        self._writer = BagWriter(
            self.config.output,
            chunk_size=self.config.chunk_size,
            flush_period=self.config.flush_period,
            max_bagfile_duration=self.config.max_bagfile_duration,
            max_bagfile_size=self.config.max_bagfile_size,
            compression=self.config.compression,  # type: ignore[arg-type]
        )
        try:  # a failure while subscribing leaves a finalized (empty) bag, not a broken one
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
        except BaseException:
            self._writer.close()
            raise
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
        return RecorderConfig.from_parameters(declare_schema(self, PARAMETERS.values()))

    # ------------------------------------------------------------------ callbacks

    def _make_callback(self, name: str, type_name: str) -> Callable[[bytes], None]:
        def on_message(raw: bytes) -> None:
            self._write(name, type_name, raw)

        return on_message

    def _make_clock_callback(self, name: str, type_name: str) -> Callable[[bytes], None]:
        def on_clock(raw: bytes) -> None:
            ns = cdr_stamp_ns(raw)
            self._clock_ns = stamp_to_ns(deserialize_message(raw, ClockMsg).clock) if ns is None else ns
            self._write(name, type_name, raw)

        return on_clock

    def _make_diagnostics_callback(self, name: str, type_name: str) -> Callable[[bytes], None]:
        def on_diagnostics(raw: bytes) -> None:
            self._write(name, type_name, raw)
            if self._run_end_ticks is None:
                for status in deserialize_message(raw, DiagnosticArray).status:
                    values = {kv.key: kv.value for kv in status.values}
                    if (status.name == topics.BRIDGE_STATUS and values.get(topics.FINISHED) == "1"
                            and values.get(topics.TICKS, "").isdigit()):
                        published = {k[len(topics.PUBLISHED):]: int(v) for k, v in values.items()
                                     if k.startswith(topics.PUBLISHED) and v.isdigit()}
                        ticks = int(values[topics.TICKS])
                        self._on_run_end(ticks, published=published,
                                         realtime=any(n != ticks for n in published.values()))

        return on_diagnostics

    def drain(self, end: Progress) -> None:
        """The bridge has ended at `end` (a process that hosts both): complete `finished` once the bag holds every
        per-tick message of it (mm_description.runtime.hosted.RunRecorder)."""
        if self._run_end_ticks is None:
            self._on_run_end(end.ticks, published=dict(end.published), realtime=end.realtime)

    def recorded(self) -> dict[str, int]:
        """Messages recorded so far, per topic (mm_description.runtime.hosted.RunRecorder)."""
        return self.counts

    def _on_run_end(self, ticks: int, *, published: dict[str, int], realtime: bool) -> None:
        """The bridge has stepped its last tick (`ticks`; `published`: messages per topic, fewer than `ticks` in
        real time, where a late tick publishes the newest state only): end once the bag holds them all."""
        self._run_end_ticks = ticks
        # Real time: only the bridge's own topics are one message per published tick.
        self._run_end_want = {n: published.get(n, 0 if realtime else ticks) for n in self._per_tick_names}
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        stalled = done_or_stalled(self.finished.done, lambda: sum(self.counts.get(n, 0) for n in self._per_tick_names),
                                  idle_s=RUN_END_IDLE_S)

        def on_timer() -> None:
            if stalled():
                self._end_run(timed_out=True)

        self._run_end_timer = self.create_timer(RUN_END_POLL_S, on_timer, clock=wall)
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
                                      f"(none arrived for {RUN_END_IDLE_S} s)")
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

    def finalize(self) -> None:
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
        self.finalize()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``recorder``: record until SIGINT/SIGTERM (or the run's end), then finalize the bag.

    The process hosts this one node (:func:`mm_description.runtime.process.host`, as the container does): rclpy's
    C++ EventsExecutor, and the signals handled in Python (the executor stops between two callbacks, then the
    bag is finalized with everything taken), not by rclpy."""
    argv = list(sys.argv if args is None else args)
    return host([Recorder], argv, prog=NODE_NAME)


if __name__ == "__main__":
    sys.exit(main())
