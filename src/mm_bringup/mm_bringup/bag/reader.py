"""Reading a finalized bag: every message in log-time order, on the ``mcap`` reader. Times in [ns].

:func:`finalized` opens one of its MCAP files with its summary (the analysis's column reader,
:mod:`mm_bringup.analysis.columns`, reads the chunks from there).
"""

from __future__ import annotations

import contextlib
import heapq
import os
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any, NamedTuple

from mcap.exceptions import McapError
from mcap.reader import make_reader

from mm_bringup.bag.errors import BagDamagedError, BagError
from mm_bringup.bag.metadata import bag_info



class BagMessage(NamedTuple):
    """One message of a bag. `log_time_ns`: [ns]. `data`: the exact serialized CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    data: bytes


@contextlib.contextmanager
def finalized(file_path: Path) -> Iterator[tuple[IO[bytes], Any, Any]]:
    """(stream, reader, summary) of a finalized MCAP file for the ``with`` block; BagError if it cannot be opened,
    BagDamagedError if it has no valid summary (use :func:`recover`)."""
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


def read_messages(bag_dir: str | os.PathLike[str], *, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Messages of the bag in `bag_dir` (of `topics`, default all) in log-time order, the bytes exactly as written.

    Across the files of a split bag too (equal log times: the earlier file first).
    Raises :class:`BagDamagedError` if the bag was not finalized (use :func:`recover`).
    """
    wanted = None if topics is None else list(topics)
    files = [file_messages(file_path, wanted) for file_path in bag_info(bag_dir).files]
    yield from files[0] if len(files) == 1 else heapq.merge(*files, key=lambda m: m.log_time_ns)


def file_messages(file_path: Path, wanted: list[str] | None) -> Iterator[BagMessage]:
    """Messages of one finalized MCAP file of a bag (of `wanted` topics, default all) in log-time order."""
    with finalized(file_path) as (_stream, reader, _summary):
        try:
            for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
                yield BagMessage(channel.topic, schema.name if schema is not None else "", message.log_time,
                                 message.data)
        except (McapError, struct.error) as exc:
            raise BagDamagedError(f"{file_path} is damaged: {exc}") from exc
