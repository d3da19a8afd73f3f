"""The bridge alone (no controllers): it starts without waiting for the graph, runs on lockstep
timeouts, warns about a too-slow control rate, and refuses invalid parameters."""

from __future__ import annotations

import os
import subprocess
import sys

from mm_bringup.orchestration.processes import lease_domain


def _bridge(*params: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    args = [sys.executable, "-m", "mm_sim.nodes.bridge", "--ros-args"]
    for p in params:
        args += ["-p", p]
    with lease_domain() as lease:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id))
        return subprocess.run(args, env=env, capture_output=True, text=True, timeout=timeout)


def test_bridge_alone_runs_on_timeouts_and_warns_about_a_slow_control_rate() -> None:
    out = _bridge("wait_for_graph:=false", "duration_s:=0.05", "control_rate_hz:=100.0", "lockstep_timeout_s:=0.005",
                  "plant:=model", "hardware_file:=" + _no_armature_preset())
    assert out.returncode == 0, out.stdout + out.stderr
    text = out.stdout + out.stderr
    assert "too slow for the arm law" in text
    assert "lockstep timeout" in text


def _no_armature_preset() -> str:
    import tempfile
    from pathlib import Path

    import yaml

    from mm_sim.config import preset_path

    data = yaml.safe_load(preset_path("ideal").read_text())
    data["actuators"]["armature"] = False
    path = Path(tempfile.mkdtemp()) / "bare.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_invalid_parameter_fails_at_start_naming_it() -> None:
    out = _bridge("wait_for_graph:=false", "physics_rate_hz:=1234.0")
    assert out.returncode == 2
    assert "physics_rate_hz" in out.stderr and "whole multiple" in out.stderr
    out = _bridge("wait_for_graph:=false", "mode:=turbo")
    assert out.returncode == 2 and "mode" in out.stderr
