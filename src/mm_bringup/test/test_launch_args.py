"""The launch file's arguments: a bad value is refused naming the allowed ones; good ones give `mm run`'s graph."""

from __future__ import annotations

import pytest

from mm_bringup.orchestration.graph import node_names
from mm_bringup.orchestration.launch_args import DEFAULTS, plan
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_description.errors import ConfigError
from mm_sim.config import PRESET_NAMES


@pytest.mark.parametrize(("name", "value", "allowed"), [
    ("controller", "pid", "computed_torque | decentralized | decentralized_ff"),
    ("hardware", "papr", " | ".join(PRESET_NAMES) + " or a hardware YAML file"),
    ("plant", "mujoco", "pybullet | model"),
    ("trajectory", "spiral", "['circle', 'lemniscate', 'line', 'paper']"),
    ("record", "yes please", "true | false"),
    ("realtime", "fast", "true | false"),
    ("seed", "-1", "[0, 2147483647]"),
    ("seed", "1.5", "[0, 2147483647]"),
    ("duration_s", "soon", ">= 0"),
    ("duration_s", "-2", ">= 0"),
    ("duration_s", "nan", ">= 0"),
    ("duration_s", "41", "(0, 40] s, the length of trajectory 'paper'"),
    ("without", "bridge", "arm_controller"),
    ("foxglove", "70000", "[1, 65535]"),
    ("foxglove", "on", "[1, 65535]"),
    ("realtime_budget", "maybe", "on | off"),
])
def test_a_bad_argument_is_refused_with_its_allowed_values(name: str, value: str, allowed: str) -> None:
    with pytest.raises(ConfigError) as info:
        plan({name: value})
    assert info.value.field == name
    assert info.value.value == value
    assert allowed in info.value.allowed


def test_the_default_arguments_start_the_graph_of_mm_run_with_its_parameters() -> None:
    run = plan(dict(DEFAULTS))
    assert [n.name for n in run.nodes] == list(node_names("decentralized"))
    reference = prepare(RunOptions()).node_parameters
    for node in run.nodes:
        own = dict(node.parameters)
        if node.name == "recorder":
            # bag:='' is the name the recorder would choose, chosen by the plan so that the end of run reads it
            assert own.pop("output") == run.bag and run.bag.startswith("rosbag2_") and own.pop("exit_at_run_end")
            own.pop("diagnostics_period")
        if node.name == "bridge":
            assert own.pop("wait_for_recorder") is True
        assert own.pop("use_sim_time") is True
        assert own == {k: v for k, v in reference[node.name].items() if k != "wait_for_recorder"}, node.name
    bridge = run.nodes[-1].parameters
    assert bridge["duration_s"] == run.duration_s == 40.0  # the trajectory's: the bridge must not run forever
    assert bridge["wait_for_graph"] is True


def test_realtime_runs_the_bridge_on_the_wall_clock_as_mm_run_realtime_does() -> None:
    bridge = next(n for n in plan({"realtime": "true"}).nodes if n.name == "bridge").parameters
    assert bridge["mode"] == "realtime"
    assert bridge == {**prepare(RunOptions(realtime=True)).node_parameters["bridge"], "use_sim_time": True,
                      "wait_for_recorder": True}
    assert next(n for n in plan({}).nodes if n.name == "bridge").parameters["mode"] == "lockstep"


def test_without_recording_no_recorder_starts_and_the_bridge_does_not_wait_for_one() -> None:
    run = plan({"record": "False", "controller": "computed_torque", "duration_s": "2.5", "seed": "7",
                "plant": "model", "hardware": "ideal", "trajectory": "line"})
    assert [n.name for n in run.nodes] == ["trajectory_generator", "computed_torque_controller", "bridge"]
    bridge = run.nodes[-1].parameters
    assert (bridge["wait_for_recorder"], bridge["duration_s"], bridge["seed"], bridge["plant"], bridge["hardware"]) \
        == (False, 2.5, 7, "model", "ideal")
    assert run.nodes[0].parameters["trajectory"] == "line"


def test_arguments_of_the_launch_file_itself_are_left_to_it() -> None:
    assert [n.name for n in plan({"log_level": "anything"}).nodes] == list(node_names("decentralized"))


def test_a_node_left_out_is_neither_started_nor_waited_for_and_the_live_view_starts_first() -> None:
    run = plan({"without": "arm_controller", "foxglove": "8765"})
    names = [n.name for n in run.nodes]
    assert names == ["foxglove_view", *(n for n in node_names("decentralized") if n != "arm_controller")]
    assert run.nodes[0].parameters["port"] == 8765
    assert run.nodes[-1].parameters["wait_for_nodes"] == ["trajectory_generator", "platform_controller"]
