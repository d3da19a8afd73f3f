"""The teardown bound: it ends a process stuck in a C call that holds the GIL, with status 0 and the stacks
on stderr, and leaves a process alone once the block is left."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from mm_description.runtime.watchdog import ExitTimer

#: Wall seconds a child process gets: a failure bound, never a timing assertion.
CHILD_TIMEOUT_S = 60.0


def _run(body: str) -> subprocess.CompletedProcess[str]:
    code = ("import ctypes, sys, time\nfrom mm_description.runtime.watchdog import bounded_teardown\n"
            + textwrap.dedent(body))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=CHILD_TIMEOUT_S,
                          check=False)


def test_a_teardown_stuck_in_a_c_call_holding_the_gil_ends_with_status_0_and_its_stack() -> None:
    done = _run("""
        print("work done", flush=True)
        with bounded_teardown(0.3):
            ctypes.PyDLL(None).sleep(3600)  # a C call that keeps the GIL, as a hung rmw teardown does
        print("after the block", flush=True)
        sys.exit(3)
        """)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "work done\n"
    assert "Timeout" in done.stderr and "<string>" in done.stderr  # faulthandler's dump of the stuck frame


def test_a_teardown_that_finishes_in_time_disarms_the_bound() -> None:
    done = _run("""
        with bounded_teardown(0.2):
            pass
        time.sleep(1.0)
        print("still running", flush=True)
        sys.exit(3)
        """)
    assert (done.returncode, done.stdout, done.stderr) == (3, "still running\n", "")


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"delay_s": 0.0}, "ExitTimer delay_s = 0.0 is invalid; allowed: > 0 s"),
    ({"delay_s": float("nan")}, "ExitTimer delay_s = nan is invalid; allowed: > 0 s"),
    ({"delay_s": 1.0, "status": 256}, "ExitTimer status = 256 is invalid; allowed: 0..255"),
])
def test_exit_timer_rejects_a_bad_delay_or_status_naming_it(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ExitTimer(**kwargs)
