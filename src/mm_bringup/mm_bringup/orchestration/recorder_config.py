"""The recorder's parameters: their schema and one frozen, validated config (no ROS).

:data:`PARAMETERS` says what each parameter of the ``recorder`` node is, once (read at start, read-only);
the node declares them from it and builds a :class:`RecorderConfig`. What splitting, flushing and the
queue depth cost and bound: :mod:`mm_bringup.nodes.recorder` and docs/reliability.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from mm_description import topics
from mm_description.errors import ConfigError
from mm_description.schema import TOPIC_NAME_MAX, ParamSpec, ParamType, Schema, check_topic_name
from mm_description.topics import Topic

NODE_NAME = "recorder"
COMPRESSIONS = ("zstd", "lz4", "none")


def topic_parameter(topic: Topic) -> str:
    """Name of the parameter that renames `topic`: ``topics.`` + its default name, '/' → '.'."""
    return "topics." + topic.name.strip("/").replace("/", ".")


def default_output() -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` (local time), the directory name ``ros2 bag record`` uses."""
    return datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def _recorded_name_text(topic: Topic) -> str:
    """What the parameter naming `topic` in the bag allows, in words."""
    return (f"an absolute ROS 2 topic name (/a/b: tokens of A-Z, a-z, 0-9 and '_', none starting with a digit, "
            f"at most {TOPIC_NAME_MAX} characters), unique" + ("" if topic is topics.CLOCK else ", or '' to skip"))


def _recorded_name_check(topic: Topic) -> Callable[[str], str]:
    """The check of the parameter naming `topic` in the bag: '' skips it (not the clock), else an absolute name."""
    field, allowed = topic_parameter(topic), _recorded_name_text(topic)

    def check(name: str) -> str:
        if not name and topic is not topics.CLOCK:
            return name
        return check_topic_name(field, name, allowed=allowed, absolute=True)

    return check


D, I, S, B = ParamType.DOUBLE, ParamType.INTEGER, ParamType.STRING, ParamType.BOOL  # noqa: E741 - the tables' type letters

#: Every parameter of the recorder, once.
PARAMETERS = Schema(NODE_NAME, (
    ParamSpec("output", S, "", "bag directory to create (must not exist or be empty); '' = "
              "rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory, as `ros2 bag record` names it"),
    *(ParamSpec(topic_parameter(t), S, t.name, f"name under which the contract topic {t.name} ({t.type}) is recorded"
                + ("; the clock sets log time" if t is topics.CLOCK else "; '' skips it"),
                allowed_text=_recorded_name_text(t), check=_recorded_name_check(t))
      for t in topics.ALL),
    ParamSpec("chunk_size", I, 4 * 1024 * 1024, "MCAP chunk size: a chunk is closed when its messages reach it "
              "(at 4 MiB the flush period closes most chunks: a 500 Hz run writes about 330 kB per second of sim "
              "time)", "bytes", (1024, 64 * 1024 * 1024)),
    ParamSpec("flush_period", D, 1.0, "wall-clock period of closing the chunk in progress; bounds what a SIGKILL "
              "loses", "s", (0.05, 60.0)),
    ParamSpec("max_bagfile_duration", D, 300.0, "split the bag into a new file once a file spans this much log "
              "(sim) time; 0 = never (`ros2 bag record --max-bag-duration`)", "s", (0.0, 86_400.0)),
    ParamSpec("max_bagfile_size", I, 0, "split the bag into a new file once a file's data reaches this size; "
              "0 = never (`ros2 bag record --max-bag-size`)", "bytes", (0, 2**62)),
    ParamSpec("diagnostics_period", D, 1.0, "wall-clock period of the per-topic counts published on /diagnostics",
              "s", (0.05, 60.0)),
    ParamSpec("queue_depth", I, 10_000, "history depth of each subscription (keep-last), against bursts",
              "messages", (1, 100_000)),
    ParamSpec("compression", S, "zstd", "MCAP chunk compression", choices=COMPRESSIONS),
    ParamSpec("exit_at_run_end", B, False, "end the process once the bag holds every tick of the bridge's last "
              "/diagnostics report (for a launch)"),
))


@dataclass(frozen=True)
class RecorderConfig:
    """Validated parameters of the recorder (:data:`PARAMETERS` gives units and ranges).

    `topic_names`: for each contract topic, in :data:`mm_description.topics.ALL` order, the name
    it is recorded under, ``""`` to skip it.
    """

    output: str
    topic_names: tuple[tuple[Topic, str], ...]
    chunk_size: int = PARAMETERS.default("chunk_size")
    flush_period: float = PARAMETERS.default("flush_period")
    max_bagfile_duration: float = PARAMETERS.default("max_bagfile_duration")
    max_bagfile_size: int = PARAMETERS.default("max_bagfile_size")
    diagnostics_period: float = PARAMETERS.default("diagnostics_period")
    queue_depth: int = PARAMETERS.default("queue_depth")
    compression: str = PARAMETERS.default("compression")
    exit_at_run_end: bool = PARAMETERS.default("exit_at_run_end")

    def __post_init__(self) -> None:
        if not self.output:
            raise ConfigError("output", self.output, "a non-empty directory path")
        PARAMETERS.check_fields(self)
        seen: dict[str, str] = {}
        for topic, name in self.topic_names:
            parameter = topic_parameter(topic)
            if not name:
                if topic is topics.CLOCK:
                    raise ConfigError(parameter, name, "an absolute topic name (the clock sets log time)")
                continue
            _recorded_name_check(topic)(name)
            if name in seen:
                raise ConfigError(parameter, name, f"a name not already used by {seen[name]}")
            seen[name] = parameter

    @classmethod
    def from_parameters(cls, values: dict[str, Any]) -> RecorderConfig:
        """From the node's validated parameter values (:data:`PARAMETERS` names)."""
        topic_names = tuple((t, str(values[topic_parameter(t)])) for t in topics.ALL)
        return cls(output=str(values["output"]) or default_output(), topic_names=topic_names,
                   **{k: v for k, v in values.items() if k != "output" and not k.startswith("topics.")})
