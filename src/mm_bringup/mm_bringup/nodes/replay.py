"""rclpy shell ``replay``: republish a bag in log-time order, with ``/clock`` from its log times.

Usage::

    replay BAG_DIR [--rate R] [--topics T [T ...]] [--loop] [--no-clock]
                   [--wait-for-subscribers] [--wait-timeout S] [--ack-timeout S]
                   [--ros-args ...]

Each message is republished as its exact recorded bytes (``Publisher.publish`` accepts
serialized ``bytes``), on its recorded topic and type, with the QoS stored in the bag
(reliability, durability; keep-last depth at least 10). Message ``i`` is published at wall time
``start + (log_time_i - log_time_0) / R``; ``--rate inf`` publishes as fast as possible.

Clock. Before the first message of every new log time ``t`` the node publishes
``rosgraph_msgs/Clock(t)`` on ``/clock`` (sim time), so nodes with ``use_sim_time`` see the
recorded time line; the bag's own ``/clock`` topic is then not replayed (the recorder logs every
message at the latest ``/clock``, so its recorded clock values are exactly these log times).
``--no-clock`` replays the recorded ``/clock`` messages instead (if selected) and adds none.

Waiting uses the executor (``spin_once`` with a timeout until the next message is due), not
sleeps, so the node stays responsive; SIGINT/SIGTERM stop it cleanly.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from mm_bringup.bag import BagInfo, QosProfile, bag_info, parse_offered_qos, read_messages
from mm_bringup.nodes import message_class, rclpy_qos
from mm_description import topics
from mm_description.errors import ConfigError, MmError
from mm_description.schema import ParamSpec, ParamType, Schema
from mm_description.runtime.process import try_shutdown
from mm_description.runtime.qos import contract_qos, wait_for_acks
from mm_description.runtime.stamps import ns_to_stamp

NODE_NAME = "replay"

_INF = (0.0, math.inf)
#: The replay's options (command-line, not ROS parameters): defaults, ranges and help, once.
OPTIONS = Schema(NODE_NAME, (
    ParamSpec("rate", ParamType.DOUBLE, 1.0, "speed factor; inf = unpaced", "-", _INF, low_open=True, finite=False,
              allowed_text="> 0 (inf: as fast as possible)"),
    ParamSpec("loop", ParamType.BOOL, False, "replay again and again until stopped"),
    ParamSpec("clock", ParamType.BOOL, True, "publish /clock from the log times (--no-clock: do not)"),
    ParamSpec("wait_for_subscribers", ParamType.BOOL, False, "wait until every topic has a subscriber before "
              "starting"),
    ParamSpec("wait_timeout", ParamType.DOUBLE, 10.0, "longest such wait", "s", _INF, finite=False,
              allowed_text=">= 0 s"),
    ParamSpec("ack_timeout", ParamType.DOUBLE, 1.0, "at the end, longest wait for acknowledgements", "s", _INF,
              finite=False, allowed_text=">= 0 s"),
))


@dataclass(frozen=True)
class ReplayOptions:
    """What to replay and how.

    `bag`: bag directory. `rate`: replay speed factor (2 = twice as fast; ``inf`` = no pacing).
    `topics`: topics to replay, None = all. `loop`: start again at the end. `clock`: publish
    ``/clock`` from the log times. `wait_for_subscribers`: before starting, wait until every
    publisher has a subscriber, at most `wait_timeout` [s] of wall time. `ack_timeout`: at the
    end, longest wait for reliable readers to acknowledge everything [s].
    """

    bag: Path
    rate: float = OPTIONS["rate"].default
    topics: tuple[str, ...] | None = None
    loop: bool = OPTIONS["loop"].default
    clock: bool = OPTIONS["clock"].default
    wait_for_subscribers: bool = OPTIONS["wait_for_subscribers"].default
    wait_timeout: float = OPTIONS["wait_timeout"].default
    ack_timeout: float = OPTIONS["ack_timeout"].default

    def __post_init__(self) -> None:
        for name in OPTIONS:
            OPTIONS[name].validate(getattr(self, name))


def parse_args(argv: Sequence[str], *, prog: str = "replay") -> ReplayOptions:
    """Options from the command line (without the program name and ROS arguments); `prog` names the program in
    the usage and in errors (``mm replay`` when `mm` runs it)."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="rosbag2 directory (metadata.yaml + .mcap)")
    def help_of(name: str) -> str:
        spec = OPTIONS[name]
        unit = f" [{spec.unit}]" if spec.unit not in ("", "-") else ""
        return f"{spec.description}{unit}; {spec.allowed} (default {spec.default:g})"

    parser.add_argument("--rate", type=float, default=OPTIONS["rate"].default, help=help_of("rate"))
    parser.add_argument("--topics", nargs="+", default=None, help="only these topics (default all)")
    parser.add_argument("--loop", action="store_true", help=OPTIONS["loop"].description)
    parser.add_argument("--no-clock", dest="clock", action="store_false", help=OPTIONS["clock"].description)
    parser.add_argument("--wait-for-subscribers", action="store_true", help=OPTIONS["wait_for_subscribers"].description)
    parser.add_argument("--wait-timeout", type=float, default=OPTIONS["wait_timeout"].default,
                        help=help_of("wait_timeout"))
    parser.add_argument("--ack-timeout", type=float, default=OPTIONS["ack_timeout"].default,
                        help=help_of("ack_timeout"))
    ns = parser.parse_args(list(argv))
    return ReplayOptions(
        bag=ns.bag,
        rate=ns.rate,
        topics=tuple(ns.topics) if ns.topics else None,
        loop=ns.loop,
        clock=ns.clock,
        wait_for_subscribers=ns.wait_for_subscribers,
        wait_timeout=ns.wait_timeout,
        ack_timeout=ns.ack_timeout,
    )


class Replayer(Node):
    """The ``replay`` node: one publisher per replayed topic, plus ``/clock``."""

    def __init__(self, options: ReplayOptions, *, info: BagInfo | None = None, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)  # type: ignore[arg-type]
        self.options = options
        self.info = bag_info(options.bag) if info is None else info
        wanted = set(self.info.topics) if options.topics is None else set(options.topics)
        unknown = wanted - set(self.info.topics)
        if unknown:
            raise ConfigError("topics", sorted(unknown), f"topics of the bag: {sorted(self.info.topics)}")
        if options.clock:
            wanted.discard(topics.CLOCK.name)  # replaced by the clock made from the log times
        self._topics = tuple(sorted(wanted))
        self._topic_publishers: dict[str, Publisher] = {}
        for name in self._topics:
            topic = self.info.topics[name]
            profiles = parse_offered_qos(topic.offered_qos_profiles) or [QosProfile()]
            self._topic_publishers[name] = self.create_publisher(
                message_class(topic.type), name, rclpy_qos(profiles[0], min_depth=10)
            )
        self._clock_pub = (
            self.create_publisher(Clock, topics.CLOCK.name, contract_qos(topics.CLOCK))
            if options.clock
            else None
        )
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        self.published = 0

    def destroy_node(self) -> None:
        """Shut this node's own executor down, then destroy the node."""
        self._executor.shutdown()
        super().destroy_node()

    def _all_publishers(self) -> list[Publisher]:
        return list(self._topic_publishers.values()) + ([self._clock_pub] if self._clock_pub is not None else [])

    def wait_for_subscribers(self) -> bool:
        """Wait until every publisher has a subscriber (at most `wait_timeout`); True if they do."""
        start = time.monotonic()
        deadline = start + self.options.wait_timeout
        while True:
            missing = [p.topic_name for p in self._all_publishers() if p.get_subscription_count() == 0]
            if not missing:
                self.get_logger().info(f"every topic has a subscriber after {time.monotonic() - start:.2f} s")
                return True
            if time.monotonic() >= deadline:
                self.get_logger().warning(f"no subscriber after {self.options.wait_timeout} s on {missing}")
                return False
            self._executor.spin_once(timeout_sec=0.02)

    def _wait_until(self, wall_time: float) -> None:
        """Serve the executor until the monotonic wall time `wall_time` [s]."""
        while True:
            remaining = wall_time - time.monotonic()
            if remaining <= 0:
                return
            self._executor.spin_once(timeout_sec=remaining)

    def play_once(self) -> int:
        """Replay the bag once, paced by `rate`; return the number of messages published."""
        count = 0
        last_clock: int | None = None
        start_wall = time.monotonic()
        first_log: int | None = None
        for message in read_messages(self.options.bag, topics=self._topics):
            if first_log is None:
                first_log = message.log_time_ns
            if math.isfinite(self.options.rate):
                self._wait_until(start_wall + (message.log_time_ns - first_log) * 1e-9 / self.options.rate)
            if not self.context.ok():
                break
            if self._clock_pub is not None and (last_clock is None or message.log_time_ns > last_clock):
                self._clock_pub.publish(Clock(clock=ns_to_stamp(message.log_time_ns)))
                last_clock = message.log_time_ns
            self._topic_publishers[message.topic].publish(message.data)
            count += 1
        self.published += count
        return count

    def run(self) -> int:
        """Wait for subscribers if asked, replay (again and again with `loop`), let readers ack."""
        if self.options.wait_for_subscribers:
            self.wait_for_subscribers()
        while True:
            count = self.play_once()
            self.get_logger().info(f"replayed {count} messages from {self.options.bag}")
            if not self.options.loop or not self.context.ok() or count == 0:
                break
        for topic in wait_for_acks(self._all_publishers(), self.options.ack_timeout):
            self.get_logger().debug(f"{topic}: not every message acknowledged yet")
        return self.published


def program_name(argv: Sequence[str]) -> str:
    """The program's name for usage and errors: the last part of ``argv[0]`` (``replay`` for ``.../bin/replay`` and
    ``.../replay.py``, ``mm replay`` as `mm` gives it); ``replay`` when there is none."""
    return Path(argv[0]).name.removesuffix(".py") if argv and argv[0] else "replay"


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``replay``; exit status 0 on success, 2 on a bad bag or option. The first argument is the
    program's name, as in :data:`sys.argv` (``mm replay`` when `mm` runs it): usage and errors give it."""
    argv = list(sys.argv if args is None else args)
    prog = program_name(argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.ALL)
    node: Replayer | None = None
    code = 0
    try:
        options = parse_args(remove_ros_args(argv)[1:], prog=prog)
        node = Replayer(options)
        node.run()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal can shut the context down while the executor builds its wait set; rcl then
        # reports an invalid context (RCLError) instead of ExternalShutdownException.
        if rclpy.ok():
            raise
    except MmError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
