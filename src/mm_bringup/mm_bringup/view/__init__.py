"""The live Foxglove view's pure parts (no ROS): :mod:`.config`, the ``foxglove_view`` node's parameters, and
:mod:`.tf`, the robot's frames as tf carries them. The node: :mod:`mm_bringup.nodes.foxglove_view`.

Importing the package imports neither.
"""

__all__ = ["config", "tf"]
