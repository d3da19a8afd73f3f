"""The `mm run` supervisor times the run's loop from the bridge's reports: its first tick is the earlier of the
first report's arrival and the final report's arrival less that report's ``loop.wall_s`` (first to last tick),
so a supervisor that matched the bridge's /diagnostics writer after the first reports were sent (a fast run)
still times the whole loop. A signal that rclpy reports as another exception still stops the run as an
interruption. Each case runs in a process of its own (rclpy's default context)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

_CASE = """
import json, time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mm_bringup.nodes.supervisor import Supervisor
from mm_description import topics as T

def report(**values):
    status = DiagnosticStatus(name=T.BRIDGE_STATUS, values=[KeyValue(key=k, value=v) for k, v in values.items()])
    return DiagnosticArray(status=[status])

final = {T.TICKS: "1500", T.FINISHED: "1", T.LOOP_WALL_S: "2.5"}
late = Supervisor(name="late_supervisor")  # receives the final report only
late._on_diagnostics(report(**final))
early = Supervisor(name="early_supervisor")  # a report, then 0.3 s later a final one that says 0.1 s
early._on_diagnostics(report(**{T.TICKS: "0"}))
seen = early.first_tick_at
time.sleep(0.3)
early._on_diagnostics(report(**{**final, T.LOOP_WALL_S: "0.1"}))
print(json.dumps({"late_loop_s": late.finished_at - late.first_tick_at,
                  "early_kept": early.first_tick_at == seen, "early_loop_s": early.finished_at - early.first_tick_at}))
late.close()
early.close()
"""


def test_the_loop_is_timed_from_the_bridges_own_wall_time_when_its_first_reports_were_missed(ros_domain: int) -> None:
    proc = subprocess.run([sys.executable, "-c", _CASE], env=dict(os.environ, ROS_DOMAIN_ID=str(ros_domain)),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert abs(out["late_loop_s"] - 2.5) < 1e-6, out  # from the report's loop.wall_s
    assert out["early_kept"] and 0.3 <= out["early_loop_s"] < 2.5, out  # the earlier arrival stands


_SPIN = """
import json, os, signal
from mm_bringup.nodes.supervisor import Supervisor
from mm_bringup.orchestration import interrupt

def spin_once_hit_by(signum):
    def spin_once(timeout_sec=None):  # the signal lands inside a pybind11 call, which reports another exception
        try:
            os.kill(os.getpid(), signum)
        except KeyboardInterrupt:
            pass
        raise RuntimeError("Unable to convert call argument '0' to Python object")
    return spin_once

def outcome(supervisor):
    try:
        supervisor.spin_until(lambda: False, timeout_s=5.0)
    except BaseException as exc:  # noqa: BLE001 - the outcome is the exception's type
        return type(exc).__name__, type(exc.__cause__).__name__
    return None, None

signal.signal(signal.SIGINT, signal.SIG_IGN)  # a process started in the background: Ctrl-C stays ignored
interrupt.install()
faults = {"ignored_kept": signal.getsignal(signal.SIGINT) is signal.SIG_IGN}
signal.signal(signal.SIGINT, signal.default_int_handler)  # an interactive one, as Python starts it
interrupt.install()
supervisor = Supervisor(name="spin_supervisor")
supervisor.executor.spin_once = lambda timeout_sec=None: (_ for _ in ()).throw(RuntimeError("a fault"))
faults["fault"] = outcome(supervisor)
for sig in (signal.SIGTERM, signal.SIGINT):
    interrupt.forget()
    supervisor.executor.spin_once = spin_once_hit_by(sig)
    faults[sig.name] = outcome(supervisor) + (interrupt.stop_asked().name,)
supervisor.close()
print(json.dumps(faults))
"""


def test_a_signal_that_rclpy_reports_as_another_exception_still_stops_the_run_as_an_interruption(
        ros_domain: int) -> None:
    proc = subprocess.run([sys.executable, "-c", _SPIN], env=dict(os.environ, ROS_DOMAIN_ID=str(ros_domain)),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["ignored_kept"], out
    assert out["fault"] == ["RuntimeError", "NoneType"], out  # without a stop asked, a fault stays a fault
    assert out["SIGTERM"] == ["KeyboardInterrupt", "RuntimeError", "SIGTERM"], out
    assert out["SIGINT"] == ["KeyboardInterrupt", "RuntimeError", "SIGINT"], out
