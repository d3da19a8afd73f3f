"""`mm run`: the paper's experiment end to end, every node its own OS process.

1. Validate the whole configuration (gains, trajectory, preset, overrides) before starting
   anything (:func:`mm_bringup.orchestration.run_config.prepare`); a bad value exits with status 2 and a message
   naming file, field, value and range.
2. Write the run's ROS parameters file ``DIR/params.yaml`` (what each node gets, also usable with
   ``ros2 run ... --ros-args --params-file``) and ``DIR/run.json``.
3. Start recorder, trajectory generator, controllers and, last, the bridge, on the run's own
   ``ROS_DOMAIN_ID`` with discovery on localhost; wait until every endpoint of the contract is
   visible in the graph (no fixed sleeps); the bridge then steps the lockstep loop to the end.
4. Stop every node with SIGINT (the recorder finalizes its bag), check each exit code; if a node
   died, say which, with the tail of its log; the bag is finalized (or recovered) and analysed
   all the same.
   Death policy: any node's death ends the run (status 1). When a controller or the trajectory
   generator dies while the bridge and the recorder live, the run goes on for a grace period of
   twice ``lockstep_timeout_s`` (realtime: ``watchdog_timeout_s``) + :data:`DEATH_GRACE_S` of wall time,
   so that the bag shows the bridge's watchdog zeroing the missing torques; then it stops. A dead
   bridge or recorder stops the run at once. Each wait is bounded: no dead node makes a run hang.
   The Foxglove view (``--foxglove``, :mod:`mm_bringup.nodes.foxglove_view`) is an observer outside the
   contract, its own process in both modes: its death is reported as a warning and the run goes on.
5. Analyse the bag: ``metrics.json``, ``report.md``, ``figures/``; check that every per-tick topic
   holds one message per tick.

The wall time of each phase (:data:`PHASES`) goes into ``run.json`` (``phases_s``) and the last line printed.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mm_bringup.analysis import tracking
from mm_bringup.bag import BagDamagedError, bag_info, recover
from mm_bringup.orchestration.graph import ANY_NODE, endpoints, node_command, node_names, per_tick_topics
from mm_bringup.orchestration.processes import NodeSpec, ProcessGroup, RunningNode, lease_domain, ros_environment
from mm_bringup.orchestration.recorder_config import NODE_NAME as RECORDER
from mm_bringup.orchestration.run_checks import PUBLISHED, RunChecks, bridge_report, check_run, loop_times
from mm_bringup.orchestration.run_config import FOXGLOVE_VIEW, PreparedRun, RunOptions, prepare, write_params_file
from mm_description.errors import ConfigError, MmError
from mm_description.runtime.dds import PROFILES_VARIABLE
from mm_description.runtime.hosted import done_or_stalled
from mm_description.params import from_dict


#: Wall time [s] a run goes on after a controller's death, beyond the bridge's own timeout (module docstring).
DEATH_GRACE_S = 2.0
#: After the bridge's last tick, the wait for the bag ends when the recorder's counts have not grown for this
#: long [s] of wall time (it reports them every 0.25 s).
RECORDER_IDLE_S = 3.0
#: Executable (and process label) of the single-process composition mode (`--compose`).
CONTAINER = "container"
#: The consecutive phases of a run, timed on the wall clock (``run.json``: ``phases_s``, with their ``total``):
#: validating the options and writing the run's files; starting the nodes until the bridge's first tick (process
#: start-up, DDS discovery, the bridge's wait for every reader and writer to match); the loop, first tick to the
#: bridge's final report; stopping the nodes and finalizing the bag; the analysis (metrics, report, figures, counts).
PHASES = ("prepare", "start-up", "run", "stop", "analysis")


class PhaseClock:
    """Wall time [s] of consecutive phases: :meth:`end` closes the current one at a time.monotonic() instant."""

    def __init__(self, start: float | None = None) -> None:
        self.start = time.monotonic() if start is None else start
        self.last = self.start
        self.phases: dict[str, float] = {}
        #: Parts of a phase [s] (``run.json``: ``phase_parts_s``), e.g. the figures of the analysis.
        self.parts: dict[str, float] = {}

    def end(self, name: str, at: float | None = None) -> None:
        """Close phase `name` at `at` (default: now), never before the previous phase's end."""
        at = max(self.last, time.monotonic() if at is None else at)
        self.phases[name] = self.phases.get(name, 0.0) + at - self.last
        self.last = at

    def as_dict(self) -> dict[str, float]:
        """Every phase of :data:`PHASES` (0 for one not reached) and ``total``, rounded to ms."""
        out = {name: round(self.phases.get(name, 0.0), 3) for name in PHASES}
        out["total"] = round(self.last - self.start, 3)
        return out


@dataclass
class RunResult:
    """What a run produced. `failures`: human-readable reasons the run is not clean."""

    out: Path
    exit_codes: dict[str, int]
    failures: list[str]
    metrics: dict[str, Any] | None = None
    wall_s: float = 0.0
    warnings: list[str] = field(default_factory=list)  # what went wrong without failing the run
    phases_s: dict[str, float] = field(default_factory=dict)  # PHASES and their total [s]
    checks: RunChecks | None = None  # what the bag's checks found (mm_bringup.orchestration.run_checks)


class _Progress:
    """A one-line progress bar on stderr: sim time, share done, real-time factor."""

    def __init__(self, duration_s: float, *, enabled: bool) -> None:
        self.duration_s = duration_s
        self.enabled = enabled and sys.stderr.isatty() or enabled and os.environ.get("MM_PROGRESS") == "1"
        self.start = time.monotonic()
        self.last = 0.0

    def update(self, sim_s: float, *, final: bool = False) -> None:
        now = time.monotonic()
        if not self.enabled or (not final and now - self.last < 0.2):
            return
        self.last = now
        wall = max(now - self.start, 1e-9)
        share = min(1.0, sim_s / self.duration_s) if self.duration_s > 0 else 1.0
        bar = "#" * int(30 * share)
        sys.stderr.write(f"\r[{bar:<30s}] sim {sim_s:7.2f}/{self.duration_s:.2f} s  RTF {sim_s / wall:5.2f}x")
        if final:
            sys.stderr.write("\n")
        sys.stderr.flush()


def execute(run: PreparedRun, *, started_at: float | None = None,
            on_progress: Callable[[float], None] | None = None) -> RunResult:
    """Start the graph, run it to the end, stop it, analyse the bag. Without a chosen domain, the run holds a
    lease on a free one (:func:`mm_bringup.orchestration.processes.lease_domain`) from start to end. `started_at`:
    time.monotonic() when the run's preparation began (the ``prepare`` phase; default: now). `on_progress`:
    called with the sim time the bridge has reported [s], from the supervisor's thread, while the loop runs."""
    clock = PhaseClock(started_at)
    lease = lease_domain() if run.domain_id is None else None
    try:
        result = _execute(run, run.domain_id if lease is None else lease.domain_id, clock, on_progress)
    finally:
        if lease is not None:
            lease.release()
    result.phases_s = clock.as_dict()
    info_path = run.out / "run.json"
    info = json.loads(info_path.read_text(encoding="utf-8"))
    parts = {name: round(value, 3) for name, value in clock.parts.items()}
    info_path.write_text(json.dumps({**info, "phases_s": result.phases_s, "phase_parts_s": parts}, indent=2) + "\n")
    return result


def _execute(run: PreparedRun, domain: int, clock: PhaseClock,
             on_progress: Callable[[float], None] | None) -> RunResult:
    run.out.mkdir(parents=True, exist_ok=True)
    params_path = run.out / "params.yaml"
    write_params_file(run, params_path)
    (run.out / "run.json").write_text(json.dumps({**run.info, "domain_id": domain}, indent=2) + "\n")
    env = ros_environment(domain_id=domain)
    names = node_names(run.options.controller, run.options.without)
    failures: list[str] = []
    warnings: list[str] = []
    t_start = time.monotonic()
    group = ProcessGroup(env=env, log_dir=run.out / "logs")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    os.environ[PROFILES_VARIABLE] = env[PROFILES_VARIABLE]  # the supervisor's own participant, too
    supervisor = None
    progress = _Progress(run.duration_s, enabled=run.options.progress)
    exit_codes: dict[str, int] = {}
    loop_end: float | None = None
    preload: threading.Thread | None = None
    try:
        clock.end("prepare")
        ros_args = ("--params-file", str(params_path))
        if run.options.foxglove_port is not None:  # first, so that it sees the run from its first tick
            group.start(NodeSpec(name=FOXGLOVE_VIEW, executable=FOXGLOVE_VIEW, ros_args=ros_args, essential=False))
        if run.options.compose:
            # One process hosts every node; it ends when its bridge is done and its recorder holds every tick.
            bridge = group.start(NodeSpec(name=CONTAINER, executable=CONTAINER,
                                          args=("--controller", run.options.controller, "--nodes", ",".join(names)),
                                          ros_args=ros_args, rename=False))
        else:
            for name in names:
                executable, args = node_command(name, run.options.controller)
                group.start(NodeSpec(name=name, executable=executable, args=args, ros_args=ros_args))
            bridge = group.nodes["bridge"]
        # The supervisor (rclpy's import, its DDS participant) starts while the nodes import theirs; no fork after it.
        from mm_bringup.nodes.supervisor import Supervisor  # noqa: PLC0415 - rclpy only when running

        supervisor = Supervisor(domain_id=domain)
        expected = endpoints(run.options.controller, run.options.without)
        died: list[RunningNode] = []

        def collect() -> None:
            # The bridge ending with status 0 is the end of the run, not a death; an observer's death is a warning.
            for n in group.poll():
                if not n.spec.essential:
                    warnings.append(f"node {n.spec.name} died with exit code {n.returncode}; the run went on; "
                                    f"last lines of {n.log_path}:\n{n.tail()}")
                elif not (n is bridge and n.returncode == 0):
                    died.append(n)

        def graph_ready() -> bool:
            collect()
            return bool(died) or bridge.returncode is not None or not supervisor.missing(expected)

        if not supervisor.spin_until(graph_ready, timeout_s=run.options.graph_timeout_s):
            missing = ", ".join(f"{'pub' if e.publisher else 'sub'} "
                                f"{f'your node (--without {run.options.without})' if e.node == ANY_NODE else e.node} "
                                f"{e.topic}" for e in supervisor.missing(expected)[:8])
            failures.append(f"the graph did not form within {run.options.graph_timeout_s:.0f} s; missing: {missing}")
        else:
            clock.parts["start-up: every endpoint visible to the supervisor"] = time.monotonic() - clock.last
            if run.options.analyse:  # the supervisor idles through the loop: it imports the analysis meanwhile
                preload = threading.Thread(target=_import_analysis, name="import-analysis", daemon=True)
                preload.start()

            def bridge_done() -> bool:
                collect()
                return bool(died) or bridge.returncode is not None

            def tick() -> None:
                progress.update(supervisor.sim_time_s)
                if on_progress is not None:
                    on_progress(supervisor.sim_time_s)

            supervisor.spin_until(bridge_done, timeout_s=run.duration_s * 50 + 120.0, on_tick=tick)
            loop_end = time.monotonic()
            survivors = {"bridge", "recorder"}
            if died and bridge.returncode is None and not survivors & {n.spec.name for n in died}:
                # A controller or the trajectory generator died: let the bridge's watchdog act and the
                # recorder record it (module docstring, death policy), then stop.
                dead = len(died)

                def another_death() -> bool:
                    collect()
                    return len(died) > dead or bridge.returncode is not None

                supervisor.spin_until(another_death, timeout_s=_death_grace_s(run))
            progress.update(supervisor.sim_time_s, final=True)
            if bridge.returncode is None and not died:
                failures.append("the bridge did not finish in time")
            elif not died and not run.options.compose:
                # Everything published has been sent; wait until the recorder reports it written.
                ticks = round(run.duration_s * run.control_rate_hz)
                topics = per_tick_topics(run.options.controller, realtime=run.options.realtime)
                report = supervisor.diagnostics.get("bridge", {})  # real time: fewer published than ticks
                want = {t: int(report.get(f"{PUBLISHED}{t}", ticks)) for t in topics}
                # As long as the recorder's counts grow (a loaded machine: it may be seconds behind the bridge).
                supervisor.spin_until(done_or_stalled(lambda: all(supervisor.recorded(t) >= want[t] for t in topics),
                                                      lambda: sum(min(supervisor.recorded(t), want[t]) for t in topics),
                                                      idle_s=RECORDER_IDLE_S),
                                      timeout_s=run.duration_s * 50 + 120.0)
        for node in died:
            how = f" (killed by {signal.Signals(-node.returncode).name})" if (node.returncode or 0) < 0 else ""
            failures.append(f"node {node.spec.name} died with exit code {node.returncode}{how}; "
                            f"last lines of {node.log_path}:\n{node.tail()}")
    except KeyboardInterrupt:
        failures.append("interrupted by the user")
    finally:
        stopping = time.monotonic()
        # The recorder last: a writer's stop waits for its last samples to be acknowledged (the bridge's does).
        last = [n for n in group.nodes if n == RECORDER]
        exit_codes = group.stop([n for n in group.nodes if n not in last])
        if last:
            exit_codes.update(group.stop(last))
        clock.parts["stop: SIGINT until every node exited"] = time.monotonic() - stopping
        if supervisor is not None:
            supervisor.close()
    first, finished = (None, None) if supervisor is None else (supervisor.first_tick_at, supervisor.finished_at)
    if finished is not None and loop_end is not None:
        clock.parts["stop: the bridge's final report until its exit"] = loop_end - finished
    elif loop_end is not None and (run.out / "bag").is_dir():  # the supervisor heard no report: a short run
        first, finished = loop_times(first, loop_end, bridge_report(run.out / "bag"))
    clock.end("start-up", at=first)
    clock.end("run", at=finished or loop_end)
    for name, code in exit_codes.items():
        if code != 0 and not any(f.startswith(f"node {name} ") for f in failures + warnings):
            line = f"node {name} exited with code {code}; last lines:\n{group.nodes[name].tail()}"
            (failures if group.nodes[name].spec.essential else warnings).append(line)
    result = RunResult(out=run.out, exit_codes=exit_codes, failures=failures, wall_s=time.monotonic() - t_start,
                       warnings=warnings)
    bag_dir = run.out / "bag"
    try:
        bag_info(bag_dir)
    except BagDamagedError:
        report = recover(bag_dir)
        failures.append(f"the recorder did not finalize its bag; recovered {report.message_count} messages")
    except MmError as exc:
        failures.append(f"no usable bag: {exc}")
        clock.end("stop")
        return result
    clock.end("stop")
    if preload is not None:  # no import runs in two threads at once
        preload.join()
    # Checked with or without analysis: a bag missing ticks, a stray writer, a verdict past the budget or a
    # divergence must never pass as a clean run (mm_bringup.orchestration.run_checks, also the launch file's end
    # of run).
    loaded = None
    t_load = time.monotonic()
    if run.options.analyse:
        try:
            loaded = tracking.load_run(bag_dir)
        except tracking.AnalysisError as exc:  # e.g. a run interrupted before its first tick: nothing to analyse
            failures.append(f"the bag could not be analysed: {exc}")
    t_checks = time.monotonic()
    checks = check_run(bag_dir, run.options.controller, realtime=run.options.realtime,
                       control_rate_hz=run.control_rate_hz, without=run.options.without,
                       budget=run.options.realtime_budget, run=loaded)
    clock.parts["analysis: checks"] = time.monotonic() - t_checks
    result.checks = checks
    failures.extend(checks.failures)
    warnings.extend(checks.warnings)
    if loaded is not None:
        # Figures in this process: it ran the supervisor's DDS participant, whose native threads make
        # forking figure workers (mm_bringup.analysis.figures) a risk; `mm analyze` in a fresh process forks them.
        try:
            result.metrics = analyse_bag(bag_dir, run.out, info=run.info, figure_workers=1, timings=clock.parts,
                                         run=loaded, notes=checks.notes)
        except tracking.AnalysisError as exc:  # e.g. too few ticks for the metrics
            failures.append(f"the bag could not be analysed: {exc}")
            loaded = None
    if loaded is not None and result.metrics is not None:
        clock.parts["analysis: metrics"] += t_checks - t_load  # reading the bag
        result.metrics["wall_s"] = result.wall_s
        result.metrics["lost"] = checks.lost
        if run.options.realtime:
            result.metrics["realtime"] = checks.realtime
        if checks.diverged:
            result.metrics["diverged"] = checks.diverged
        tracking.write_metrics(result.metrics, run.out / "metrics.json")
    clock.end("analysis")
    return result


def _import_analysis() -> None:
    """Import what :func:`analyse_bag` and :func:`bridge_report` use (matplotlib and its font list, Pinocchio,
    rosbags' type store), so that the analysis after the loop finds them imported. One that fails is left to
    the analysis, which reports it."""
    try:
        import matplotlib.font_manager  # noqa: F401, PLC0415
        import pinocchio  # noqa: F401, PLC0415
        from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415

        import mm_bringup.analysis.figures  # noqa: F401, PLC0415
        import mm_control.gains  # noqa: F401, PLC0415

        get_typestore(Stores.ROS2_JAZZY)
    except Exception:  # noqa: BLE001 - the analysis imports them again and reports what fails
        pass


def _death_grace_s(run: PreparedRun) -> float:
    """Wall time [s] the run goes on after a controller's death: two of the bridge's timeouts (the tick the dead
    node missed applies its last command, the next one zero torque) + DEATH_GRACE_S."""
    from mm_sim.bridge_config import BridgeConfig  # noqa: PLC0415

    bridge = run.node_parameters.get("bridge", {})
    key = "watchdog_timeout_s" if run.options.realtime else "lockstep_timeout_s"
    return 2.0 * float(bridge.get(key, getattr(BridgeConfig(), key))) + DEATH_GRACE_S


def analyse_bag(bag_dir: Path, out: Path, *, info: Mapping[str, Any] | None = None,
                figure_workers: int | None = None, timings: dict[str, float] | None = None,
                run: tracking.RunData | None = None, notes: Sequence[str] = ()) -> dict[str, Any]:
    """metrics.json, report.md and figures/ for the bag in `bag_dir`, written into `out`. `run`: the bag already
    read (:func:`mm_bringup.analysis.tracking.load_run`); `notes`: lines report.md states first (the run's checks).

    The figures are drawn by `figure_workers` forked processes (None: one per core; 1: in
    this process), see :func:`mm_bringup.analysis.figures.write_figures`. `timings`, if given, gets the wall
    time [s] of the bag's reading and the metrics (``analysis: metrics``) and of the figures (``analysis: figures``).
    """
    t0 = time.monotonic()
    from mm_bringup.analysis.figures import write_figures  # noqa: PLC0415 - matplotlib only when asked

    run = tracking.load_run(bag_dir) if run is None else run
    info = dict(info or _sidecar_info(bag_dir))
    lyap = None
    sliding = tracking.lyapunov_gain(str(info.get("controller", "")), info.get("gains"))
    if sliding is not None and bool(np.isfinite(run.V_des[:, 3]).any()):
        # The run's own gains file; V3 of the robot the plant simulated (its true M).
        robot = from_dict(info.get("robot") or {})
        lyap = tracking.lyapunov_series(run, K=sliding[0], params=robot, K_node=sliding[1])
    metrics = tracking.compute_metrics(run, info=info, V3=None if lyap is None else lyap["V3"])
    if info.get("without"):  # a node of the user's served these topics (`mm run --without`)
        metrics["without"] = info["without"]
    t1 = time.monotonic()
    figures = write_figures(run, out / "figures", controller=str(metrics["controller"]),
                            arm_window_s=tuple(metrics["window"]["arm_s"]), lyapunov=lyap, workers=figure_workers)
    if timings is not None:
        timings["analysis: metrics"] = t1 - t0
        timings["analysis: figures"] = time.monotonic() - t1
    tracking.write_metrics(metrics, out / "metrics.json")
    tracking.write_report(metrics, out / "report.md", figures=figures, notes=notes)
    return metrics


def _sidecar_info(bag_dir: Path) -> dict[str, Any]:
    """The run.json written beside a bag by `mm run`, if any."""
    path = Path(bag_dir).parent / "run.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def summarize(result: RunResult) -> str:
    """The text `mm run` prints at the end: the RMSE table and where everything is."""
    lines = []
    if result.metrics:
        m = result.metrics
        cols = {"true": m["rmse_true"], "measured": m["rmse_measured"]}
        paper = tracking.PAPER_RMSE.get(str(m["controller"]))
        if paper:
            cols["paper"] = paper
        if m.get("without"):
            lines.append(f"{m['without']}: left out (--without), a node of yours in its place")
        marks, note = tracking.paper_marks(m) if paper else ({}, "")
        lines += [tracking.format_table(cols, title=f"RMSE {m['controller']}", marks=marks), *([note] if note else []),
                  ""]
    lines.append(f"run directory: {result.out}  (report: {result.out / 'report.md'})")
    if result.phases_s:
        lines.append(f"wall time {result.phases_s['total']:.1f} s: "
                     + ", ".join(f"{name} {result.phases_s[name]:.1f}" for name in PHASES))
    else:
        lines.append(f"wall time {result.wall_s:.1f} s")
    verdict = None if result.checks is None else result.checks.verdict
    if verdict is not None and verdict.line() not in result.warnings + result.failures:
        lines.append(verdict.line())  # within budget: said once, as the warnings and failures say theirs
    for warning in result.warnings:
        lines.append(f"WARNING: {warning}")
    for problem in result.failures:
        lines.append(f"FAILED: {problem}")
    return "\n".join(lines)


def main_run(options: RunOptions, argv_hint: Sequence[str] = ()) -> int:
    """Run and print; exit status 0 clean, 1 failed run, 2 bad configuration."""
    started_at = time.monotonic()
    try:
        prepared = prepare(options)
    except ConfigError as exc:
        print(f"mm run: configuration error: {exc}", file=sys.stderr)
        return 2
    result = execute(prepared, started_at=started_at)
    print(summarize(result))
    return 1 if result.failures else 0
