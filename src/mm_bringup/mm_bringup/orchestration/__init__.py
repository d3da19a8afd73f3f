"""How one experiment runs: `mm run`'s graph of node processes, the launch file's arguments, the in-process engine.

:mod:`.run_config` checks a run's options and gives every node its parameters; :mod:`.graph` is the node graph of
a run (pure data, from the controller registry); :mod:`.processes` starts, watches and stops the node processes;
:mod:`.run` runs the graph end to end and :mod:`.run_checks` checks its bag; :mod:`.launch_args` gives
``experiment.launch.py`` the same nodes and parameters; :mod:`.recorder_config` is the recorder's parameter
schema; :mod:`.inprocess` steps the same closed loop in one process, without DDS; :mod:`.interrupt` remembers a
stop asked by a signal. None imports ROS (the run's supervisor node, :mod:`mm_bringup.nodes.supervisor`, loads
rclpy when a run starts), and importing the package imports none of them.
"""

__all__ = ["graph", "inprocess", "interrupt", "launch_args", "processes", "recorder_config", "run", "run_checks",
           "run_config"]
