"""A finalized bag's topics as columns (the analysis's fast path): each topic's payloads as one array, read
through the chunks' MessageIndex records, and many CDR messages of one byte layout read at once as numpy columns.

:func:`read_topics` reads each topic's messages out of the decompressed chunks as arrays (:class:`TopicMessages`).
Messages of one type whose length and *key bytes* (encapsulation header, length prefixes, string bytes) are
equal have every field at the same offset: :func:`layout_of` finds the offsets by walking one message along
its ``rosbags`` type definition with ROS 2's CDR rules (docs/design.md, "Reading a bag"), :func:`match` tests
the key bytes of a stack of payloads, :class:`Stack` reads their fields. :class:`MessageColumns` gives the same
columns from messages ``rosbags`` decoded. Field paths join attribute names with dots, elements of message
sequences indexed: ``points[0].transforms[0].translation.x``. Times in [ns], sizes in [B]. No ROS import.
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NamedTuple, Protocol

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Chunk
from mcap.stream_reader import get_chunk_data_stream
from numpy.typing import NDArray
from rosbags.interfaces import Nodetype

from mm_bringup.bag import BagDamagedError, BagMessage, bag_info, file_messages, finalized
from mm_description.errors import MmError

#: numpy kind of each CDR primitive (byte order added per message); its size [B] is also its alignment.
_NUMPY_KINDS: dict[str, str] = {
    "bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "i2", "uint16": "u2",
    "int32": "i4", "uint32": "u4", "int64": "i8", "uint64": "u8", "float32": "f4", "float64": "f8",
}
#: Size of the encapsulation header [B]; alignment counts from its end.
ENCAPSULATION_SIZE = 4
_INDEXED = re.compile(r"^(\w+)\[(\d+)\]$")

Int64Array = NDArray[np.int64]


class CdrLayoutError(MmError, ValueError):
    """A payload does not fit its type (truncated, bad length), or uses what is not read here (wstring)."""


@dataclass(frozen=True)
class Field:
    """A run of `count` primitives of numpy `dtype` at byte `offset` of the payload [B]."""

    offset: int
    dtype: np.dtype
    count: int


@dataclass(frozen=True)
class Layout:
    """Where everything is in the messages of one byte layout of `type_name`: payload `size` [B], numeric `fields`
    and `strings` (equal in every message) by path, and the positions [B] and values of the `key` bytes."""

    type_name: str
    size: int
    fields: Mapping[str, Field]
    strings: Mapping[str, tuple[str, ...]]
    key_offsets: Int64Array
    key: NDArray[np.uint8]


# Hand-written: rosbags decodes one message at a time into objects; a layout reads a whole topic with one numpy index.
class _Walker:
    """One pass over one payload along its type definition, collecting a :class:`Layout`."""

    def __init__(self, data: bytes, typestore: Any) -> None:
        if len(data) < ENCAPSULATION_SIZE:
            raise CdrLayoutError(f"payload of {len(data)} B is shorter than the CDR encapsulation header")
        if data[1] not in (0, 1):
            raise CdrLayoutError(f"encapsulation kind {data[1]} is not plain CDR (0 big, 1 little endian)")
        self.data = data
        self.typestore = typestore
        self.order = "<" if data[1] == 1 else ">"
        self.pos = ENCAPSULATION_SIZE
        self.fields: dict[str, Field] = {}
        self.strings: dict[str, tuple[str, ...]] = {}
        self.key_ranges: list[tuple[int, int]] = [(0, ENCAPSULATION_SIZE)]

    def align(self, size: int) -> None:
        rel = self.pos - ENCAPSULATION_SIZE
        self.pos += -rel % size

    def take(self, size: int) -> int:
        """Offset of the next `size` bytes, which must exist; advances past them."""
        start = self.pos
        if start + size > len(self.data):
            raise CdrLayoutError(f"payload of {len(self.data)} B ends inside a field at byte {start}")
        self.pos += size
        return start

    def length_prefix(self) -> int:
        """A uint32 string length or sequence count (a key range)."""
        self.align(4)
        start = self.take(4)
        self.key_ranges.append((start, 4))
        return int.from_bytes(self.data[start:start + 4], "little" if self.order == "<" else "big")

    def string(self) -> str:
        length = self.length_prefix()
        if length < 1:
            raise CdrLayoutError(f"string at byte {self.pos - 4} has length 0 (no terminating NUL)")
        start = self.take(length)
        self.key_ranges.append((start, length))
        return self.data[start:start + length - 1].decode("utf-8", errors="strict")

    def primitives(self, path: str, type_name: str, count: int) -> None:
        size = np.dtype(_NUMPY_KINDS[type_name]).itemsize
        if count:
            self.align(size)
        start = self.take(size * count)
        self.fields[path] = Field(offset=start, dtype=np.dtype(self.order + _NUMPY_KINDS[type_name]), count=count)

    def message(self, type_name: str, prefix: str) -> None:
        _, fields = self.typestore.fielddefs[type_name]
        for name, (node, detail) in fields:
            self.node(f"{prefix}{name}", node, detail)

    def node(self, path: str, node: Nodetype, detail: Any) -> None:
        if node == Nodetype.BASE:
            self.base(path, detail[0], None)
        elif node == Nodetype.NAME:
            self.message(detail, f"{path}.")
        elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (sub_node, sub_detail), length = detail
            count = length if node == Nodetype.ARRAY else self.length_prefix()
            if sub_node == Nodetype.BASE:
                self.base(path, sub_detail[0], count)
            elif sub_node == Nodetype.NAME:
                for i in range(count):
                    self.message(sub_detail, f"{path}[{i}].")
            else:
                raise CdrLayoutError(f"{path}: nested arrays are not a ROS 2 message type")
        else:
            raise CdrLayoutError(f"{path}: unknown node type {node!r}")

    def base(self, path: str, type_name: str, count: int | None) -> None:
        if type_name == "string":
            self.strings[path] = tuple(self.string() for _ in range(1 if count is None else count))
        elif type_name in _NUMPY_KINDS:
            self.primitives(path, type_name, 1 if count is None else count)
        else:
            raise CdrLayoutError(f"{path}: type {type_name} is not read by this module")


def layout_of(data: bytes, type_name: str, typestore: Any) -> Layout:
    """The :class:`Layout` of the CDR payload `data` of `type_name` (``pkg/msg/Type``).

    `typestore`: a ``rosbags`` type store that knows `type_name`. Raises
    :class:`CdrLayoutError` if `data` is too short or has bytes left over, or uses a wstring.
    """
    walker = _Walker(bytes(data), typestore)
    try:
        walker.message(type_name, "")
    except UnicodeDecodeError as exc:
        raise CdrLayoutError(f"{type_name}: a string is not UTF-8 ({exc})") from exc
    # rosbags' serializer and Fast CDR end the payload at the last field; allow its padding to 4 B.
    if not 0 <= len(walker.data) - walker.pos < 4:
        raise CdrLayoutError(f"{type_name}: payload of {len(walker.data)} B, but its fields end at byte {walker.pos}")
    key_offsets = np.concatenate([np.arange(start, start + n, dtype=np.int64) for start, n in walker.key_ranges])
    return Layout(
        type_name=type_name,
        size=len(walker.data),
        fields=walker.fields,
        strings=walker.strings,
        key_offsets=key_offsets,
        key=np.frombuffer(walker.data, dtype=np.uint8)[key_offsets],
    )


def payload_rows(buffer: NDArray[np.uint8], offsets: Int64Array, size: int) -> NDArray[np.uint8]:
    """The `size`-byte payloads starting at `offsets` [B] in `buffer`, one per row (len(offsets) x size).

    A view of `buffer` when the payloads follow each other there, else a copy.
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    n = len(offsets)
    if n and offsets[-1] - offsets[0] == (n - 1) * size and np.all(np.diff(offsets) == size):
        start = int(offsets[0])
        return buffer[start:start + n * size].reshape(n, size)
    return buffer[offsets[:, None] + np.arange(size, dtype=np.int64)[None, :]]


def match(layout: Layout, rows: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Which payloads of `layout.size` bytes (one per row of `rows`) have `layout`'s key bytes."""
    return (rows[:, layout.key_offsets] == layout.key[None, :]).all(axis=1)


def group_by_layout(
    buffer: NDArray[np.uint8], offsets: Int64Array, sizes: Int64Array, type_name: str, typestore: Any, *,
    max_layouts: int = 16,
) -> list[tuple[Layout | None, Int64Array]]:
    """The payloads (`offsets`, `sizes` [B] in `buffer`) split by layout: ``(layout, indices)`` pairs.

    Every payload is in one group. Layouts come in order of first appearance. Payloads whose
    layout cannot be read here (:class:`CdrLayoutError`), and those left when `max_layouts`
    layouts are found, form one last group with layout None: decode them with the general decoder.
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    sizes = np.asarray(sizes, dtype=np.int64)
    remaining = np.arange(len(offsets))
    groups: list[tuple[Layout | None, Int64Array]] = []
    general: list[int] = []
    while remaining.size and len(groups) < max_layouts:
        first = int(remaining[0])
        data = buffer[offsets[first]:offsets[first] + sizes[first]].tobytes()
        try:
            layout = layout_of(data, type_name, typestore)
        except CdrLayoutError:
            general.append(first)
            remaining = remaining[1:]
            continue
        same = sizes[remaining] == layout.size
        candidates = remaining[same]
        same[same] = match(layout, payload_rows(buffer, offsets[candidates], layout.size))
        groups.append((layout, remaining[same]))
        remaining = remaining[~same]
    general_indices = np.sort(np.concatenate([np.asarray(general, dtype=np.int64), remaining]))
    if general_indices.size:
        groups.append((None, general_indices.astype(np.int64)))
    return groups


class Columns(Protocol):
    """Fields of n messages of one layout, by path: what the analysis decoders read."""

    def __len__(self) -> int: ...

    def number(self, path: str) -> NDArray[Any]:
        """A scalar field of every message (n,). Raises KeyError if the layout has no such field."""
        ...

    def numbers(self, path: str) -> NDArray[Any]:
        """A sequence or array of primitives of every message (n x count)."""
        ...

    def strings(self, path: str) -> tuple[str, ...]:
        """A string field or sequence of strings, the same in every message."""
        ...


class Stack:
    """The messages of one :class:`Layout`, read as columns: `rows` holds one payload per row (n x size)."""

    def __init__(self, layout: Layout, rows: NDArray[np.uint8]) -> None:
        if rows.ndim != 2 or rows.shape[1] != layout.size:
            raise CdrLayoutError(f"rows of shape {rows.shape} are not payloads of {layout.size} B")
        self.layout = layout
        self.rows = rows

    def __len__(self) -> int:
        return len(self.rows)

    def numbers(self, path: str) -> NDArray[Any]:
        field = self.layout.fields[path]
        width = field.dtype.itemsize * field.count
        raw = np.ascontiguousarray(self.rows[:, field.offset:field.offset + width])
        values = raw.view(field.dtype).reshape(len(self.rows), field.count)
        return values.astype(field.dtype.newbyteorder("="), copy=False)

    def number(self, path: str) -> NDArray[Any]:
        field = self.layout.fields[path]
        if field.count != 1:
            raise KeyError(f"{path} holds {field.count} values, not one")
        return self.numbers(path)[:, 0]

    def strings(self, path: str) -> tuple[str, ...]:
        return self.layout.strings[path]


def _resolve(message: Any, path: str) -> Any:
    """The attribute at `path` of a decoded message; IndexError for a missing element."""
    value = message
    for part in path.split("."):
        indexed = _INDEXED.match(part)
        if indexed:
            value = getattr(value, indexed.group(1))[int(indexed.group(2))]
        else:
            value = getattr(value, part)
    return value


class MessageColumns:
    """The :class:`Columns` of messages decoded by the general decoder (``rosbags`` objects)."""

    def __init__(self, messages: Sequence[Any]) -> None:
        self.messages = list(messages)

    def __len__(self) -> int:
        return len(self.messages)

    def number(self, path: str) -> NDArray[Any]:
        return np.array([_resolve(m, path) for m in self.messages])

    def numbers(self, path: str) -> NDArray[Any]:
        rows = [np.asarray(_resolve(m, path)) for m in self.messages]
        if len({r.shape for r in rows}) > 1:
            raise IndexError(f"{path} has different lengths in these messages")
        return np.stack(rows) if rows else np.empty((0, 0))

    def strings(self, path: str) -> tuple[str, ...]:
        values = {_strings(_resolve(m, path)) for m in self.messages}
        if len(values) != 1:
            raise IndexError(f"{path} differs between these messages")
        return values.pop()


def _strings(value: Any) -> tuple[str, ...]:
    return (value,) if isinstance(value, str) else tuple(value)


# ------------------------------------------------------------------------ topics as arrays

#: A MessageIndex record's head: opcode, record length, channel id, byte length of its (log time, offset) pairs.
_INDEX_HEAD = struct.Struct("<BQHI")
#: Byte offsets in a Message record (MCAP specification): its length, channel id, log time; its data.
_LENGTH_AT, _CHANNEL_AT, _LOG_TIME_AT, _DATA_AT = 1, 9, 15, 31
_ERRORS = (McapError, struct.error, EOFError, ValueError)


@dataclass(frozen=True)
class TopicMessages:
    """Every message of one topic in log-time order: message i is ``buffer[offsets[i]:offsets[i] + sizes[i]]``,
    its exact CDR bytes, the payloads one after the other. `log_time_ns` [ns], `offsets`, `sizes` [B]."""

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


class _Part(NamedTuple):
    """Messages of one topic in one file: log times [ns], data starts and sizes [B] in `records`."""

    log_times: NDArray[np.int64]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]
    records: NDArray[np.uint8]


# Hand-written fast path: mcap's reader builds one Python object per message; this reads a topic's index at once.
def read_topics(bag_dir: str | os.PathLike[str], *, topics: Iterable[str] | None = None) -> dict[str, TopicMessages]:
    """Every message of `topics` (default all), per topic, in one pass over the bag's chunks.

    The messages, bytes and order (log time, then place in the file) of :func:`read_messages`, as arrays. Every
    wanted topic of the bag is in the result, possibly empty. A file with a chunk without MessageIndex records
    (another writer's) is read by the ``mcap`` reader. Raises :class:`BagDamagedError` if not finalized.
    """
    wanted_names = None if topics is None else set(topics)
    parts: dict[str, list[_Part]] = {}
    types: dict[str, str] = {}
    for file_path in bag_info(bag_dir).files:
        with finalized(file_path) as (stream, _reader, summary):
            wanted: dict[int, list[_Part]] = {}
            for channel in summary.channels.values():
                if wanted_names is None or channel.topic in wanted_names:
                    schema = summary.schemas.get(channel.schema_id)
                    types.setdefault(channel.topic, schema.name if schema is not None else "")
                    wanted[channel.id] = parts.setdefault(channel.topic, [])
            if not summary.chunk_indexes and (summary.statistics is None or summary.statistics.message_count > 0):
                raise BagDamagedError(f"{file_path} has no chunk index; run `mm recover BAG` on its bag")
            if all(c.message_index_offsets for c in summary.chunk_indexes):
                _indexed_file(stream, summary, wanted, file_path)
                continue
        by_channel: dict[str, list[BagMessage]] = {}
        for message in file_messages(file_path, None if wanted_names is None else list(wanted_names)):
            by_channel.setdefault(message.topic, []).append(message)
        for topic, messages in by_channel.items():
            sizes = np.array([len(m.data) for m in messages], dtype=np.int64)
            parts[topic].append(_Part(np.array([m.log_time_ns for m in messages], dtype=np.int64),
                                      np.cumsum(sizes) - sizes, sizes,
                                      np.frombuffer(b"".join(m.data for m in messages), dtype=np.uint8)))
    result: dict[str, TopicMessages] = {}
    for name, topic_parts in parts.items():
        log_times, sizes, buffer = _gather(topic_parts)
        if np.any(np.diff(log_times) < 0):
            order = np.argsort(log_times, kind="stable")  # ties keep their place in the file
            starts = (np.cumsum(sizes) - sizes)[order]
            log_times, sizes = log_times[order], sizes[order]
            buffer = _copy_out(buffer, starts, sizes)
        result[name] = TopicMessages(name, types[name], log_times, np.cumsum(sizes) - sizes, sizes, buffer)
    return result


def _indexed_file(stream: IO[bytes], summary: Any, wanted: dict[int, list[_Part]], file_path: Path) -> None:
    """Append to `wanted[channel]` the messages of each wanted channel of a file whose chunks all have indexes."""
    chunks: list[bytes] = []
    found: dict[int, list[NDArray[np.int64]]] = {c: [] for c in wanted}
    ends: dict[int, list[NDArray[np.int64]]] = {c: [] for c in wanted}
    base = 0
    try:
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if not wanted.keys() & index.message_index_offsets.keys():
                continue  # no message of a wanted topic in this chunk
            offsets = {c: _index_offsets(stream, index.message_index_offsets[c], c)
                       for c in wanted if c in index.message_index_offsets}
            stream.seek(index.chunk_start_offset + 9)  # past the record's opcode and length
            data, length = get_chunk_data_stream(Chunk.read(ReadDataStream(stream)))
            records = data.read(length)
            for channel, at in offsets.items():
                found[channel].append(at + base)
                ends[channel].append(np.full(len(at), base + len(records), dtype=np.int64))
            chunks.append(records)
            base += len(records)
    except _ERRORS as exc:
        raise BagDamagedError(f"{file_path} is damaged: {exc}") from exc
    joined = np.frombuffer(b"".join(chunks), dtype=np.uint8)  # each topic's messages of the file are read at once
    for channel, channel_parts in wanted.items():
        if found[channel]:
            channel_parts.append(_part(joined, np.concatenate(found[channel]), np.concatenate(ends[channel]), channel))


def _index_offsets(stream: IO[bytes], at: int, channel: int) -> NDArray[np.int64]:
    """Offsets [B] in its chunk's records of the messages a MessageIndex record at byte `at` of the file lists."""
    stream.seek(at)
    opcode, _, channel_id, size = _INDEX_HEAD.unpack(stream.read(_INDEX_HEAD.size))
    if opcode != Opcode.MESSAGE_INDEX or channel_id != channel:
        raise BagDamagedError(f"no message index of channel {channel} at byte {at}")
    pairs = np.frombuffer(stream.read(size), dtype="<u8")
    if pairs.size * 8 != size or size % 16:
        raise BagDamagedError(f"the message index of channel {channel} at byte {at} is cut short")
    return np.sort(pairs[1::2].astype(np.int64))  # file order


def _u64(records: NDArray[np.uint8], at: NDArray[np.int64]) -> NDArray[np.int64]:
    """The little-endian uint64 at each byte offset `at` of `records` (as int64: lengths and times fit)."""
    return records[at[:, None] + np.arange(8)].copy().view("<u8")[:, 0].astype(np.int64)


def _part(records: NDArray[np.uint8], at: NDArray[np.int64], ends: NDArray[np.int64], channel: int) -> _Part:
    """The messages of `channel` whose Message records start at `at` [B] in `records`, each inside its chunk
    (ending at `ends`); BagDamagedError for a record that is not one of them."""
    if at.size and (np.any(at + _DATA_AT > ends) or np.any(records[at] != Opcode.MESSAGE)):
        raise BagDamagedError(f"a message index of channel {channel} points outside its chunk's messages")
    stops = at + 9 + _u64(records, at + _LENGTH_AT)
    channels = records[at[:, None] + np.array([_CHANNEL_AT, _CHANNEL_AT + 1])].copy().view("<u2")[:, 0]
    if np.any(stops > ends) or np.any(stops < at + _DATA_AT) or np.any(channels != channel):
        raise BagDamagedError(f"a message record of channel {channel} runs past its chunk's end")
    return _Part(_u64(records, at + _LOG_TIME_AT), at + _DATA_AT, stops - at - _DATA_AT, records)


def _gather(parts: list[_Part]) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.uint8]]:
    """(log times [ns], sizes [B], payload bytes one after the other) of a topic's parts, in their order."""
    if not parts:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.uint8)
    return (np.concatenate([p.log_times for p in parts]), np.concatenate([p.sizes for p in parts]),
            np.concatenate([_copy_out(p.records, p.starts, p.sizes) for p in parts]))


def _copy_out(data: NDArray[np.uint8], starts: NDArray[np.int64], sizes: NDArray[np.int64]) -> NDArray[np.uint8]:
    """The slices ``data[starts[i]:starts[i] + sizes[i]]`` one after the other: the messages of one size as rows of
    a sliding window over `data` (one index per message, not per byte; a topic has one or a few sizes)."""
    firsts = np.cumsum(sizes) - sizes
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
