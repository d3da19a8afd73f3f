"""The paper's experiment for a full ROS 2 Jazzy install (the same graph `mm run` starts).

    ros2 launch mm_bringup experiment.launch.py controller:=computed_torque hardware:=ideal

Arguments: controller (decentralized | computed_torque), trajectory (a name or a file),
hardware (paper | ideal), plant (pybullet | model), seed, duration_s (0: the trajectory's),
record (true | false), bag (output directory of the recorder). Gains come from mm_control's
``config/gains.yaml``, the same file `mm run` uses. Without a ROS install, use `mm run`.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {
    "controller": ("decentralized", "decentralized | computed_torque"),
    "trajectory": ("paper", "trajectory name (paper, line, circle, lemniscate) or YAML/CSV file"),
    "hardware": ("paper", "hardware preset of the bridge: paper | ideal"),
    "plant": ("pybullet", "pybullet | model (the exact constrained model)"),
    "seed": ("0", "seed of the radio link's random generator"),
    "duration_s": ("0", "run length [s]; 0 = the trajectory's duration"),
    "record": ("true", "start the MCAP recorder"),
    "bag": ("mm_bag", "output directory of the recorder (a rosbag2 directory)"),
    "without": ("", "one of our nodes to leave out for yours (platform_controller, arm_controller, "
                    "computed_torque_controller, trajectory_generator); empty: none (docs/extending.md)"),
    "foxglove": ("0", "serve the run live to Foxglove on ws://127.0.0.1:PORT; 0 = no live view"),
}


def _nodes(context: LaunchContext) -> list[Node]:
    arg = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    gains = os.path.join(get_package_share_directory("mm_control"), "config", "gains.yaml")
    common = {"use_sim_time": True}
    nodes = [
        Node(package="mm_control", executable="trajectory_generator", name="trajectory_generator",
             parameters=[common, {"trajectory": arg["trajectory"]}], output="screen"),
    ]
    if arg["controller"] == "computed_torque":
        nodes.append(Node(package="mm_control", executable="computed_torque_controller",
                          name="computed_torque_controller", parameters=[gains, common], output="screen"))
    else:
        for name in ("platform_controller", "arm_controller"):
            nodes.append(Node(package="mm_control", executable=name, name=name, parameters=[gains, common],
                              output="screen"))
    if arg["record"].lower() == "true":
        nodes.append(Node(package="mm_bringup", executable="recorder", name="recorder",
                          parameters=[common, {"output": arg["bag"]}], output="screen"))
    if int(arg["foxglove"]) > 0:
        nodes.append(Node(package="mm_bringup", executable="foxglove_view", name="foxglove_view",
                          parameters=[common, {"port": int(arg["foxglove"])}], output="screen"))
    bridge = {"plant": arg["plant"], "hardware": arg["hardware"], "seed": int(arg["seed"])}
    if float(arg["duration_s"]) > 0:
        bridge["duration_s"] = float(arg["duration_s"])
    nodes.append(Node(package="mm_sim", executable="bridge", name="bridge", parameters=[common, bridge],
                      output="screen"))
    return [n for n in nodes if n.node_executable != arg["without"]]  # each executable is named after its node


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()]
        + [OpaqueFunction(function=_nodes)]
    )
