"""Wall-clock statistics of the bridge's control loop (no ROS): achieved rate, jitter, missed deadlines.

The bridge calls :meth:`LoopStats.tick` at the start of every control tick with the wall time
(``time.monotonic()`` [s]); :meth:`LoopStats.summary` gives the figures it reports on
/diagnostics (keys ``loop.*``) and that ``mm bench`` reads back from the bag.

Definitions (control period dt [s]):
- achieved rate [Hz]: (ticks - 1) / (wall time from the first to the last tick);
- jitter of tick k [s]: |(w_k - w_{k-1}) - dt|, the deviation of one wall period from dt;
- a missed deadline: a tick that started more than one period after it was due (counted by the
  caller, which owns the schedule, and passed in as ``missed``).
"""

from __future__ import annotations

import math

import numpy as np

#: At most this many periods are kept for the percentiles (about 17 min at 1 kHz); later ones are dropped.
MAX_SAMPLES = 1_000_000


class LoopStats:
    """Periods of a loop nominally running every `dt` [s] of wall time."""

    def __init__(self, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt = {dt!r}; expected a finite period > 0 s")
        self.dt = float(dt)
        self.ticks = 0
        self.first = math.nan
        self.last = math.nan
        self._periods = np.empty(1024)
        self._n = 0

    def tick(self, wall_s: float) -> None:
        """Record the start of one tick at wall time `wall_s` [s]."""
        if self.ticks:
            if self._n == len(self._periods) and self._n < MAX_SAMPLES:
                self._periods = np.resize(self._periods, min(2 * self._n, MAX_SAMPLES))
            if self._n < len(self._periods):
                self._periods[self._n] = wall_s - self.last
                self._n += 1
        else:
            self.first = wall_s
        self.last = wall_s
        self.ticks += 1

    @property
    def wall_s(self) -> float:
        """Wall time from the first to the last recorded tick [s] (0 before two ticks)."""
        return self.last - self.first if self.ticks > 1 else 0.0

    def summary(self, *, missed: int) -> dict[str, float | int]:
        """``loop.ticks``, ``loop.wall_s`` [s], ``loop.rate_hz`` [Hz], ``loop.us_per_tick`` [us],
        ``loop.jitter_p50_us``, ``loop.jitter_p99_us``, ``loop.jitter_max_us`` [us], ``loop.missed_deadlines``."""
        periods = self._periods[: self._n]
        if len(periods):
            jitter = np.abs(periods - self.dt) * 1e6
            p50, p99 = (float(v) for v in np.percentile(jitter, [50.0, 99.0]))
            worst = float(jitter.max())
            wall = self.wall_s
            rate = (self.ticks - 1) / wall if wall > 0 else 0.0
            us = wall / (self.ticks - 1) * 1e6
        else:
            p50 = p99 = worst = rate = us = 0.0
        return {"loop.ticks": self.ticks, "loop.wall_s": round(self.wall_s, 6), "loop.rate_hz": round(rate, 3),
                "loop.us_per_tick": round(us, 3), "loop.jitter_p50_us": round(p50, 3),
                "loop.jitter_p99_us": round(p99, 3), "loop.jitter_max_us": round(worst, 3),
                "loop.missed_deadlines": int(missed)}
