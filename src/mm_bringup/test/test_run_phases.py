"""mm run's loop timing when its supervisor heard none of the bridge's reports: from the bag's final report."""

from __future__ import annotations

import pytest

from mm_bringup.orchestration.run_checks import loop_times
from mm_description import topics as T


def test_a_run_the_supervisor_did_not_hear_is_timed_by_the_bridges_own_loop_wall_time() -> None:
    assert loop_times(None, 100.0, {T.FINISHED: "1", T.LOOP_WALL_S: "2.5"}) == (97.5, 100.0)


def test_a_first_report_heard_earlier_than_the_wall_time_says_stands() -> None:
    assert loop_times(96.0, 100.0, {T.LOOP_WALL_S: "2.5"}) == (96.0, 100.0)


@pytest.mark.parametrize("report", [{}, {T.FINISHED: "1"}, {T.LOOP_WALL_S: "n/a"}], ids=["no_report", "no_key", "bad"])
def test_without_the_bridges_wall_time_the_loop_end_stays_unknown(report: dict[str, str]) -> None:
    assert loop_times(None, 100.0, report) == (None, None)
