"""The parameters of the ``foxglove_view`` node, once (no ROS): read at start, read-only."""

from __future__ import annotations

from mm_description.schema import ParamSpec, ParamType, Schema

NODE_NAME = "foxglove_view"

PARAMETERS = Schema(NODE_NAME, (
    ParamSpec("port", ParamType.INTEGER, 8765, "TCP port of the Foxglove WebSocket server (Foxglove's default "
              "connection string is ws://localhost:8765)", "-", (1, 65535)),
    ParamSpec("host", ParamType.STRING, "127.0.0.1", "address the Foxglove WebSocket server binds to "
              "(127.0.0.1: this machine only)"),
))
