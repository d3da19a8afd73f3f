"""Fault matrix 4: bad configuration. `mm run` exits with status 2 before starting any node
(the run directory is never created), and the message names the file, the field, the value and the
allowed range. Files: a gains file (``--gains``), a hardware file (``--hardware FILE``), a trajectory
file (``--trajectory FILE``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from mm_bringup.orchestration.run import main_run
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_control.gains import default_gains_path

TRAJECTORIES = Path(__file__).resolve().parents[1] / "src" / "mm_control" / "mm_control" / "trajectories"


def _gains(tmp: Path, edit) -> Path:  # noqa: ANN001 - edit: Callable[[dict], None]
    doc = yaml.safe_load(default_gains_path().read_text(encoding="utf-8"))
    edit(doc)
    path = tmp / "gains.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _pc(doc: dict) -> dict:
    return doc["platform_controller"]["ros__parameters"]


def _trajectory(tmp: Path, edit) -> Path:  # noqa: ANN001
    doc = yaml.safe_load((TRAJECTORIES / "circle.yaml").read_text(encoding="utf-8"))
    edit(doc)
    path = tmp / "trajectory.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _missing_kx(doc: dict) -> None:
    del _pc(doc)["kx"]


def _mistyped_kx(doc: dict) -> None:
    _pc(doc)["kxx"] = _pc(doc).pop("kx")


def _negative_k1(doc: dict) -> None:
    _pc(doc)["k1"] = -6.5


def _indefinite_K_dv(doc: dict) -> None:
    _pc(doc)["K_dv"] = [[1.0, 2.0], [2.0, 1.0]]  # symmetric, eigenvalues 3 and -1


def _not_c2(doc: dict) -> None:
    # a cubic smoothstep is C1 only: the arm reference needs the EE target's second derivative
    doc["end_effector"]["z"].append({"step": {"t0": 5.0, "t1": 10.0, "delta": 0.05, "order": 3}})


def _out_of_reach(doc: dict) -> None:
    doc["end_effector"]["radius"] = [{"poly": [0.6]}]  # the arm reaches 0.08-0.32 m from joint 2


GAINS_CASES = {
    "missing key": (_missing_kx, ["platform_controller.kx", "None", "missing"]),
    "mistyped key": (_mistyped_kx, ["platform_controller.kxx", "1.5", "did you mean 'kx'"]),
    "negative gain": (_negative_k1, ["k1", "-6.5", "> 0"]),
    "non-PD matrix": (_indefinite_K_dv, ["K_dv", "[[1.0, 2.0], [2.0, 1.0]]", "positive definite",
                                         "smallest eigenvalue is -1"]),
}
TRAJECTORY_CASES = {
    "not C2": (_not_c2, ["end_effector.z[2].step.order", "3", ">= 5", "C2"]),
    "out of reach": (_out_of_reach, ["end_effector", "reach", "[0.0800, 0.3200] m"]),
}


def _expect_exit_2(options: RunOptions, out: Path, needles: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main_run(options) == 2
    err = capsys.readouterr().err
    for needle in needles:
        assert needle in err, (needle, err)
    assert not out.exists()  # nothing was started: the run directory is written by execute()


@pytest.mark.parametrize("case", GAINS_CASES)
def test_a_bad_gains_file_exits_2_naming_file_field_value_and_range(
        case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    edit, needles = GAINS_CASES[case]
    path = _gains(tmp_path, edit)
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(gains=path, out=out, progress=False), out, [str(path), *needles], capsys)


@pytest.mark.parametrize("case", TRAJECTORY_CASES)
def test_a_bad_trajectory_file_exits_2_naming_file_field_value_and_range(
        case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    edit, needles = TRAJECTORY_CASES[case]
    path = _trajectory(tmp_path, edit)
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(trajectory=str(path), out=out, progress=False), out, [str(path), *needles], capsys)


@pytest.mark.parametrize(("section", "key", "value", "needles"), [
    ("link", "comand_loss", 0.2, ["link.comand_loss", "0.2", "command_loss"]),  # mistyped key
    ("link", "command_loss", 1.5, ["link.command_loss", "1.5"]),  # out of range
])
def test_a_bad_hardware_file_exits_2_naming_file_field_value_and_range(
        section: str, key: str, value: float, needles: list[str], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "hardware.yaml"
    path.write_text(yaml.safe_dump({"extends": "paper", section: {key: value}}), encoding="utf-8")
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(hardware=str(path), out=out, progress=False), out, [str(path), *needles], capsys)


def test_the_mm_command_exits_2_on_a_bad_gains_file_before_starting_any_node(tmp_path: Path) -> None:
    path = _gains(tmp_path, _negative_k1)
    out = tmp_path / "never"
    mm = Path(sys.executable).with_name("mm")
    proc = subprocess.run([str(mm), "run", "--gains", str(path), "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert proc.returncode == 2, proc.stderr
    assert str(path) in proc.stderr and "k1 = -6.5" in proc.stderr and "> 0" in proc.stderr
    assert not out.exists()


def test_a_valid_gains_file_reaches_the_controllers_parameters(tmp_path: Path) -> None:
    from mm_bringup.orchestration.run_config import prepare

    path = _gains(tmp_path, lambda doc: _pc(doc).update(kx=2.5))
    run = prepare(RunOptions(gains=path, out=tmp_path / "run", progress=False))
    assert run.node_parameters["platform_controller"]["kx"] == 2.5
    assert run.node_parameters["arm_controller"]["K_dr"] == [0.5, 0.1, 0.1]
    assert run.info["gains"] == str(path)


@pytest.mark.parametrize("duration", [60.0, 0.0, -1.0], ids=["past_the_trajectory", "zero", "negative"])
def test_a_duration_outside_the_trajectory_exits_2_naming_the_range(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], duration: float
) -> None:
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(duration_s=duration, out=out, progress=False), out,
                   ["--duration", f"{duration:g}", "(0, 40] s", "'paper'"], capsys)


def test_an_out_directory_holding_a_bag_exits_2_before_starting_any_node(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "earlier_run"
    (out / "bag").mkdir(parents=True)
    (out / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n", encoding="utf-8")
    assert main_run(RunOptions(out=out, progress=False)) == 2
    err = capsys.readouterr().err
    assert "--out" in err and str(out) in err and "without a recorded bag" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["bag"]  # nothing written, nothing started


@pytest.mark.parametrize(("override", "needles"), [
    ("arm_controller.odom_topic:=bad topic", ["arm_controller.odom_topic", "'bad topic'", "' ' at index 3",
                                              "a ROS 2 topic name"]),
    ("bridge.odom_topic:=/odom//dead_reckoning", ["bridge.odom_topic", "'//'"]),
    ("recorder.topics.odom:=/odom-x", ["recorder.topics.odom", "'-' at index 5", "an absolute ROS 2 topic name"]),
    ("recorder.topics.odom:=odom", ["recorder.topics.odom", "does not start with '/'"]),
    ("bridge.wait_for_topics:=[/odom, /arm/2nd]", ["wait_for_topics[1]", "'/arm/2nd'", "starts with a digit"]),
], ids=["space", "double_slash", "recorder_character", "recorder_relative", "bridge_wait_list"])
def test_a_bad_topic_name_exits_2_naming_the_parameter_and_the_rules(
        override: str, needles: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(overrides=(override,), out=out, progress=False), out, needles, capsys)


def test_K_set_on_one_controller_only_exits_2_naming_both_values(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(overrides=("arm_controller.K:=[10.0, 10.0, 10.0]",), out=out, progress=False), out,
                   ["--param: platform_controller.K = [17.5, 25.0, 15.2]", "[10.0, 10.0, 10.0]", "shared"], capsys)
    both = prepare(RunOptions(overrides=("arm_controller.K:=[10.0, 10.0, 10.0]",
                                         "platform_controller.K:=[10.0, 10.0, 10.0]"), out=out, progress=False))
    assert both.node_parameters["platform_controller"]["K"] == both.node_parameters["arm_controller"]["K"]


def test_a_gains_file_that_is_not_utf8_exits_2_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes(default_gains_path().read_bytes() + "# r\xe9glage\n".encode("latin-1"))
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(gains=path, out=out, progress=False), out, [str(path), "encoding", "UTF-8"], capsys)


#: A file of each kind `mm run` reads with one key given twice: option, text, the key, the line of its second one.
DUPLICATE_KEY_FILES = {
    "gains": ("gains", "platform_controller:\n  ros__parameters:\n    kx: 1.5\n    kx: 2.0\n", "kx", 4),
    "hardware": ("hardware", "extends: paper\nextends: ideal\n", "extends", 2),
    "trajectory": ("trajectory", "name: twice\nduration: 10.0\nduration: 20.0\n", "duration", 3),
}


@pytest.mark.parametrize("kind", DUPLICATE_KEY_FILES)
def test_a_key_given_twice_in_a_file_exits_2_naming_the_file_the_line_and_the_key(
        kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    option, text, key, line = DUPLICATE_KEY_FILES[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(**{option: path if option == "gains" else str(path)}, out=out, progress=False), out,
                   [f"{path}, line {line}", f"key = {key!r}", "each key once per mapping"], capsys)


def test_a_key_given_twice_in_a_study_file_is_refused_naming_the_file_the_line_and_the_key(tmp_path: Path) -> None:
    from mm_bringup.study.spec import load_study
    from mm_description.errors import ConfigError

    path = tmp_path / "study.yaml"
    path.write_text("name: tiny\nsamples: 3\nsamples: 4\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"{path}, line 3: key = 'samples' .*\(also given at line 2\)"):
        load_study(path)


def test_an_out_path_naming_a_file_exits_2_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "a_file"
    path.write_text("not a run directory\n", encoding="utf-8")
    mm = Path(sys.executable).with_name("mm")
    for out in (path, path / "run"):
        proc = subprocess.run([str(mm), "run", "--out", str(out), "--no-progress"],
                              capture_output=True, text=True, timeout=120, env=dict(os.environ))
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.strip().splitlines() == [
            f"mm run: configuration error: --out = {str(out)!r} is invalid; allowed: a directory to write the run in "
            f"({path} is a file)"], proc.stderr
    assert path.read_text(encoding="utf-8") == "not a run directory\n"


def test_numbers_in_exponent_form_are_numbers_in_robot_model_and_param_values(tmp_path: Path) -> None:
    run = prepare(RunOptions(robot=("payload_mass=1e-1",), model=("d=5E-2", "mass_scale=1e0"),
                             overrides=("platform_controller.kx:=2e0", "arm_controller.K_dr:=[5e-1, 1e-1, 1e-1]"),
                             out=tmp_path / "run", progress=False))
    assert run.info["robot"]["payload_mass"] == 0.1 and run.info["model"]["d"] == 0.05
    assert run.node_parameters["platform_controller"]["kx"] == 2.0
    assert run.node_parameters["arm_controller"]["K_dr"] == [0.5, 0.1, 0.1]


@pytest.mark.parametrize(("options", "needles"), [
    ({"robot": ("payload_mass=-1e3",)}, ["--robot.payload_mass = -1000.0", ">= 0"]),
    ({"robot": ("payload_mass=1e400",)}, ["--robot.payload_mass = inf", "a finite number"]),
    ({"model": ("d=.nan",)}, ["--model.d = nan", "a finite number"]),
    ({"overrides": ("platform_controller.kx:=1e9",)}, ["platform_controller.kx", "kx = 1000000000.0", "<= 10000"]),
    ({"overrides": ("platform_controller.kx:=" + "1" * 5000,)},
     ["--param platform_controller.kx", "(5000 characters)", "an integer of at most 4300 digits"]),
], ids=["negative", "overflow", "nan", "param_out_of_range", "param_past_digit_limit"])
def test_a_number_in_exponent_form_out_of_its_range_exits_2_naming_the_field_and_the_range(
        options: dict, needles: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "never"
    _expect_exit_2(RunOptions(**options, out=out, progress=False), out, needles, capsys)


def test_mm_replay_help_gives_mm_replay_as_its_program_name() -> None:
    mm = Path(sys.executable).with_name("mm")
    proc = subprocess.run([str(mm), "replay", "--help"], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: mm replay "), proc.stdout
    proc = subprocess.run([str(mm), "replay", "--rate", "0", "/nonexistent-bag"], capture_output=True, text=True,
                          timeout=120, env=dict(os.environ))
    assert proc.returncode == 2 and proc.stderr.startswith("mm replay: "), proc.stderr
