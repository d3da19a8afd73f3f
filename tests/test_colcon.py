"""`colcon test` on a copy of a package: it runs the package's pytest suite and a failing test fails it.

colcon picks pytest only for a package that declares it as a test dependency (setup.py's ``test`` extra);
otherwise it falls back to unittest, finds no test and stays green. mm_description (the smallest suite) is
built and tested in a workspace of its own under tmp_path; the other packages declare pytest the same way
(:func:`test_every_package_declares_pytest_for_colcon`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from colcon_core.task.python.test import has_test_dependency
from colcon_python_setup_py.package_identification.python_setup_py import get_setup_information

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mm_description", "mm_control", "mm_sim", "mm_bringup")
#: A subset of mm_description's suite, to keep the run short.
SELECT = "test_params"
#: Failure bound of one colcon command [s], never a timing assertion.
TIMEOUT_S = 600


def _colcon(ws: Path, *args: str) -> subprocess.CompletedProcess[str]:
    colcon = shutil.which("colcon", path=os.path.dirname(sys.executable)) or shutil.which("colcon")
    if colcon is None:
        pytest.fail("colcon is not installed (./mm.sh installs colcon-core, colcon-ros and colcon-test-result)")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST")}
    return subprocess.run([colcon, "--log-base", str(ws / "log"), *args], cwd=ws, env=env, capture_output=True,
                          text=True, timeout=TIMEOUT_S)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_package_declares_pytest_for_colcon(package: str) -> None:
    """colcon's own check (the one its pytest step matches on) on each package's setup.py and package.xml."""
    setup_py_data = get_setup_information(ROOT / "src" / package / "setup.py")
    assert has_test_dependency(setup_py_data, "pytest"), f"{package}/setup.py: no pytest among the test extras"
    assert "<test_depend>python3-pytest</test_depend>" in (ROOT / "src" / package / "package.xml").read_text()


def test_colcon_test_runs_pytest_and_fails_on_a_failing_test(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    pkg = ws / "src" / "mm_description"
    shutil.copytree(ROOT / "src" / "mm_description", pkg,
                    ignore=shutil.ignore_patterns("*.egg-info", "__pycache__", ".pytest_cache"))
    built = _colcon(ws, "build")
    assert built.returncode == 0, built.stdout + built.stderr

    passed = _colcon(ws, "test", "--return-code-on-test-failure", "--pytest-args", "-k", SELECT)
    assert passed.returncode == 0, passed.stdout + passed.stderr
    result = _colcon(ws, "test-result", "--all")
    assert result.returncode == 0, result.stdout
    summary = next(line for line in result.stdout.splitlines() if line.startswith("Summary:"))
    assert int(summary.split()[1]) > 0 and " 0 failures" in summary, result.stdout

    (pkg / "test" / "test_colcon_sees_failures.py").write_text(
        "def test_params_broken_on_purpose():\n    assert 1 == 2\n")
    failed = _colcon(ws, "test", "--return-code-on-test-failure", "--pytest-args", "-k", SELECT)
    assert failed.returncode != 0, failed.stdout + failed.stderr
    result = _colcon(ws, "test-result", "--verbose")
    assert result.returncode != 0
    assert "1 failure" in result.stdout and "test_params_broken_on_purpose" in result.stdout, result.stdout
