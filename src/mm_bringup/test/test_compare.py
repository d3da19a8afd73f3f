"""`mm compare` names each run by what it is: controller/hardware/plant, then the settings that differ."""

from __future__ import annotations

from mm_bringup.compare import run_labels


def _info(**kw: object) -> dict[str, object]:
    base: dict[str, object] = {"controller": "decentralized", "hardware": "paper", "plant": "pybullet",
                               "trajectory": "paper", "seed": 0, "control_rate_hz": 500.0,
                               "robot": {"m_v": 2.0, "d": 0.0}, "model": {"m_v": 2.0, "d": 0.0}, "folder": "run"}
    return base | kw


def test_identical_settings_are_not_repeated_and_differences_are_named() -> None:
    labels = run_labels([_info(), _info(controller="computed_torque", model={"m_v": 2.2, "d": 0.0}, folder="b")])
    assert labels == ["decentralized/paper/pybullet model.m_v=2", "computed_torque/paper/pybullet model.m_v=2.2"]


def test_the_folder_tells_apart_runs_that_are_the_same() -> None:
    assert run_labels([_info(folder="a"), _info(folder="b"), _info(seed=3, folder="c")]) == [
        "decentralized/paper/pybullet seed=0 (a)", "decentralized/paper/pybullet seed=0 (b)",
        "decentralized/paper/pybullet seed=3"]
