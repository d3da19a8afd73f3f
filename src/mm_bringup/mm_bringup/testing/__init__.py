"""The test kit: topic-level tests of ROS 2 nodes against the mm graph, as a pytest plugin.

Installed with mm_bringup, it loads in every pytest run (entry point ``pytest11``, name ``mm_bringup``;
``-p no:mm_bringup`` turns it off) and provides the fixtures ``ros_domain``, ``peer``, ``node_processes``
and ``mm_run`` (:mod:`mm_bringup.testing.plugin`). The classes behind them are importable from here:

- :class:`Peer` (:mod:`~mm_bringup.testing.peer_node`): a node that publishes with the contract's QoS and
  collects messages, on its own rclpy context and domain;
- :class:`NodeProcesses`, :func:`start_nodes`, :func:`stop_nodes`, :func:`assert_clean_exit`
  (:mod:`~mm_bringup.testing.node_processes`): executables started with parameters, stopped with SIGINT;
- :class:`MmRun`, :func:`run_mm`, :func:`bag_messages`, :func:`bag_payloads`
  (:mod:`~mm_bringup.testing.runs`): a short `mm run` and what its bag holds;
- :func:`sensor_messages`, :func:`reference_messages` (:mod:`~mm_bringup.testing.conversions`): a controller's
  inputs for a given state and reference, built as the bridge and the generator build them;
- :func:`start_launch`, :func:`finish` (:mod:`~mm_bringup.testing.launches`): the launch file run as
  ``ros2 launch`` runs it, checked by its exit status and its log.

Names resolve on first use, so importing this package (as pytest does at start) loads no ROS module.
Guide and example: docs/testing.md.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what the names below resolve to, for type checkers
    from mm_bringup.testing.node_processes import (CONTROL_INPUTS, CONTROL_NODES, CONTROL_OUTPUTS, DESIRED_VELOCITY,
                                                   STOP_TIMEOUT_S, NodeProcesses, assert_clean_exit,
                                                   find_node_executable, stack_dump, start_nodes, stop_nodes)
    from mm_bringup.testing.peer_node import TIMEOUT_S, Peer, contract_qos
    from mm_bringup.testing.conversions import reference_messages, sensor_messages
    from mm_bringup.testing.launches import finish, start_launch
    from mm_bringup.testing.runs import MmRun, bag_messages, bag_payloads, run_mm, stamp_ns

#: Public name -> submodule that defines it.
_EXPORTS = {
    "Peer": "peer_node", "contract_qos": "peer_node", "TIMEOUT_S": "peer_node",
    "NodeProcesses": "node_processes", "start_nodes": "node_processes", "stop_nodes": "node_processes",
    "assert_clean_exit": "node_processes", "stack_dump": "node_processes", "find_node_executable": "node_processes",
    "STOP_TIMEOUT_S": "node_processes", "CONTROL_NODES": "node_processes", "CONTROL_INPUTS": "node_processes",
    "CONTROL_OUTPUTS": "node_processes", "DESIRED_VELOCITY": "node_processes",
    "MmRun": "runs", "run_mm": "runs", "bag_messages": "runs", "bag_payloads": "runs", "stamp_ns": "runs",
    "sensor_messages": "conversions", "reference_messages": "conversions",
    "start_launch": "launches", "finish": "launches",
}

__all__ = [  # the keys of _EXPORTS (a test keeps them equal)
    "CONTROL_INPUTS", "CONTROL_NODES", "CONTROL_OUTPUTS", "DESIRED_VELOCITY", "MmRun", "NodeProcesses", "Peer",
    "STOP_TIMEOUT_S", "TIMEOUT_S", "assert_clean_exit", "bag_messages", "bag_payloads", "contract_qos",
    "find_node_executable", "finish", "reference_messages", "run_mm", "sensor_messages", "stack_dump", "stamp_ns",
    "start_launch", "start_nodes", "stop_nodes",
]


def __getattr__(name: str) -> Any:
    """`name` from its submodule (PEP 562), imported on first use."""
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
