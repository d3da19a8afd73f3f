"""How every node process of the workspace runs: its process, and the code its node shells share.

The process: :mod:`.process` runs a node or hosts several and stops them on SIGINT or SIGTERM; :mod:`.parent`
stops a node with the process that started it; :mod:`.hosted` is what a hosted node offers its host;
:mod:`.watchdog` bounds the middleware's teardown; :mod:`.dds` sets its Fast DDS profile; :mod:`.allocator` holds
glibc's allocator steady. The node shells' shared code: :mod:`.parameters` (a node's schema declared and read back
validated), :mod:`.robot_parameters` (the robot description as parameters), :mod:`.qos` (the contract's QoS),
:mod:`.stamps`, :mod:`.diagnostics`, :mod:`.sync` (exact-stamp matching of a node's inputs).

The node shells' modules import rclpy (parent only inside :func:`~.parent.watch_parent`); hosted, watchdog,
allocator, dds and sync import no ROS, and mm_sim's lockstep and mm_bringup.orchestration.processes, which load
none, import sync, dds and parent. Importing the package imports none of its modules.
"""

__all__ = ["allocator", "dds", "diagnostics", "hosted", "parameters", "parent", "process", "qos",
           "robot_parameters", "stamps", "sync", "watchdog"]
