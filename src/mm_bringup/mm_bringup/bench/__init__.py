"""`mm bench`: how fast each layer of the workspace runs on this machine, in one table.

Rows, measured in one run so that the ratios hold on a noisy machine (each row names the CPU model,
the core count and the git commit); the groups are the functions of :data:`rows.ROWS`, in order:

- ``machine:python`` and ``machine:numpy``, first and last in every run (``--only`` runs too): two fixed
  workloads (:data:`table.MACHINE_WORKLOADS`), a yardstick of the machine's speed that day;
- ``physics``: the bare PyBullet plant stepped with constant torques (no controllers, no ROS);
  ``physics model``: the exact-model plant (:mod:`mm_sim.model_plant`) at its own step, against PyBullet;
- ``law:*``: per-tick cost of each law on the states of an in-process run, median and p99;
- ``in-process``, ``in-process model``: :class:`mm_bringup.orchestration.inprocess.InProcessLoop` on each plant, against
  the sum of its parts (bare plant + ``law:<default controller>`` + ``law:reference`` medians);
- ``floor``, ``floor composed``: the same chain of nodes, topics, types and QoS doing no work
  (:mod:`floor`), a process per node and in one process;
- ``graph``, ``graph composed``: the `mm run` graph in lockstep, recorder included, the bridge's own loop
  time per tick (``loop.us_per_tick`` of its last /diagnostics), against the floor; ``dds``: graph minus
  in-process;
- ``analysis``: ``mm analyze`` on the graph's bag at the default rate [messages/s], its two paths, and per machine;
- ``study``: the same study samples bare and on Ray with 1 and 2 workers; the batched engine's cost per
  robot-tick for each paper controller against the scalar engine's, and the forward dynamics' share of it
  (its floor); the same batches bare and on Ray with 1 and 2 workers; ``study:paper_box_1000``, the shipped
  paper_box study end to end on two workers, extrapolated;
- ``realtime``: the graph in real-time mode (both transports).

Real-time factor (RTF) = sim seconds per wall second. Targets are figures or ratios of the same run
(docs/performance.md); no figure is asserted anywhere: the table is a measurement, not a test.
"""

from mm_bringup.bench.analysis import AnalysisTiming, bench_analysis, time_analysis
from mm_bringup.bench.cli import add_arguments, main_bench
from mm_bringup.bench.graph import GRAPH_MODES, GraphRun, bridge_loop_stats, realtime_row, run_graph
from mm_bringup.bench.measure import bench_inprocess, bench_laws, bench_physics
from mm_bringup.bench.rows import ONLY, ROWS, Bench, BenchOptions, bench
from mm_bringup.bench.study import StudyTiming, bench_study
from mm_bringup.bench.table import (MACHINE_WORKLOADS, TARGETS, Row, format_rows, git_commit, machine,
                                    machine_workloads, markdown_into, rows_from_json, rows_to_json)

__all__ = ["AnalysisTiming", "Bench", "BenchOptions", "GRAPH_MODES", "GraphRun", "MACHINE_WORKLOADS",
           "ONLY", "ROWS", "Row", "StudyTiming", "TARGETS", "add_arguments", "bench",
           "bench_analysis", "bench_inprocess", "bench_laws", "bench_physics", "bench_study", "bridge_loop_stats",
           "format_rows", "git_commit", "machine", "machine_workloads", "main_bench", "markdown_into",
           "realtime_row", "rows_from_json", "rows_to_json", "run_graph", "time_analysis"]
