"""The real-time schedule: sim time follows the wall clock, passed-over ticks and stale steps are counted."""

from __future__ import annotations

import pytest

from mm_sim.realtime import Schedule


def test_an_on_time_loop_steps_one_period_per_wake_up_and_misses_nothing() -> None:
    s = Schedule(0.002, 100.0)
    k = 0
    for m in range(1, 11):
        plan = s.plan(100.0 + m * 0.002 + 1e-5, k)
        assert plan is not None and plan.steps == 1 and plan.missed == 0 and not plan.final
        k = plan.target
    assert (k, s.published, s.missed, s.stepped) == (10, 11, 0, 10)


def test_a_late_wake_up_steps_every_elapsed_period_and_counts_the_ticks_passed_over() -> None:
    s = Schedule(0.001, 0.0)
    plan = s.plan(0.0053, 0)  # ticks 1..5 are due; 1..4 were never published
    assert plan is not None
    assert (plan.target, plan.steps, plan.missed) == (5, 5, 4)
    assert plan.late_s == pytest.approx(0.0003)
    assert s.summary(0.0053, plan.target)["rt.sim_s"] == pytest.approx(0.005)


def test_a_wake_up_before_the_next_tick_is_due_does_nothing() -> None:
    s = Schedule(0.01, 0.0)
    assert s.plan(0.005, 0) is None
    assert s.plan(0.0099, 0) is not None  # early by less than EARLY_SHARE of a period: on time
    assert (s.published, s.stepped) == (2, 1)


def test_the_run_ends_at_its_last_tick_and_every_tick_is_published_or_missed() -> None:
    s = Schedule(0.001, 0.0, end_tick=100)
    k, now = 0, 0.0
    while True:
        now += 0.0037  # a loop that wakes late every time
        plan = s.plan(now, k)
        assert plan is not None
        k = plan.target
        if plan.final:
            break
    assert k == 100 and s.stepped == 100
    assert s.published + s.missed == 100  # ticks 0..99; the state at the end is not published (as in lockstep)
    summary = s.summary(now, k)
    assert summary["rt.sim_s"] <= summary["rt.wall_s"] < summary["rt.sim_s"] + 0.0037


def test_sim_time_over_wall_time_stays_one_under_any_lateness() -> None:
    s = Schedule(0.002, 0.0)
    k, now = 0, 0.0
    for m in range(2000):
        now += 0.002 * (1 + (m % 7))  # wake-ups 1..7 periods apart
        plan = s.plan(now, k)
        k = plan.target if plan else k
    assert s.summary(now, k)["rt.sim_over_wall"] == pytest.approx(1.0, abs=0.002)


def test_a_step_without_a_command_of_its_own_tick_is_stale() -> None:
    s = Schedule(0.001, 0.0)
    assert not s.stale_step(5, 5)
    assert s.stale_step(6, 5)
    assert s.stale_step(0, None)
    assert s.stale == 2


def test_invalid_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="dt"):
        Schedule(0.0, 0.0)
    with pytest.raises(ValueError, match="end_tick"):
        Schedule(0.001, 0.0, end_tick=-1)


def test_one_wake_up_steps_at_most_the_catch_up_time_and_the_rest_follows() -> None:
    s = Schedule(0.001, 0.0, end_tick=1000)
    first = s.plan(0.5, 0)  # 500 periods due at once
    assert first is not None and first.steps == s.max_steps == 50 and first.late_s == pytest.approx(0.45)
    k = first.target
    while (plan := s.plan(0.5, k)) is not None:  # the backlog, in wake-ups at the same instant
        k = plan.target
    assert k == 500 and s.stepped == 500 and s.published + s.missed == 501
