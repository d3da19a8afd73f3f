"""The bridge's start gate (mm_sim.graph_gate): both ends of every pair matched, whatever the graph cache says."""

from __future__ import annotations

from collections.abc import Callable

from mm_sim.graph_gate import unmatched

CLOCK, REF = "/clock", "/mm/reference/arm"


def counts(table: dict[tuple[bool, str], int]) -> Callable[[bool, str], int]:
    return lambda writer, topic: table.get((writer, topic), 0)


def test_a_matched_graph_is_ready() -> None:
    reports = {"bridge": {(True, CLOCK): "1"}, "trajectory_generator": {(False, CLOCK): "1", (True, REF): "1"},
               "arm_controller": {(False, REF): "1"}}
    graph = counts({(True, CLOCK): 1, (False, CLOCK): 1, (True, REF): 1, (False, REF): 1})
    assert unmatched(reports, ["trajectory_generator", "arm_controller"], graph) == []


def test_a_reader_matched_before_the_writer_matched_it_holds_the_first_tick() -> None:
    # The generator's reader has matched the bridge's /clock writer, the writer has not matched the reader yet, and
    # the bridge's graph cache does not list the generator's reader yet: the cache alone would let the tick go.
    reports = {"bridge": {(True, CLOCK): "0"}, "trajectory_generator": {(False, CLOCK): "1"}}
    graph = counts({(True, CLOCK): 1})
    assert unmatched(reports, ["trajectory_generator"], graph) == ["bridge: writer of /clock matched 0 of 1 readers"]


def test_the_graph_cache_counts_peers_that_do_not_report() -> None:
    reports = {"bridge": {(True, CLOCK): "1"}, "trajectory_generator": {(False, CLOCK): "1"}}
    graph = counts({(True, CLOCK): 1, (False, CLOCK): 2})  # a second reader, e.g. a TimeSource's
    assert unmatched(reports, ["trajectory_generator"], graph) == ["bridge: writer of /clock matched 1 of 2 readers"]


def test_an_awaited_node_without_a_report_and_an_unreadable_count_hold_it() -> None:
    reports = {"bridge": {(True, CLOCK): "1"}, "recorder": {(False, CLOCK): "n/a"}}
    graph = counts({(True, CLOCK): 1, (False, CLOCK): 1})
    assert unmatched(reports, ["recorder", "trajectory_generator"], graph) == [
        "trajectory_generator: no report yet", "recorder: reader of /clock matched n/a of 1 writers"]


def test_ignored_topics_are_not_waited_for() -> None:
    reports = {"recorder": {(False, "/diagnostics"): "0"}, "bridge": {(True, "/diagnostics"): "0"}}
    assert unmatched(reports, ["recorder"], counts({(True, "/diagnostics"): 5}), ignored=["/diagnostics"]) == []
