"""The checks at the end of a graph run, one implementation for `mm run` and the launch file (no ROS, no `launch`).

What a finished bag must show (:func:`check_run`):

- counts: every per-tick topic holds one message per tick (lockstep), the bridge's topics one per published
  tick (real time); messages the bridge published that the bag lacks are counted (``lost``), a failure in
  lockstep, a warning in real time (:func:`check_counts`, :func:`losses`);
- one writer per topic of the contract: a node outside the run that publishes on a command topic (a second
  ``/wheel_effort`` writer) fails the run, naming the topic (:func:`extra_publishers`, from the
  ``matched_publishers:<topic>`` every node reports on /diagnostics);
- real time: the verdict on the stale-command share and the missed-deadline share against the budget below
  (:func:`realtime_verdict`);
- in every mode: no divergence, by the study engine's rules (:func:`divergence`).

The bridge's final report in a bag (:func:`bridge_report`) also times the run's loop (:func:`loop_times`), for
`mm run` and for its supervisor node.

The budget (docs/reliability.md, "The real-time budget"). A stale period is a control period stepped without
the command that answers its own state; a missed deadline is a tick whose state was never published (the
controllers never saw it). Both are shares of the ticks stepped.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mm_description import topics as T
from mm_description.errors import ConfigError, MmError

#: Key prefix of the bridge's final /diagnostics report: messages it published per topic.
PUBLISHED = T.PUBLISHED
#: Sim over wall time below which a real-time run warns that the plant could not be computed in real time.
REALTIME_BEHIND = 0.95

#: Share [-] of the periods stepped, for stale commands and for missed deadlines alike, up to which a real-time
#: run is within budget: lockstep has none of either, and at 5 % the law still answers 19 periods in 20 with
#: the command computed for their own state, so the run's metrics stay those of the sampled law it runs.
BUDGET_SHARE = 0.05
#: Share [-] above which a real-time run fails: from one period in four on, the loop that ran is a delayed,
#: slower one, not the paper's (the 500 Hz runs measured here, bench table of docs/performance.md: 88-100 %
#: stale, 6-21 % missed; the two runs that diverged held 97.8 % stale periods).
FAILING_SHARE = 0.25
#: The three verdicts of a real-time run.
WITHIN, DEGRADED, FAILED = "within budget", "degraded", "failed"
#: `--realtime-budget` (launch: ``realtime_budget``): ``on`` makes a failed verdict fail the run; ``off`` prints
#: the verdict and exits as the other checks say.
BUDGET_CHOICES = ("on", "off")


def parse_budget(name: str, text: str) -> bool:
    """`text` (on | off, any case) as whether the real-time budget is enforced; ConfigError naming `name`."""
    value = str(text).strip().lower()
    if value not in BUDGET_CHOICES:
        raise ConfigError(name, text, " | ".join(BUDGET_CHOICES))
    return value == "on"


@dataclass(frozen=True)
class RealtimeVerdict:
    """A real-time run of `controller` against the budget: `stale` and `missed` of `ticks` stepped periods."""

    controller: str
    ticks: int
    stale: int
    missed: int
    enforced: bool = True  # False: --realtime-budget off (a failed verdict is printed, not a failure)

    @property
    def stale_share(self) -> float:
        """Stale-command periods over the periods stepped [-]."""
        return self.stale / self.ticks if self.ticks else 0.0

    @property
    def missed_share(self) -> float:
        """Missed deadlines over the periods stepped [-]."""
        return self.missed / self.ticks if self.ticks else 0.0

    @property
    def status(self) -> str:
        """:data:`WITHIN`, :data:`DEGRADED` or :data:`FAILED` (a share above its failing bound)."""
        worst = max(self.stale_share, self.missed_share)
        if worst > FAILING_SHARE:
            return FAILED
        if worst > BUDGET_SHARE:
            return DEGRADED
        return WITHIN

    def line(self) -> str:
        """The verdict line of the console and report.md."""
        shares = (f"stale commands {100 * self.stale_share:.1f} % ({self.stale} of {self.ticks} ticks), "
                  f"missed deadlines {100 * self.missed_share:.1f} % ({self.missed})")
        head = f"real-time verdict ({self.controller}): {self.status}"
        if self.status == WITHIN:
            return f"{head}: {shares}; budget {100 * BUDGET_SHARE:g} % each"
        if self.status == DEGRADED:
            return (f"{head}: {shares}; above the budget of {100 * BUDGET_SHARE:g} %, within the failing bound "
                    f"of {100 * FAILING_SHARE:g} %")
        over = [name for name, share in (("stale commands", self.stale_share), ("missed deadlines", self.missed_share))
                if share > FAILING_SHARE]
        tail = "" if self.enforced else " (not enforced: the real-time budget is off)"
        return f"{head}: {shares}; {' and '.join(over)} above the failing bound of {100 * FAILING_SHARE:g} %{tail}"


def realtime_verdict(report: Mapping[str, str], controller: str, *, enforced: bool = True) -> RealtimeVerdict | None:
    """The verdict of the bridge's final report `report` (``rt.stepped_ticks``, ``rt.stale_ticks``,
    ``rt.missed_ticks``); None when it holds no real-time figures."""
    try:
        ticks, stale, missed = (int(float(report[k]))
                                for k in ("rt.stepped_ticks", "rt.stale_ticks", "rt.missed_ticks"))
    except (KeyError, ValueError):
        return None
    return RealtimeVerdict(controller=controller, ticks=ticks, stale=stale, missed=missed, enforced=enforced)


@dataclass
class RunChecks:
    """What the checks of a finished bag found. `failures` make the run fail (exit 1); `warnings` do not."""

    failures: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    lost: dict[str, int] = field(default_factory=dict)  # per topic: published by the bridge, not in the bag
    realtime: dict[str, float] = field(default_factory=dict)  # realtime_figures, with the verdict's shares
    verdict: RealtimeVerdict | None = None
    diverged: str = ""  # the divergence rule the run broke, '' if none

    @property
    def notes(self) -> list[str]:
        """The lines report.md adds: the real-time verdict and the divergence."""
        return ([self.verdict.line()] if self.verdict else []) + (
            [f"diverged: {self.diverged}"] if self.diverged else [])


def bridge_report(bag_dir: Path) -> dict[str, str]:
    """The key/values of the bridge's final /diagnostics report in the bag (key ``finished``), {} if none.
    The /diagnostics messages are read through the bag's index and decoded from the last one back."""
    found: dict[str, str] = {}
    for name, values in reversed(_statuses(bag_dir)):
        if name == T.BRIDGE_STATUS and T.FINISHED in values:
            return values
    return found


def loop_times(first_tick_at: float | None, loop_end: float, report: Mapping[str, str]
               ) -> tuple[float | None, float | None]:
    """The loop's first tick and end [time.monotonic() s] of a run whose supervisor heard no final report (the run
    was shorter than its discovery of the bridge): the end when the bridge's exit was seen (`loop_end`), the first
    tick the bag's final `report`'s ``loop.wall_s`` before it; (`first_tick_at`, None) without that key."""
    try:
        wall_s = float(report[T.LOOP_WALL_S])
    except (KeyError, ValueError):
        return first_tick_at, None
    start = loop_end - wall_s
    return (start if first_tick_at is None else min(first_tick_at, start)), loop_end


def _statuses(bag_dir: Path) -> list[tuple[str, dict[str, str]]]:
    """(name, key/values) of every status of every /diagnostics message in the bag, in bag order."""
    from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415

    from mm_bringup.analysis.columns import read_topics  # noqa: PLC0415

    store = get_typestore(Stores.ROS2_JAZZY)
    try:
        messages = read_topics(bag_dir, topics=[T.DIAGNOSTICS.name]).get(T.DIAGNOSTICS.name)
    except MmError:
        return []
    out = []
    for i in range(0 if messages is None else len(messages)):
        for status in store.deserialize_cdr(messages.data(i), messages.type).status:
            out.append((status.name, {kv.key: kv.value for kv in status.values}))
    return out


def losses(bag_dir: Path, report: Mapping[str, str]) -> dict[str, int]:
    """Messages the bridge published (its final report's ``published.<topic>``) that the bag does not hold, per
    topic; {} without a final report."""
    from mm_bringup.bag import bag_info  # noqa: PLC0415

    counts = bag_info(bag_dir).counts
    return {k[len(PUBLISHED):]: max(0, int(v) - counts.get(k[len(PUBLISHED):], 0))
            for k, v in report.items() if k.startswith(PUBLISHED)}


def realtime_figures(report: Mapping[str, str]) -> dict[str, float]:
    """The real-time loop's figures of the bridge's final report (mm_sim.realtime, mm_sim.loop_stats): sim over
    wall time, ticks stepped, published, missed, stale, and the jitter p50/p99 [us] against the due times."""
    keys = {"sim_over_wall": "rt.sim_over_wall", "sim_s": "rt.sim_s", "wall_s": "rt.wall_s",
            "stepped_ticks": "rt.stepped_ticks", "published_ticks": "rt.published_ticks",
            "missed_deadlines": "rt.missed_ticks", "stale_ticks": "rt.stale_ticks", "step_wall_s": "rt.step_wall_s",
            "jitter_p50_us": "loop.jitter_p50_us", "jitter_p99_us": "loop.jitter_p99_us"}
    return {name: float(report[key]) for name, key in keys.items() if key in report}


def check_counts(bag_dir: Path, controller: str, *, realtime: bool = False,
                 report: Mapping[str, str] | None = None) -> list[str]:
    """Lockstep: every per-tick topic must hold as many messages as there were ticks (/clock messages), and none
    the bridge published may be missing (`report`: its final /diagnostics, :func:`bridge_report`). Real time:
    the bridge's topics must hold one message per published tick (the bridge publishes the newest tick only);
    messages the recorder lost are not a failure there but counted (:func:`losses`)."""
    from mm_bringup.bag import bag_info  # noqa: PLC0415
    from mm_bringup.orchestration.graph import per_tick_topics  # noqa: PLC0415

    counts = bag_info(bag_dir).counts
    ticks = counts.get("/clock", 0)
    report = report or {}
    problems = []
    for topic in per_tick_topics(controller, realtime=realtime):
        published = report.get(PUBLISHED + topic)
        if realtime and published is not None:
            if counts.get(topic, 0) > int(published):
                problems.append(f"bag holds {counts.get(topic, 0)} messages on {topic}, more than the {published} "
                                "the bridge published")
            continue
        if counts.get(topic, 0) != ticks:
            problems.append(f"bag holds {counts.get(topic, 0)} messages on {topic}, expected {ticks} (one per tick)")
        elif published is not None and int(published) != ticks:
            problems.append(f"bag holds {ticks} messages on {topic}, the bridge published {published}")
    return problems


def expected_publishers(controller: str, without: str | None = None) -> dict[str, int]:
    """Writers per topic of the run's graph (:func:`mm_bringup.orchestration.graph.endpoints`; a left-out node's
    topics: one)."""
    from mm_bringup.orchestration.graph import endpoints  # noqa: PLC0415

    out: dict[str, int] = {}
    for e in endpoints(controller, without):
        if e.publisher:
            out[e.topic] = out.get(e.topic, 0) + 1
    return out


def matched_publishers(statuses: list[tuple[str, dict[str, str]]]) -> dict[str, tuple[int, str]]:
    """Per topic, the most writers any node's reader reported matched (``matched_publishers:<topic>``) and the
    node that reported it first."""
    out: dict[str, tuple[int, str]] = {}
    for name, values in statuses:
        for key, value in values.items():
            if key.startswith(T.MATCHED_PUBLISHERS) and value.isdigit():
                topic = key[len(T.MATCHED_PUBLISHERS):]
                if int(value) > out.get(topic, (-1, ""))[0]:
                    out[topic] = (int(value), name)
    return out


def extra_publishers(statuses: list[tuple[str, dict[str, str]]], controller: str,
                     without: str | None = None) -> list[str]:
    """A failure per topic of the graph on which some node's reader matched more writers than the graph has
    (a node outside the run publishing on it: its messages reached the run's readers)."""
    want = expected_publishers(controller, without)
    seen = matched_publishers(statuses)
    return [f"{n} publishers on {topic}, the run's graph has {want[topic]}: a node outside the run publishes on it "
            f"(seen by {node})" for topic, (n, node) in sorted(seen.items()) if topic in want and n > want[topic]]


def divergence(run: Any, control_rate_hz: float) -> str:
    """The first of the study engine's divergence rules (mm_bringup.study.engine.DivergenceMonitor) the recorded
    `run` (mm_bringup.analysis.tracking.RunData) breaks, with its time, '' if none.

    What a bag lacks at a tick is NaN in the RunData, which the engine's rows never are: a command not answered in
    time (real time) or lost enters the rules as 0, since the bridge rejects a non-finite command before the
    plant (counted); ground-truth joint states missing at a tick take the measured ones, as the analysis's
    truth does without them. The bag holds no per-tick saturation counts, so the rule of actuators saturated
    for DIVERGED_SATURATION_S is the engine's alone."""
    import numpy as np  # noqa: PLC0415

    from mm_bringup.orchestration.inprocess import run_data_rows, rows_run_data  # noqa: PLC0415
    from mm_bringup.study.engine import DivergenceMonitor  # noqa: PLC0415

    rows = run_data_rows(run)
    if not len(rows):
        return ""
    data = rows_run_data(rows)  # views of the copy: the caller's run is left as it was
    for effort in (data.wheel_effort, data.arm_effort):
        effort[~np.isfinite(effort)] = 0.0
    missing = np.isnan(data.gt_joints).all(axis=1)
    data.gt_joints[missing] = data.joints[missing]
    rows = run_data_rows(data)
    zeros = np.zeros(len(rows), dtype=np.int64)  # every tick a sample of its own: the state rules, row by row
    reasons = DivergenceMonitor(1.0 / control_rate_hz, zeros).update(rows, zeros)
    return next((r for r in reasons if r), "")


def check_run(bag_dir: Path, controller: str, *, realtime: bool, control_rate_hz: float,
              without: str | None = None, budget: bool = True, run: Any = None) -> RunChecks:
    """Every check of a finished bag (module docstring). `budget`: a failed real-time verdict fails the run
    (False: --realtime-budget off, printed only). `run`: the bag's RunData when the caller has loaded it
    (mm_bringup.analysis.tracking.load_run); loaded here otherwise. A bag the analysis cannot read is not checked for
    divergence (the caller reports why)."""
    out = RunChecks()
    statuses = _statuses(bag_dir)
    report = next((v for n, v in reversed(statuses) if n == T.BRIDGE_STATUS and T.FINISHED in v), {})
    out.failures += check_counts(bag_dir, controller, realtime=realtime, report=report)
    out.lost = losses(bag_dir, report)
    if realtime:  # the plant does not wait for the recorder: a loss is reported, counted, not hidden
        out.warnings += [f"the bag lost {n} of {report[PUBLISHED + t]} messages on {t} (the recorder fell behind)"
                         for t, n in out.lost.items() if n]
    out.failures += extra_publishers(statuses, controller, without)
    if realtime:
        out.realtime = realtime_figures(report)
        if out.realtime.get("sim_over_wall", 1.0) < REALTIME_BEHIND:
            rt = out.realtime
            out.warnings.append(f"sim time fell behind the wall clock: sim/wall {rt['sim_over_wall']:.3f}; computing "
                                f"the plant took {rt.get('step_wall_s', math.nan):.1f} s of "
                                f"{rt.get('wall_s', 0.0):.1f} s wall (a CPU too slow for it in real time)")
        out.verdict = realtime_verdict(report, controller, enforced=budget)
        if out.verdict is None:
            out.failures.append("no real-time verdict: the bag holds no final report of the bridge with its rt.* "
                                "figures")
        else:
            out.realtime.update(verdict=out.verdict.status, stale_share=round(out.verdict.stale_share, 6),
                                missed_share=round(out.verdict.missed_share, 6))
            if out.verdict.status == FAILED:
                (out.failures if budget else out.warnings).append(out.verdict.line())
            elif out.verdict.status == DEGRADED:
                out.warnings.append(out.verdict.line())
    if run is None:
        from mm_bringup.analysis import tracking  # noqa: PLC0415

        try:
            run = tracking.load_run(bag_dir)
        except tracking.AnalysisError:
            run = None
    if run is not None:
        out.diverged = divergence(run, control_rate_hz)
        if out.diverged:
            out.failures.append(f"the run diverged: {out.diverged} (the study engine's rule)")
    return out
