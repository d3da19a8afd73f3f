"""rosbag2-compatible MCAP bags: write, read, summarize and recover them, without ROS.

A bag is a rosbag2 directory ``DIR/`` holding ``DIR/<name>_0.mcap`` (and ``<name>_1.mcap``, ...
once it splits, as rosbag2's ``max_bagfile_size`` and ``max_bagfile_duration`` split) and
``DIR/metadata.yaml`` (rosbag2 metadata version 8), as docs/design.md §3 "Recording" and §6 describe,
so that ``ros2 bag``, Foxglove and the ``rosbags`` library open it:

- MCAP profile ``ros2``; one schema per message type, named ``pkg/msg/Type``, encoding
  ``ros2msg``, data = the full definition text (:func:`message_definition`);
- one channel per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles``
  (the YAML string rosbag2 writes) and ``topic_type_hash`` (``RIHS01_...``);
- small chunks: a chunk is closed when it holds `chunk_size` bytes or when `flush_period` seconds
  of wall time have passed since the last one, and every closed chunk is handed to the operating
  system at once, so a writer killed with SIGKILL loses at most about `flush_period` seconds;
  :func:`recover` rebuilds such a bag from its complete chunks;
- a ``rosbag2`` metadata record (``serialized_metadata``, ``ROS_DISTRO``) inside the MCAP, as
  rosbag2's MCAP storage plugin writes it.

Messages are stored as the exact CDR bytes given to :meth:`BagWriter.write` (never
re-serialized). All times are integers in nanoseconds.

This module imports no ROS package: message definitions and type hashes are read from the
``.msg`` and ``.json`` files under ``$AMENT_PREFIX_PATH/share/<pkg>/msg/``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import heapq
import json
import math
import os
import re
import shutil
import struct
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum
from functools import lru_cache
from glob import escape as glob_escape
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal, NamedTuple

from numpy.typing import NDArray

import lz4.frame
import numpy as np
import yaml
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType
from mcap.writer import Writer as _McapWriter

from mm_description.errors import MmError
from mm_description.topics import Durability, Topic

__all__ = [
    "BagDamagedError",
    "BagError",
    "BagExistsError",
    "BagInfo",
    "BagMessage",
    "BagUsageError",
    "BagWriter",
    "DurabilityPolicy",
    "History",
    "Liveliness",
    "MessageDefinitionError",
    "QosProfile",
    "RecoveryReport",
    "Reliability",
    "TopicInfo",
    "bag_info",
    "dump_offered_qos",
    "message_definition",
    "parse_offered_qos",
    "TopicMessages",
    "read_messages",
    "read_topics",
    "recover",
    "type_description_hash",
]

#: rosbag2 metadata version written to ``metadata.yaml``.
METADATA_VERSION = 8
#: MCAP profile of ROS 2 bags.
PROFILE = "ros2"
#: Library string in the MCAP header.
LIBRARY = f"mm_bringup.bag; {LIBRARY_IDENTIFIER}"
#: ``ros_distro`` written to ``metadata.yaml`` and the ``rosbag2`` MCAP metadata record.
ROS_DISTRO = "jazzy"
#: Separator line between the sections of a ``ros2msg`` definition (80 ``=``).
DEFINITION_SEPARATOR = "=" * 80
#: Builtin field types of the ``.msg`` language (never dependencies).
PRIMITIVE_TYPES: frozenset[str] = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)
#: rmw's "infinite" duration, as rosbag2 writes it into ``offered_qos_profiles`` [ns].
INFINITE_DURATION_NS = 9223372036854775807
_MAX_DEFINITION_DEPTH = 50
_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE_RE = re.compile(rf"^(?:({_NAME})/)?(?:(msg)/)?({_NAME})$")
_FULL_TYPE_RE = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")
_MCAP_SUFFIX = "_0.mcap"


# --------------------------------------------------------------------------------------- errors


class BagError(MmError, OSError):
    """A bag cannot be written, read or recovered."""


class BagExistsError(BagError, FileExistsError):
    """The output directory of a new bag exists and is not empty."""


class BagDamagedError(BagError):
    """A bag has no summary or no ``metadata.yaml`` (its writer was killed): :func:`recover` (`mm recover BAG`)."""


class BagUsageError(BagError, ValueError):
    """A call is invalid: closed writer, topic registered with another type, bad time or data."""


class MessageDefinitionError(BagError, LookupError):
    """A message type's ``.msg`` file is missing from the ament index, or cannot be parsed."""


# ---------------------------------------------------------------------- message definitions


def _ament_prefixes() -> tuple[Path, ...]:
    """Prefixes of ``$AMENT_PREFIX_PATH``, in order (empty entries dropped)."""
    return tuple(Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p)


def _split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → ``(pkg, "msg", Type)``; anything else is an error."""
    match = _FULL_TYPE_RE.match(type_name)
    if match is None:
        raise MessageDefinitionError(
            f"message type {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'"
        )
    package, namespace, name = match.group(1), match.group(2) or "msg", match.group(3)
    if namespace != "msg":
        raise MessageDefinitionError(f"message type {type_name!r}: only 'msg' interfaces are bags' types")
    return package, namespace, name


def _find_share_file(package: str, relative: str, prefixes: tuple[Path, ...]) -> Path | None:
    """First ``<prefix>/share/<package>/<relative>`` that exists, or None."""
    for prefix in prefixes:
        candidate = prefix / "share" / package / relative
        if candidate.is_file():
            return candidate
    return None


@lru_cache(maxsize=512)
def _load_msg(package: str, name: str, prefixes: tuple[Path, ...]) -> tuple[str, tuple[str, ...]]:
    """Text of ``package/msg/name.msg`` and its dependencies (sorted, ``pkg/Type`` form)."""
    path = _find_share_file(package, f"msg/{name}.msg", prefixes)
    if path is None:
        searched = ", ".join(str(p) for p in prefixes) or "(AMENT_PREFIX_PATH is empty)"
        raise MessageDefinitionError(
            f"no definition for {package}/msg/{name}: share/{package}/msg/{name}.msg not found "
            f"under {searched}"
        )
    text = path.read_text(encoding="utf-8")
    dependencies: set[str] = set()
    for number, raw_line in enumerate(text.splitlines(), start=1):
        line = raw_line.strip()
        if not line or line.startswith("#"):
            continue
        type_token = line.split(None, 1)[0]
        # Arrays (T[], T[3], T[<=3]) and bounded strings (string<=8, string<=8[2]) keep only T.
        base = type_token.split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        match = _TYPE_RE.match(base)
        if match is None:
            raise MessageDefinitionError(f"{path}:{number}: cannot read field type {type_token!r}")
        dep_package, dep_name = match.group(1), match.group(3)
        if dep_package is None:
            # A bare name refers to the same package; ROS 1 style "Header" means std_msgs/Header.
            if dep_name == "Header" and _find_share_file(package, "msg/Header.msg", prefixes) is None:
                dep_package = "std_msgs"
            else:
                dep_package = package
        dependencies.add(f"{dep_package}/{dep_name}")
    return text, tuple(sorted(dependencies))


def message_definition(type_name: str, *, prefixes: Sequence[str | os.PathLike[str]] | None = None) -> str:
    """Full ``ros2msg`` definition text of `type_name`, exactly as rosbag2 writes it.

    The type's ``.msg`` text comes first; then, depth first and each once, every dependency:
    a newline, a line of 80 ``=``, ``MSG: pkg/Type`` and that type's ``.msg`` text (dependencies
    of one type in sorted order, as rosbag2's ``LocalMessageDefinitionSource`` does). Builtin
    types (``uint8``, ``string``, ``wstring``...), arrays (``T[]``, ``T[3]``, ``T[<=3]``),
    bounded strings (``string<=8``), constants (``uint8 BOX=1``) and default values
    (``bool read_only false``) are not dependencies.

    `type_name`: ``pkg/msg/Type`` (or ``pkg/Type``). `prefixes`: install prefixes to search
    ``share/<pkg>/msg/`` in; default ``$AMENT_PREFIX_PATH``.

    Raises :class:`MessageDefinitionError` if a ``.msg`` file is missing or unreadable.
    """
    roots = _ament_prefixes() if prefixes is None else tuple(Path(p) for p in prefixes)
    package, _, name = _split_type(type_name)
    seen: set[str] = set()

    def append_recursive(pkg: str, msg: str, depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(f"definition of {type_name} nests deeper than {_MAX_DEFINITION_DEPTH}")
        text, dependencies = _load_msg(pkg, msg, roots)
        parts = [text]
        for dependency in dependencies:
            if dependency in seen:
                continue
            seen.add(dependency)
            dep_package, dep_name = dependency.split("/")
            parts.append(f"\n{DEFINITION_SEPARATOR}\nMSG: {dependency}\n")
            parts.append(append_recursive(dep_package, dep_name, depth - 1))
        return "".join(parts)

    return append_recursive(package, name, _MAX_DEFINITION_DEPTH)


def type_description_hash(type_name: str, *, prefixes: Sequence[str | os.PathLike[str]] | None = None) -> str:
    """REP-2011 type hash ``RIHS01_<64 hex>`` of `type_name`, or ``""`` if it is not installed.

    Read from the ``share/<pkg>/msg/<Type>.json`` file rosidl generates next to the ``.msg``.
    """
    roots = _ament_prefixes() if prefixes is None else tuple(Path(p) for p in prefixes)
    package, namespace, name = _split_type(type_name)
    path = _find_share_file(package, f"msg/{name}.json", roots)
    if path is None:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    wanted = f"{package}/{namespace}/{name}"
    for entry in hashes:
        if isinstance(entry, dict) and entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


# ----------------------------------------------------------------------------------------- QoS


class History(Enum):
    """rmw history policy (``rmw_qos_history_policy_e`` numbering)."""

    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class Reliability(Enum):
    """rmw reliability policy (``rmw_qos_reliability_policy_e`` numbering)."""

    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class DurabilityPolicy(Enum):
    """rmw durability policy (``rmw_qos_durability_policy_e`` numbering)."""

    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class Liveliness(Enum):
    """rmw liveliness policy (``rmw_qos_liveliness_policy_e`` numbering)."""

    SYSTEM_DEFAULT = 0
    AUTOMATIC = 1
    MANUAL_BY_NODE = 2
    MANUAL_BY_TOPIC = 3
    UNKNOWN = 4
    BEST_AVAILABLE = 5


@dataclass(frozen=True)
class QosProfile:
    """QoS offered by one publisher of a topic, as rosbag2 stores it (metadata version 8).

    `depth`: history depth [messages]. `deadline_ns`, `lifespan_ns`,
    `liveliness_lease_duration_ns`: [ns], :data:`INFINITE_DURATION_NS` meaning "infinite".
    """

    history: History = History.KEEP_LAST
    depth: int = 10
    reliability: Reliability = Reliability.RELIABLE
    durability: DurabilityPolicy = DurabilityPolicy.VOLATILE
    deadline_ns: int = INFINITE_DURATION_NS
    lifespan_ns: int = INFINITE_DURATION_NS
    liveliness: Liveliness = Liveliness.AUTOMATIC
    liveliness_lease_duration_ns: int = INFINITE_DURATION_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        if self.depth < 0:
            raise BagUsageError(f"QosProfile.depth = {self.depth!r} is invalid; allowed: >= 0")
        for name in ("deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns"):
            value = getattr(self, name)
            if not 0 <= value <= INFINITE_DURATION_NS:
                raise BagUsageError(f"QosProfile.{name} = {value!r} is invalid; allowed: [0, 2^63 - 1] ns")

    @classmethod
    def from_topic(cls, topic: Topic) -> QosProfile:
        """The QoS the contract (``mm_description.topics``) gives `topic`'s publishers."""
        durability = (
            DurabilityPolicy.TRANSIENT_LOCAL
            if topic.durability is Durability.TRANSIENT_LOCAL
            else DurabilityPolicy.VOLATILE
        )
        return cls(depth=topic.depth, durability=durability)

    def to_dict(self) -> dict[str, object]:
        """The mapping rosbag2 writes for one profile (enums as integers, durations as sec/nsec)."""

        def duration(ns: int) -> dict[str, int]:
            return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

        return {
            "history": self.history.value,
            "depth": self.depth,
            "reliability": self.reliability.value,
            "durability": self.durability.value,
            "deadline": duration(self.deadline_ns),
            "lifespan": duration(self.lifespan_ns),
            "liveliness": self.liveliness.value,
            "liveliness_lease_duration": duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }


def dump_offered_qos(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` YAML string of rosbag2 metadata version 8 (``""`` if none)."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.to_dict() for p in profiles], sort_keys=False, default_flow_style=False).strip()


def _enum_value(enum: type[Enum], value: object, default: Enum) -> Enum:
    """Enum member from rosbag2's integer (v8) or lowercase name (v9) form; `default` if unknown."""
    try:
        if isinstance(value, bool):
            return default
        if isinstance(value, int):
            return enum(value)
        if isinstance(value, str):
            return enum[value.upper()]
    except (KeyError, ValueError):
        return default
    return default


def _duration_ns(value: object) -> int:
    if isinstance(value, dict):
        sec, nsec = value.get("sec", 0), value.get("nsec", 0)
        if isinstance(sec, int) and isinstance(nsec, int):
            return max(0, min(INFINITE_DURATION_NS, sec * 1_000_000_000 + nsec))
    return INFINITE_DURATION_NS


def parse_offered_qos(text: str | Sequence[dict[str, object]]) -> list[QosProfile]:
    """Profiles of an ``offered_qos_profiles`` entry (v8 YAML string or v9 list); ``[]`` if empty.

    Raises :class:`BagError` if the YAML cannot be parsed.
    """
    if not text:
        return []
    if isinstance(text, str):
        try:
            items = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise BagError(f"offered_qos_profiles is not valid YAML: {exc}") from exc
    else:
        items = list(text)
    if not isinstance(items, list):
        raise BagError(f"offered_qos_profiles must be a list of profiles, got {type(items).__name__}")
    profiles = []
    for item in items:
        if not isinstance(item, dict):
            raise BagError(f"offered_qos_profiles entry must be a mapping, got {item!r}")
        depth = item.get("depth", 0)
        profiles.append(
            QosProfile(
                history=_enum_value(History, item.get("history"), History.UNKNOWN),  # type: ignore[arg-type]
                depth=depth if isinstance(depth, int) and depth >= 0 else 0,
                reliability=_enum_value(Reliability, item.get("reliability"), Reliability.UNKNOWN),  # type: ignore[arg-type]
                durability=_enum_value(DurabilityPolicy, item.get("durability"), DurabilityPolicy.UNKNOWN),  # type: ignore[arg-type]
                deadline_ns=_duration_ns(item.get("deadline")),
                lifespan_ns=_duration_ns(item.get("lifespan")),
                liveliness=_enum_value(Liveliness, item.get("liveliness"), Liveliness.UNKNOWN),  # type: ignore[arg-type]
                liveliness_lease_duration_ns=_duration_ns(item.get("liveliness_lease_duration")),
                avoid_ros_namespace_conventions=bool(item.get("avoid_ros_namespace_conventions", False)),
            )
        )
    return profiles


# -------------------------------------------------------------------------------------- writer


@dataclass
class _TopicEntry:
    name: str
    type: str
    channel_id: int
    offered_qos_profiles: str
    type_description_hash: str
    serialization_format: str
    message_count: int = 0


@dataclass
class _FileEntry:
    """One MCAP file of a bag: its name in the bag directory, the log times of its first and last
    message [ns] (None while it has none) and its message count."""

    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int = 0

    def add(self, log_time_ns: int) -> None:
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)
        self.message_count += 1


def _file_name(stem: str, index: int) -> str:
    """rosbag2's name of the bag's file number `index`: ``<stem>_<index>.mcap``."""
    return f"{stem}_{index}.mcap"


def _bagfile_information(topics: Iterable[_TopicEntry], files: Sequence[_FileEntry],
                         ros_distro: str) -> dict[str, object]:
    """The ``rosbag2_bagfile_information`` mapping of rosbag2 metadata version 8 for a bag of `files`."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    duration = max(ends) - start if ends else 0

    def times(first: int | None, last: int | None) -> dict[str, object]:
        return {"starting_time": {"nanoseconds_since_epoch": first or 0},
                "duration": {"nanoseconds": 0 if first is None or last is None else last - first}}

    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": entry.name,
                    "type": entry.type,
                    "serialization_format": entry.serialization_format,
                    "offered_qos_profiles": entry.offered_qos_profiles,
                    "type_description_hash": entry.type_description_hash,
                },
                "message_count": entry.message_count,
            }
            for entry in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {"path": f.path, **times(f.start_ns, f.end_ns), "message_count": f.message_count} for f in files
        ],
        "custom_data": {},
        "ros_distro": ros_distro,
    }


def _write_metadata(bag_dir: Path, info: dict[str, object]) -> None:
    """Write ``bag_dir/metadata.yaml`` holding `info` (atomically: a temporary file, then a rename)."""
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False, default_flow_style=False)
    tmp = bag_dir / "metadata.yaml.tmp"
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(bag_dir / "metadata.yaml")
    except OSError as exc:
        raise BagError(f"cannot write {bag_dir / 'metadata.yaml'}: {exc}") from exc


Compression = Literal["zstd", "lz4", "none"]
_COMPRESSION: dict[str, CompressionType] = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


class BagWriter:
    """Writes one rosbag2 directory: ``path/<name>_0.mcap`` (then ``_1``, ... when it splits) and, on
    :meth:`close`, ``metadata.yaml``.

    Use it as a context manager (``with BagWriter(path) as bag: bag.write(...)``); leaving the
    block, also by an exception, finalizes the bag. Not thread-safe: call it from one thread.

    `path`: bag directory; created; must not exist or be empty unless `overwrite`.
    `name`: file stem, default the directory's name (rosbag2's convention).
    `chunk_size`: a chunk is closed when its messages reach this many bytes [B].
    `flush_period`: a chunk is also closed at the first :meth:`write` or :meth:`flush` at least
    this long after the previous one [s, wall clock]; with a periodic :meth:`flush` this bounds
    what a SIGKILL loses to about `flush_period`.
    `max_bagfile_size` [B] and `max_bagfile_duration` [s of log time]: rosbag2's splitting (its
    storage options of those names; 0 = never). Before a message, if the current file's data on disk
    (its closed chunks, compressed) has reached `max_bagfile_size` bytes, or if the message is more
    than `max_bagfile_duration` after the file's first one, the file is finalized (summary and
    ``rosbag2`` metadata record: every file opens alone) and the next one, holding every schema and
    channel again, is started. As with rosbag2, a file therefore ends past `max_bagfile_size` by at
    most one chunk plus its metadata record and summary. Splitting is what bounds the
    writer's memory: the MCAP writer keeps an index of about 1 kB per closed chunk until its file
    is finalized, and with the flush period a chunk closes about every `flush_period` of wall time.
    `compression`: chunk compression. `ros_distro`: written into the metadata.
    `clock`: monotonic wall clock [s], replaceable for tests. `first_file_index`: the number of the
    first file (``<name>_<first_file_index>.mcap``), to rewrite one file of another bag.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        name: str | None = None,
        chunk_size: int = 256 * 1024,
        flush_period: float = 1.0,
        max_bagfile_size: int = 0,
        max_bagfile_duration: float = 0.0,
        compression: Compression = "zstd",
        overwrite: bool = False,
        ros_distro: str = ROS_DISTRO,
        clock: Callable[[], float] = time.monotonic,
        first_file_index: int = 0,
    ) -> None:
        if chunk_size <= 0:
            raise BagUsageError(f"chunk_size = {chunk_size!r} is invalid; allowed: > 0 bytes")
        if not flush_period > 0:
            raise BagUsageError(f"flush_period = {flush_period!r} is invalid; allowed: > 0 s")
        if isinstance(max_bagfile_size, bool) or not isinstance(max_bagfile_size, int) or max_bagfile_size < 0:
            raise BagUsageError(f"max_bagfile_size = {max_bagfile_size!r} is invalid; allowed: an integer >= 0 bytes "
                                "(0: no splitting)")
        if not (math.isfinite(max_bagfile_duration) and max_bagfile_duration >= 0):
            raise BagUsageError(f"max_bagfile_duration = {max_bagfile_duration!r} is invalid; allowed: a finite "
                                "number >= 0 s (0: no splitting)")
        if compression not in _COMPRESSION:
            raise BagUsageError(f"compression = {compression!r} is invalid; allowed: {sorted(_COMPRESSION)}")
        self._path = Path(path)
        self._name = name if name is not None else self._path.resolve().name
        if not self._name or "/" in self._name:
            raise BagUsageError(f"name = {self._name!r} is invalid; allowed: a non-empty file stem")
        if self._path.exists():
            if not self._path.is_dir():
                raise BagExistsError(f"{self._path} exists and is not a directory")
            if any(self._path.iterdir()):
                if not overwrite:
                    raise BagExistsError(f"{self._path} exists and is not empty; not overwriting a bag")
                for child in self._path.iterdir():
                    if child.is_dir() and not child.is_symlink():
                        shutil.rmtree(child)
                    else:
                        child.unlink()
        try:
            self._path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"cannot create bag {self._path}: {exc}") from exc
        self._chunk_size = chunk_size
        self._flush_period = flush_period
        self._max_file_size = max_bagfile_size
        self._max_file_duration_ns = round(max_bagfile_duration * 1e9)
        self._compression = _COMPRESSION[compression]
        self._ros_distro = ros_distro
        self._clock = clock
        self._schema_texts: dict[str, bytes] = {}
        self._topics: dict[str, _TopicEntry] = {}
        self._files: list[_FileEntry] = []
        self._first_file_index = first_file_index
        self._pending_bytes = 0
        self._last_flush = clock()
        self._message_count = 0
        self._flushed_count = 0
        self._closed = False
        self._open_file()

    # ------------------------------------------------------------------ properties

    @property
    def path(self) -> Path:
        """The bag directory."""
        return self._path

    @property
    def mcap_path(self) -> Path:
        """The MCAP file being written (the last one, once closed)."""
        return self._path / self._files[-1].path

    @property
    def files(self) -> tuple[Path, ...]:
        """Every MCAP file of the bag so far, in order."""
        return tuple(self._path / f.path for f in self._files)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic (every registered topic, zeros included)."""
        return {name: entry.message_count for name, entry in self._topics.items()}

    @property
    def message_count(self) -> int:
        """Messages written so far, all topics."""
        return self._message_count

    @property
    def flushed_message_count(self) -> int:
        """Messages handed to the operating system so far: what a SIGKILL now would not lose."""
        return self._flushed_count

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    # ------------------------------------------------------------------ writing

    def add_topic(
        self,
        topic: str,
        type_name: str,
        *,
        offered_qos_profiles: Sequence[QosProfile] | str = (),
        message_definition_text: str | None = None,
        type_hash: str | None = None,
        serialization_format: str = "cdr",
    ) -> None:
        """Register `topic` of type `type_name` (``pkg/msg/Type``): an MCAP schema and channel.

        Registering a topic again with the same type is a no-op; with another type it raises
        :class:`BagUsageError`. `offered_qos_profiles`: profiles, or the YAML string as found in
        another bag. `message_definition_text`: default :func:`message_definition`.
        `type_hash`: default :func:`type_description_hash` (``""`` if unknown).
        """
        self._check_open()
        existing = self._topics.get(topic)
        if existing is not None:
            if existing.type != type_name:
                raise BagUsageError(
                    f"topic {topic} is registered with type {existing.type}, not {type_name}"
                )
            return
        if not topic.startswith("/"):
            raise BagUsageError(f"topic = {topic!r} is invalid; allowed: an absolute name starting with '/'")
        _split_type(type_name)
        if type_name not in self._schema_texts:
            text = message_definition(type_name) if message_definition_text is None else message_definition_text
            self._schema_texts[type_name] = text.encode("utf-8")
        entry = _TopicEntry(
            name=topic,
            type=type_name,
            channel_id=-1,
            offered_qos_profiles=(offered_qos_profiles if isinstance(offered_qos_profiles, str)
                                  else dump_offered_qos(offered_qos_profiles)),
            type_description_hash=type_description_hash(type_name) if type_hash is None else type_hash,
            serialization_format=serialization_format,
        )
        self._register(entry)
        self._topics[topic] = entry

    def write(
        self,
        topic: str,
        type_name: str,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one message: its exact serialized bytes `data` (CDR, encapsulation header first).

        `log_time_ns`: time the message was logged [ns] (the recorder uses sim time).
        `publish_time_ns`: time it was published [ns], default `log_time_ns`.
        An unregistered topic is registered with :meth:`add_topic` defaults.
        """
        self._check_open()
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise BagUsageError(f"data must be bytes, got {type(data).__name__}")
        for label, value in (("log_time_ns", log_time_ns), ("publish_time_ns", publish_time_ns)):
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**64:
                raise BagUsageError(f"{label} = {value!r} is invalid; allowed: integer in [0, 2^64) ns")
        entry = self._topics.get(topic)
        if entry is None:
            self.add_topic(topic, type_name)
            entry = self._topics[topic]
        elif entry.type != type_name:
            raise BagUsageError(f"topic {topic} is registered with type {entry.type}, not {type_name}")
        payload = bytes(data)
        size = len(payload) + 31 + 16  # message record head, and its entry in the chunk's message index
        if self._must_split(log_time_ns, size):
            self._split()
        self._mcap.add_message(
            channel_id=entry.channel_id,
            log_time=log_time_ns,
            data=payload,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
        )
        entry.message_count += 1
        self._message_count += 1
        self._files[-1].add(log_time_ns)
        self._pending_bytes += size
        if self._pending_bytes >= self._chunk_size or self._clock() - self._last_flush >= self._flush_period:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress (if it holds messages) and hand the file data to the OS.

        After it returns, a SIGKILL of this process loses nothing written so far.
        """
        self._check_open()
        self._mcap.flush()
        self._pending_bytes = 0
        self._flushed_count = self._message_count
        self._last_flush = self._clock()

    def maybe_flush(self) -> bool:
        """:meth:`flush` if `flush_period` has passed since the last flush; True if it did."""
        if self._closed or self._clock() - self._last_flush < self._flush_period:
            return False
        self.flush()
        return True

    def close(self) -> None:
        """Finalize: last chunk, ``rosbag2`` metadata record, summary, then ``metadata.yaml``.

        Idempotent.
        """
        if self._closed:
            return
        self._closed = True
        _write_metadata(self._path, self._finish_file())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _check_open(self) -> None:
        if self._closed:
            raise BagUsageError(f"bag {self._path} is closed")

    def _open_file(self) -> None:
        """Start the bag's next MCAP file and register every known schema and channel in it. Raises BagError
        if it cannot (the file is then not part of the bag)."""
        entry = _FileEntry(_file_name(self._name, self._first_file_index + len(self._files)))
        try:
            self._file: IO[bytes] = open(self._path / entry.path, "xb")  # noqa: SIM115 - closed by _finish_file
        except OSError as exc:
            raise BagError(f"cannot create bag file {self._path / entry.path}: {exc}") from exc
        try:
            self._mcap = _McapWriter(
                self._file,
                chunk_size=2**62,  # chunks are closed here, by size and time, never by the library
                compression=self._compression,
            )
            self._mcap.start(profile=PROFILE, library=LIBRARY)
            self._schemas: dict[str, int] = {}
            for topic in self._topics.values():
                self._register(topic)
            self._file.flush()
        except (OSError, McapError) as exc:
            self._file.close()
            raise BagError(f"cannot start bag file {self._path / entry.path}: {exc}") from exc
        self._files.append(entry)

    def _register(self, entry: _TopicEntry) -> None:
        """Write `entry`'s schema (once per file and type) and channel into the current file."""
        schema_id = self._schemas.get(entry.type)
        if schema_id is None:
            schema_id = self._mcap.register_schema(name=entry.type, encoding="ros2msg",
                                                   data=self._schema_texts[entry.type])
            self._schemas[entry.type] = schema_id
        entry.channel_id = self._mcap.register_channel(
            topic=entry.name,
            message_encoding=entry.serialization_format,
            schema_id=schema_id,
            metadata={"offered_qos_profiles": entry.offered_qos_profiles,
                      "topic_type_hash": entry.type_description_hash},
        )

    def _must_split(self, log_time_ns: int, size: int) -> bool:
        """True if a message of `size` record bytes at `log_time_ns` belongs in a new file."""
        current = self._files[-1]
        if current.start_ns is None:
            return False  # a file holds at least one message
        if self._max_file_duration_ns and log_time_ns - current.start_ns > self._max_file_duration_ns:
            return True
        # What is on disk (closed chunks, compressed): the open chunk's compressed size is not known.
        return bool(self._max_file_size) and self._file.tell() >= self._max_file_size

    def _split(self) -> None:
        """Finalize the current file and start the next. Raises BagError, and the writer is closed, if either
        fails: if finalizing failed, without ``metadata.yaml`` (the bag is damaged: :func:`recover`); if only
        the next file could not be started, with the metadata of the files finished."""
        try:
            self._finish_file(sync=False)  # in the recorder's callback: the OS has it; fsync waits for close()
        except (OSError, McapError, ValueError) as exc:
            self._closed = True
            raise BagError(f"bag {self._path}: cannot finalize {self._files[-1].path} ({exc}); "
                           "run `mm recover BAG` on it") from exc
        self._pending_bytes = 0
        try:
            self._open_file()
        except BagError:
            self._closed = True
            _write_metadata(self._path, _bagfile_information(self._topics.values(), self._files, self._ros_distro))
            raise

    def _finish_file(self, *, sync: bool = True) -> dict[str, object]:
        """Finalize the current file (last chunk, ``rosbag2`` metadata record, summary; fsync if `sync`)
        and return the bag's metadata as of now."""
        try:
            self._mcap.flush()
            info = _bagfile_information(self._topics.values(), self._files, self._ros_distro)
            serialized = yaml.safe_dump(info, sort_keys=False, default_flow_style=False)
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized, "ROS_DISTRO": self._ros_distro})
            self._mcap.finish()
            self._file.flush()
            if sync:
                os.fsync(self._file.fileno())
            self._flushed_count = self._message_count
            self._last_flush = self._clock()
        finally:
            self._file.close()
        return info


# ------------------------------------------------------------------------------------- reading


class BagMessage(NamedTuple):
    """One message of a bag. `log_time_ns`: [ns]. `data`: the exact serialized CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    data: bytes


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: name, ``pkg/msg/Type``, message count, QoS YAML, type hash."""

    name: str
    type: str
    message_count: int
    offered_qos_profiles: str = ""
    type_description_hash: str = ""


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag (from ``metadata.yaml``). Times in [ns]."""

    path: Path
    topics: dict[str, TopicInfo]
    message_count: int
    start_ns: int
    duration_ns: int
    files: tuple[Path, ...]

    @property
    def end_ns(self) -> int:
        """Log time of the last message [ns]."""
        return self.start_ns + self.duration_ns

    @property
    def counts(self) -> dict[str, int]:
        """Message count per topic."""
        return {name: topic.message_count for name, topic in self.topics.items()}

    @property
    def types(self) -> dict[str, str]:
        """``pkg/msg/Type`` per topic."""
        return {name: topic.type for name, topic in self.topics.items()}


def _load_metadata(bag_dir: Path) -> dict[str, object]:
    meta_path = bag_dir / "metadata.yaml"
    if not bag_dir.is_dir():
        raise BagError(f"bag directory {bag_dir} does not exist")
    if not meta_path.is_file():
        if any(bag_dir.glob("*.mcap")):
            raise BagDamagedError(f"{bag_dir} has no metadata.yaml (was its recorder killed?); run `mm recover {bag_dir}`")
        raise BagError(f"{bag_dir} is not a bag: no metadata.yaml and no .mcap file")
    try:
        document = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f"cannot read {meta_path}: {exc}") from exc
    info = document.get("rosbag2_bagfile_information") if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{meta_path} has no rosbag2_bagfile_information mapping")
    if info.get("storage_identifier") != "mcap":
        raise BagError(f"{meta_path}: storage_identifier {info.get('storage_identifier')!r} is not 'mcap'")
    return info


def bag_info(bag_dir: str | os.PathLike[str]) -> BagInfo:
    """Topics, types, counts, start and duration of the bag in `bag_dir`, from ``metadata.yaml``.

    Raises :class:`BagDamagedError` if the bag has no ``metadata.yaml`` (use :func:`recover`),
    :class:`BagError` if it is not an MCAP rosbag2 directory.
    """
    path = Path(bag_dir)
    info = _load_metadata(path)
    topics: dict[str, TopicInfo] = {}
    for item in info.get("topics_with_message_count") or []:
        meta = item.get("topic_metadata", {}) if isinstance(item, dict) else {}
        qos = meta.get("offered_qos_profiles", "")
        topics[str(meta.get("name"))] = TopicInfo(
            name=str(meta.get("name")),
            type=str(meta.get("type")),
            message_count=int(item.get("message_count", 0)),
            offered_qos_profiles=qos if isinstance(qos, str) else dump_offered_qos(parse_offered_qos(qos)),
            type_description_hash=str(meta.get("type_description_hash") or ""),
        )
    files = tuple(path / str(f) for f in info.get("relative_file_paths") or [])
    duration = info.get("duration", {})
    start = info.get("starting_time", {})
    return BagInfo(
        path=path,
        topics=topics,
        message_count=int(info.get("message_count", 0)),
        start_ns=int(start.get("nanoseconds_since_epoch", 0)) if isinstance(start, dict) else 0,
        duration_ns=int(duration.get("nanoseconds", 0)) if isinstance(duration, dict) else 0,
        files=files,
    )


@contextlib.contextmanager
def _finalized(file_path: Path) -> Iterator[tuple[IO[bytes], Any, Any]]:
    """(stream, reader, summary) of a finalized MCAP file, open for the ``with`` block. Raises BagError if it cannot be
    opened, BagDamagedError if it has no valid summary (use :func:`recover`)."""
    try:
        stream = open(file_path, "rb")  # noqa: SIM115 - closed by the with below
    except OSError as exc:
        raise BagError(f"cannot open {file_path}: {exc}") from exc
    with stream:
        try:
            reader = make_reader(stream)
            summary = reader.get_summary()
        except (McapError, struct.error, ValueError) as exc:
            raise BagDamagedError(f"{file_path} has no valid summary ({exc}); run `mm recover BAG` on its bag") from exc
        if summary is None:
            raise BagDamagedError(f"{file_path} has no summary; run `mm recover BAG` on its bag")
        yield stream, reader, summary


def read_messages(
    bag_dir: str | os.PathLike[str], *, topics: Iterable[str] | None = None
) -> Iterator[BagMessage]:
    """Messages of the bag in `bag_dir` in log-time order, as :class:`BagMessage` tuples.

    Across the files of a split bag too (equal log times: the earlier file first). `topics`: only
    these topic names (default all). The bytes are exactly those written.
    Raises :class:`BagDamagedError` if the bag was not finalized (use :func:`recover`).
    """
    info = bag_info(bag_dir)
    wanted = None if topics is None else list(topics)
    files = [_file_messages(file_path, wanted) for file_path in info.files]
    yield from files[0] if len(files) == 1 else heapq.merge(*files, key=lambda m: m.log_time_ns)


def _file_messages(file_path: Path, wanted: list[str] | None) -> Iterator[BagMessage]:
    """The messages of one finalized MCAP file of `wanted` topics (None: all), in log-time order."""
    with _finalized(file_path) as (_stream, reader, _summary):
        try:
            for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
                yield BagMessage(
                    topic=channel.topic,
                    type=schema.name if schema is not None else "",
                    log_time_ns=message.log_time,
                    data=message.data,
                )
        except (McapError, struct.error) as exc:
            raise BagDamagedError(f"{file_path} is damaged: {exc}") from exc


@dataclass(frozen=True)
class TopicMessages:
    """Every message of one topic, in log-time order, as arrays over one buffer of their bytes.

    Message i is ``buffer[offsets[i]:offsets[i] + sizes[i]]``, its exact CDR bytes; the payloads
    follow each other in `buffer` in that order. `log_time_ns`: log times [ns]. `offsets`,
    `sizes`: [B].
    """

    topic: str
    type: str
    log_time_ns: NDArray[np.int64]
    offsets: NDArray[np.int64]
    sizes: NDArray[np.int64]
    buffer: NDArray[np.uint8]

    def __len__(self) -> int:
        return len(self.log_time_ns)

    def data(self, index: int) -> bytes:
        """The CDR bytes of message `index`."""
        start = int(self.offsets[index])
        return self.buffer[start:start + int(self.sizes[index])].tobytes()


#: A Message record before its data: opcode, record length, channel id, sequence, log time,
#: publish time (MCAP specification, "Message"); and the head of any record.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_RECORD_HEAD = struct.Struct("<BQ")


def _decompress(chunk: Chunk) -> bytes:
    """The records of `chunk`, decompressed as the ``mcap`` reader does (zstandard and lz4: its dependencies)."""
    if chunk.compression == "":
        return chunk.data
    try:
        if chunk.compression == "zstd":
            return zstandard.decompress(chunk.data, chunk.uncompressed_size)
        if chunk.compression == "lz4":
            return lz4.frame.decompress(chunk.data)
    except Exception as exc:  # noqa: BLE001 - each compressor has its own error class
        raise BagDamagedError(f"a {chunk.compression} chunk does not decompress: {exc}") from exc
    raise BagError(f"chunk compression {chunk.compression!r} is not supported")


#: A MessageIndex record's head: opcode, record length, channel id, byte length of its (log time, offset) pairs.
_INDEX_HEAD = struct.Struct("<BQHI")
#: Byte offsets in a Message record: its length, channel id and log time; its data.
_LENGTH_AT, _CHANNEL_AT, _LOG_TIME_AT, _DATA_AT = 1, 9, 15, _MESSAGE_HEAD.size
_MESSAGE_OPCODE, _INDEX_OPCODE = int(Opcode.MESSAGE), int(Opcode.MESSAGE_INDEX)


class _ChunkPart(NamedTuple):
    """Messages of one topic in one file: their log times [ns], data starts and sizes [B] in `records`."""

    log_times: NDArray[np.int64]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]
    records: NDArray[np.uint8]


def _u64(records: NDArray[np.uint8], at: NDArray[np.int64]) -> NDArray[np.int64]:
    """The little-endian uint64 at each byte offset `at` of `records` (as int64: lengths and times fit)."""
    return records[at[:, None] + np.arange(8)].copy().view("<u8")[:, 0].astype(np.int64)


def _walk_records(records: bytes, wanted: Iterable[int]) -> dict[int, NDArray[np.int64]]:
    """Offsets [B] of the Message records of each `wanted` channel in a chunk's `records`, by walking them."""
    found: dict[int, list[int]] = {c: [] for c in wanted}
    end, pos = len(records), 0
    message = Opcode.MESSAGE
    while pos < end:
        opcode, length = _RECORD_HEAD.unpack_from(records, pos)
        if opcode == message:
            offsets = found.get(_MESSAGE_HEAD.unpack_from(records, pos)[2])
            if offsets is not None:
                offsets.append(pos)
        pos += 9 + length
    if pos != end:
        raise BagDamagedError(f"a chunk's last record runs {pos - end} B past its end")
    return {c: np.array(o, dtype=np.int64) for c, o in found.items()}


def _indexed_offsets(stream: IO[bytes], index: Any, wanted: Iterable[int]) -> dict[int, NDArray[np.int64]]:
    """Offsets [B] of the Message records of each `wanted` channel in a chunk, from its MessageIndex records."""
    found: dict[int, NDArray[np.int64]] = {}
    for channel in wanted:
        at = index.message_index_offsets.get(channel)
        if at is None:
            continue
        stream.seek(at)
        opcode, _, channel_id, size = _INDEX_HEAD.unpack(stream.read(_INDEX_HEAD.size))
        if opcode != _INDEX_OPCODE or channel_id != channel:
            raise BagDamagedError(f"no message index of channel {channel} at byte {at}")
        pairs = np.frombuffer(stream.read(size), dtype="<u8")
        if pairs.size * 8 != size or size % 16:
            raise BagDamagedError(f"the message index of channel {channel} at byte {at} is cut short")
        found[channel] = np.sort(pairs[1::2].astype(np.int64))  # file order
    return found


def _file_part(records: NDArray[np.uint8], at: NDArray[np.int64], ends: NDArray[np.int64], channel: int
               ) -> _ChunkPart:
    """The messages of `channel` whose Message records start at `at` [B] in `records` (the chunks' records one after
    the other); `ends`: the end of each one's chunk [B]. Raises BagDamagedError for a record that is not one of
    `channel`'s messages or runs past its chunk."""
    if at.size and (np.any(at + _DATA_AT > ends) or np.any(records[at] != _MESSAGE_OPCODE)):
        raise BagDamagedError(f"a message index of channel {channel} points outside its chunk's messages")
    stops = at + 9 + _u64(records, at + _LENGTH_AT)
    channels = records[at[:, None] + np.array([_CHANNEL_AT, _CHANNEL_AT + 1])].copy().view("<u2")[:, 0]
    if np.any(stops > ends) or np.any(stops < at + _DATA_AT) or np.any(channels != channel):
        raise BagDamagedError(f"a message record of channel {channel} runs past its chunk's end")
    return _ChunkPart(_u64(records, at + _LOG_TIME_AT), at + _DATA_AT, stops - at - _DATA_AT, records)


def _gather(parts: list[_ChunkPart]) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.uint8]]:
    """(log times [ns], sizes [B], payload bytes one after the other) of a topic's parts, in their order."""
    if not parts:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.uint8)
    log_times = np.concatenate([p.log_times for p in parts])
    sizes = np.concatenate([p.sizes for p in parts])
    return log_times, sizes, np.concatenate([_copy_out(p.records, p.starts, p.sizes) for p in parts])


def read_topics(
    bag_dir: str | os.PathLike[str], *, topics: Iterable[str] | None = None
) -> dict[str, TopicMessages]:
    """Every message of `topics` (default all), per topic, in one pass over the bag's chunks.

    The same messages, bytes and order (log time, then place in the file) as
    :func:`read_messages`, but as arrays (:class:`TopicMessages`) instead of one tuple per message.
    Every wanted topic of the bag is in the result, possibly empty. A chunk's messages are found
    through its MessageIndex records (read as numpy arrays), or by walking its records when it has none.
    Raises :class:`BagDamagedError` if the bag was not finalized (use :func:`recover`).
    """
    info = bag_info(bag_dir)
    wanted_names = None if topics is None else set(topics)
    accumulators: dict[str, list[_ChunkPart]] = {}
    types: dict[str, str] = {}
    for file_path in info.files:
        with _finalized(file_path) as (stream, reader, summary):
            wanted: dict[int, list[_ChunkPart]] = {}
            for channel in summary.channels.values():
                if wanted_names is not None and channel.topic not in wanted_names:
                    continue
                if channel.topic not in accumulators:
                    schema = summary.schemas.get(channel.schema_id)
                    accumulators[channel.topic] = []
                    types[channel.topic] = schema.name if schema is not None else ""
                wanted[channel.id] = accumulators[channel.topic]
            has_messages = summary.statistics is None or summary.statistics.message_count > 0
            if not summary.chunk_indexes and has_messages:
                raise BagDamagedError(f"{file_path} has no chunk index; run `mm recover BAG` on its bag")
            chunks: list[bytes] = []
            found: dict[int, list[NDArray[np.int64]]] = {c: [] for c in wanted}
            chunk_ends: dict[int, list[NDArray[np.int64]]] = {c: [] for c in wanted}
            base = 0
            try:
                for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                    if index.message_index_offsets and not wanted.keys() & index.message_index_offsets.keys():
                        continue  # no message of a wanted topic in this chunk
                    offsets = (_indexed_offsets(stream, index, wanted) if index.message_index_offsets else None)
                    stream.seek(index.chunk_start_offset + 9)  # past the record's opcode and length
                    records = _decompress(Chunk.read(ReadDataStream(stream)))
                    if offsets is None:
                        offsets = _walk_records(records, wanted)
                    for channel, at in offsets.items():
                        found[channel].append(at + base)
                        chunk_ends[channel].append(np.full(len(at), base + len(records), dtype=np.int64))
                    chunks.append(records)
                    base += len(records)
            except (McapError, struct.error, EOFError, ValueError) as exc:
                raise BagDamagedError(f"{file_path} is damaged: {exc}") from exc
            # every chunk's records in one array: each topic's messages of this file are then read at once
            joined = np.frombuffer(b"".join(chunks), dtype=np.uint8)
            for channel, parts in wanted.items():
                if found[channel]:
                    parts.append(_file_part(joined, np.concatenate(found[channel]),
                                            np.concatenate(chunk_ends[channel]), channel))
    result: dict[str, TopicMessages] = {}
    for name, parts in accumulators.items():
        log_times, sizes, buffer = _gather(parts)
        offsets = np.zeros_like(sizes)
        np.cumsum(sizes[:-1], out=offsets[1:])
        if np.any(np.diff(log_times) < 0):
            order = np.argsort(log_times, kind="stable")  # ties keep their place in the file
            log_times, sizes, offsets = log_times[order], sizes[order], offsets[order]
            buffer = _copy_out(buffer, offsets, sizes)
            offsets = np.zeros_like(sizes)
            np.cumsum(sizes[:-1], out=offsets[1:])
        result[name] = TopicMessages(topic=name, type=types[name], log_time_ns=log_times, offsets=offsets,
                                     sizes=sizes, buffer=buffer)
    return result


def _copy_out(data: NDArray[np.uint8], starts: NDArray[np.int64], sizes: NDArray[np.int64]) -> NDArray[np.uint8]:
    """The slices ``data[starts[i]:starts[i] + sizes[i]]`` one after the other, in order.

    The messages of one size are copied as rows of a sliding window over `data` (one index per
    message, not per byte); a topic has one or a few sizes.
    """
    firsts = np.zeros(len(sizes), dtype=np.int64)
    np.cumsum(sizes[:-1], out=firsts[1:])
    out = np.empty(int(sizes.sum()), dtype=np.uint8)
    for size in np.unique(sizes).tolist():
        if size == 0:
            continue
        which = np.flatnonzero(sizes == size)
        rows = np.lib.stride_tricks.sliding_window_view(data, size)[starts[which]]
        if which.size == len(sizes):
            out[:] = rows.reshape(-1)
        else:
            out.reshape(-1)[firsts[which, None] + np.arange(size)] = rows
    return out


# ------------------------------------------------------------------------------------ recovery


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` saved.

    `counts`: messages recovered per topic. `message_count`: their total. `was_complete`: every
    file already had its footer (nothing was lost). `bytes_discarded`: bytes after the last
    complete record of each rebuilt file, and of files left out, dropped [B]. `stop_reason`: why
    reading stopped early, or None. `files`: the bag's files after recovery, in order.
    """

    path: Path
    counts: dict[str, int]
    message_count: int
    was_complete: bool
    bytes_discarded: int
    stop_reason: str | None = field(default=None)
    files: tuple[Path, ...] = ()


class _NoHeader(BagError):
    """Not even the MCAP header of a file is readable."""


class _FileContent(NamedTuple):
    """One file of a bag as :func:`recover` leaves it: its topics (with this file's message counts), its
    :class:`_FileEntry`, the bytes dropped from it [B] and why reading it stopped early (None if complete)."""

    topics: list[_TopicEntry]
    file: _FileEntry
    bytes_discarded: int
    stop_reason: str | None


def _complete_file(path: Path) -> _FileContent | None:
    """The content of `path` from its summary, if it is a finalized MCAP file with statistics; else None."""
    try:
        with _finalized(path) as (_stream, _reader, summary):
            stats = summary.statistics
            if stats is None:
                return None
            topics = []
            for channel in summary.channels.values():
                schema = summary.schemas.get(channel.schema_id)
                topics.append(_TopicEntry(
                    name=channel.topic, type=schema.name if schema is not None else "", channel_id=channel.id,
                    offered_qos_profiles=channel.metadata.get("offered_qos_profiles", ""),
                    type_description_hash=channel.metadata.get("topic_type_hash", ""),
                    serialization_format=channel.message_encoding,
                    message_count=stats.channel_message_counts.get(channel.id, 0)))
            some = stats.message_count > 0
            entry = _FileEntry(path=path.name, start_ns=stats.message_start_time if some else None,
                               end_ns=stats.message_end_time if some else None, message_count=stats.message_count)
            return _FileContent(topics, entry, 0, None)
    except BagError:
        return None


def _rebuild_file(source: Path, work: Path, name: str, index: int) -> _FileContent:
    """Stream `source`, file `index` of bag `name`, and write every schema, channel and message of its complete
    records into ``work/<name>_<index>.mcap``. Raises _NoHeader if not even its header is readable."""
    size = source.stat().st_size
    good_end = 0
    was_complete = False
    stop_reason: str | None = None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    writer = BagWriter(work, name=name, flush_period=3600.0, chunk_size=1024 * 1024, first_file_index=index)
    try:
        with open(source, "rb") as stream:
            records = StreamReader(stream, validate_crcs=True).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except (McapError, struct.error, ValueError, EOFError) as exc:
                    stop_reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
                    break
                good_end = stream.tell()
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    schema = schemas.get(record.schema_id)
                    if schema is None:
                        continue
                    writer.add_topic(
                        record.topic,
                        schema.name,
                        offered_qos_profiles=record.metadata.get("offered_qos_profiles", ""),
                        message_definition_text=schema.data.decode("utf-8"),
                        type_hash=record.metadata.get("topic_type_hash", ""),
                        serialization_format=record.message_encoding,
                    )
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or channel.schema_id not in schemas:
                        continue
                    writer.write(
                        channel.topic,
                        schemas[channel.schema_id].name,
                        record.data,
                        record.log_time,
                        record.publish_time,
                    )
                elif isinstance(record, Footer):
                    was_complete = True
        if stop_reason is None and not was_complete:
            stop_reason = "end of file before the footer"
    finally:
        writer.close()
    if good_end == 0:
        raise _NoHeader(f"{source}: not an MCAP file or header unreadable ({stop_reason})")
    return _FileContent(list(writer._topics.values()), writer._files[0],  # noqa: SLF001 - same module
                        0 if was_complete else size - good_end, None if was_complete else f"{source.name}: {stop_reason}")


def recover(bag_dir: str | os.PathLike[str], *, keep_original: bool = False) -> RecoveryReport:
    """Make a bag whose writer was killed readable again: valid MCAP files and ``metadata.yaml``.

    The bag's files are ``<name>_0.mcap``, ``<name>_1.mcap``, ... (several once it split). A file
    that is finalized (footer, summary, statistics) is kept as it is. Any other, normally the
    last one, is read as a stream: every complete chunk's schemas, channels and messages are
    rewritten, byte for byte, into a new file that replaces it. A last file without even a
    readable header (the writer was killed as it started it) holds nothing: it is renamed
    ``<file>.damaged`` and left out. Then ``metadata.yaml`` is written for every file.
    `keep_original`: keep each rewritten file's original as ``<file>.damaged``. Files after a gap
    in the numbering are left out and named in `stop_reason`.

    Raises :class:`BagError` if `bag_dir` holds no single ``*_0.mcap`` file or its header is
    unreadable.
    """
    path = Path(bag_dir)
    candidates = sorted(p for p in path.glob(f"*{_MCAP_SUFFIX}") if p.is_file())
    if len(candidates) != 1:
        raise BagError(f"{path}: expected exactly one '*{_MCAP_SUFFIX}' file, found {[p.name for p in candidates]}")
    name = candidates[0].name[: -len(_MCAP_SUFFIX)]
    numbered = {int(m.group(1)): p for p in path.glob(f"{glob_escape(name)}_*.mcap")
                if (m := re.fullmatch(rf"{re.escape(name)}_(\d+)\.mcap", p.name)) and p.is_file()}
    sources: list[Path] = []
    while len(sources) in numbered:
        sources.append(numbered[len(sources)])
    stops = [f"{p.name} follows a gap in the numbering: left out" for k, p in sorted(numbered.items())
             if p not in sources]
    work = path / ".recovering"
    if work.exists():
        shutil.rmtree(work)
    contents: list[_FileContent] = []
    discarded = 0
    try:
        for k, source in enumerate(sources):
            content = _complete_file(source)
            if content is None:
                try:
                    content = _rebuild_file(source, work / str(k), name, k)
                except _NoHeader:
                    if k == 0 or k < len(sources) - 1:
                        raise
                    discarded += source.stat().st_size
                    source.replace(source.with_name(source.name + ".damaged"))
                    stops.append(f"{source.name}: no readable header, left out as {source.name}.damaged")
                    sources.pop()
                    break
                if keep_original:
                    source.replace(source.with_name(source.name + ".damaged"))
                (work / str(k) / source.name).replace(source)
                shutil.rmtree(work / str(k))
            contents.append(content)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    topics: dict[str, _TopicEntry] = {}
    for content in contents:
        for entry in content.topics:
            total = topics.setdefault(entry.name, dataclasses.replace(entry, message_count=0))
            total.message_count += entry.message_count
    files = [content.file for content in contents]
    _write_metadata(path, _bagfile_information(topics.values(), files, ROS_DISTRO))
    stops = [c.stop_reason for c in contents if c.stop_reason is not None] + stops
    return RecoveryReport(
        path=path,
        counts={topic: entry.message_count for topic, entry in topics.items()},
        message_count=sum(f.message_count for f in files),
        was_complete=not stops,
        bytes_discarded=discarded + sum(c.bytes_discarded for c in contents),
        stop_reason="; ".join(stops) or None,
        files=tuple(sources),
    )
