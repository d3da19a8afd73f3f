"""LoopStats: rate, jitter percentiles and memory that does not grow with the run."""

from __future__ import annotations

import pytest

from mm_sim.loop_stats import LoopStats


def test_a_perfect_loop_has_the_nominal_rate_and_no_jitter() -> None:
    s = LoopStats(0.002)
    for k in range(501):
        s.tick(10.0 + k * 0.002)
    out = s.summary(missed=0)
    assert out["loop.ticks"] == 501 and out["loop.rate_hz"] == pytest.approx(500.0)
    assert out["loop.us_per_tick"] == pytest.approx(2000.0) and out["loop.jitter_p99_us"] < 1.0


def test_late_periods_show_in_the_high_percentiles_and_the_maximum() -> None:
    s = LoopStats(0.001)
    t = 0.0
    for k in range(1000):
        t += 0.001 + (0.0005 if k % 50 == 0 else 0.0)
        s.tick(t)
    out = s.summary(missed=3)
    assert out["loop.jitter_p50_us"] < 1.0 and 499.0 < out["loop.jitter_p99_us"] < 501.0
    assert out["loop.jitter_max_us"] == pytest.approx(500.0, abs=1e-3) and out["loop.missed_deadlines"] == 3


def test_the_histogram_is_preallocated() -> None:
    s = LoopStats(0.002)
    size = s._histogram.nbytes
    for k in range(10_000):
        s.tick(k * 0.0021)
    assert s._histogram.nbytes == size


def test_an_invalid_period_is_refused() -> None:
    with pytest.raises(ValueError, match="dt"):
        LoopStats(0.0)


def test_a_scheduled_loop_measures_jitter_against_the_due_times() -> None:
    s = LoopStats(0.001)
    for k in range(100):
        s.tick(k * 0.001 + 0.0002, due_s=k * 0.001)  # every tick 200 us late, periods exact
    out = s.summary(missed=0)
    assert 199.0 < out["loop.jitter_p50_us"] < 201.0 and out["loop.jitter_max_us"] == pytest.approx(200.0, abs=1e-3)
