"""Exact-stamp matching: complete sets are released once, stale ones dropped."""

from __future__ import annotations

import pytest

from mm_description.runtime.sync import StampSync


def test_releases_a_set_only_when_every_input_of_the_stamp_is_in() -> None:
    sync: StampSync[int] = StampSync(["odom", "joints"])
    assert sync.put("odom", 10, 1) is None
    assert sync.put("joints", 20, 2) is None  # other stamp: no match
    assert sync.put("joints", 10, 3) == {"odom": 1, "joints": 3}
    assert sync.last_released == 10


def test_late_and_duplicate_messages_are_ignored_and_counted() -> None:
    sync: StampSync[int] = StampSync(["a", "b"])
    sync.put("a", 5, 0)
    sync.put("a", 5, 1)
    assert sync.duplicates == 1
    sync.put("b", 5, 2)
    assert sync.put("a", 5, 3) is None and sync.put("b", 4, 3) is None
    assert sync.duplicates == 3


def test_incomplete_older_stamps_are_dropped_when_a_newer_one_completes() -> None:
    sync: StampSync[int] = StampSync(["a", "b"])
    sync.put("a", 1, 0)
    sync.put("a", 2, 0)
    assert sync.put("b", 2, 0) is not None
    assert sync.dropped == 1 and sync.pending == 0


def test_pending_is_bounded() -> None:
    sync: StampSync[int] = StampSync(["a", "b"], max_pending=3)
    for k in range(10):
        sync.put("a", k, k)
    assert sync.pending == 3 and sync.dropped == 7


def test_unknown_input_is_refused() -> None:
    with pytest.raises(KeyError, match="unknown input"):
        StampSync(["a"]).put("z", 0, 0)
