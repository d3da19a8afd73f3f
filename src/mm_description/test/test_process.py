"""mm_description.runtime.process without DDS: the signal futures and the spin loop's exits."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading

import pytest
import rclpy
import rclpy.signals
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.task import Future

from mm_description.runtime.process import STOP_SIGNALS, StopSignals, spin_until, try_shutdown


def test_the_first_signal_completes_stop_the_second_abort_and_later_ones_change_nothing() -> None:
    before = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    with StopSignals() as signals:
        assert not signals.stop.done() and not signals.abort.done()
        os.kill(os.getpid(), signal.SIGTERM)
        assert signals.stop.result() == "SIGTERM" and not signals.abort.done()
        os.kill(os.getpid(), signal.SIGINT)
        assert signals.abort.result() == "SIGINT"
        os.kill(os.getpid(), signal.SIGINT)  # a third: no exception, nothing changes
        assert (signals.stop.result(), signals.abort.result()) == ("SIGTERM", "SIGINT")
    assert {s: signal.getsignal(s) for s in STOP_SIGNALS} == before


@pytest.fixture
def context() -> rclpy.context.Context:
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_spin_until_returns_when_a_future_completes_and_removes_its_poll_timer(context: rclpy.context.Context) -> None:
    executor = EventsExecutor(context=context)
    node = rclpy.create_node("process_test", context=context)
    executor.add_node(node)
    done = Future()
    node.create_timer(0.05, lambda: done.set_result(True) if not done.done() else None)
    timers = len(list(node.timers))
    never = Future()
    spin_until(executor, node, [never, done])
    assert done.done() and not never.done()
    assert len(list(node.timers)) == timers  # the signal poll is gone
    executor.shutdown()
    node.destroy_node()


def test_a_signal_ends_spin_until_while_the_executor_waits_with_nothing_to_do(context: rclpy.context.Context) -> None:
    executor = EventsExecutor(context=context)
    node = rclpy.create_node("process_idle_test", context=context)
    executor.add_node(node)
    bound = Future()  # completed from a thread after 30 s: a failure bound, never a timing assertion
    sender = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    watchdog = threading.Timer(30.0, bound.set_result, (True,))
    with StopSignals() as signals:
        # no callback of the node's own: only the signal poll runs Python while the executor waits in C++
        sender.start()
        watchdog.start()
        try:
            spin_until(executor, node, [signals.stop, bound])
            acted_on_in_time = not bound.done()
        finally:
            sender.cancel()
            watchdog.cancel()
        assert acted_on_in_time, "the executor went on waiting 30 s after the signal"
        assert signals.stop.result() == "SIGINT"
    executor.shutdown()
    node.destroy_node()


#: A process whose node creates a publisher rclpy refuses by name: a relative name whose expansion is too long.
_BAD_NAME_PROCESS = """
import sys
from rclpy.node import Node
from std_msgs.msg import String
from mm_description.runtime.process import host, run_node

def make():
    node = Node("bad_name_node")
    node.create_publisher(String, "a" * 300, 1)
    return node

sys.exit(run_node(make, ["prog"]) if sys.argv[1] == "run_node" else host([make], ["prog"], prog="prog"))
"""


@pytest.mark.parametrize("main", ["run_node", "host"])
def test_a_topic_name_rclpy_refuses_exits_2_in_one_line(main: str, ros_domain: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.run([sys.executable, "-c", _BAD_NAME_PROCESS, main], env=env, capture_output=True, text=True,
                          timeout=60)
    output = proc.stderr + proc.stdout
    assert proc.returncode == 2, output
    assert "Traceback" not in output, output
    lines = [line for line in output.splitlines() if "invalid parameter" in line]
    assert len(lines) == 1 and "Invalid topic name: topic length" in lines[0], output


#: A process hosting a node and a recorder whose finalize fails (a full disk); it prints what close() did, in order.
_FAILING_FINALIZE_PROCESS = """
import contextlib, json, signal, sys
import rclpy
from rclpy.node import Node
from rclpy.task import Future
from mm_description.runtime import process

events = []

class SpyExecutor:
    def __init__(self, executor_class=process.EventsExecutor):
        self._executor = executor_class()

    def shutdown(self, *args, **kwargs):
        events.append("executor.shutdown")
        return self._executor.shutdown(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._executor, name)

@contextlib.contextmanager
def spy_teardown():
    events.append("bounded{")
    yield
    events.append("}")

process.EventsExecutor = SpyExecutor
process.bounded_teardown = spy_teardown

class Other(Node):
    def __init__(self):
        super().__init__("other")

    def destroy_node(self):
        events.append("destroy other")
        super().destroy_node()

class FailingRecorder(Node):
    def __init__(self):
        super().__init__("failing_recorder")
        self.finished = Future()
        self.finished.set_result(True)  # the recorder ended the run by itself

    def recorded(self):
        return {}

    def drain(self, end):
        pass

    def finalize(self):
        events.append("finalize")
        raise OSError(28, "No space left on device")

    def destroy_node(self):
        events.append("destroy failing_recorder")
        super().destroy_node()

before = {s: signal.getsignal(s) for s in process.STOP_SIGNALS}
code = process.host([Other, FailingRecorder], ["prog"], prog="prog")
restored = {s: signal.getsignal(s) for s in process.STOP_SIGNALS} == before
print(json.dumps({"events": events, "restored": restored, "rclpy_ok": rclpy.ok()}))
sys.exit(code)
"""


def test_a_failed_finalize_still_tears_everything_down_and_exits_1_in_one_line(ros_domain: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.run([sys.executable, "-c", _FAILING_FINALIZE_PROCESS], env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == ("prog: the recording could not be finalized: "
                                                    "[Errno 28] No space left on device"), proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["events"] == ["bounded{", "executor.shutdown", "}", "finalize",
                                "bounded{", "destroy failing_recorder", "destroy other", "}"]
    assert report["restored"] and not report["rclpy_ok"]


#: A process hosting a node that works on a 1 ms timer and a recorder that counts that work; on SIGINT it prints
#: how many ticks the worker made before and during the recorder's quiesce.
_QUIESCE_PROCESS = """
import json, sys
from rclpy.node import Node
from rclpy.task import Future
from mm_description.runtime import process

class Worker(Node):
    ticks = 0

    def __init__(self):
        super().__init__("worker")
        self.create_timer(0.001, self.tick)

    def tick(self):
        if Worker.ticks == 0:
            print("ticking", flush=True)
        Worker.ticks += 1

class Recorder(Node):
    def __init__(self):
        super().__init__("counting_recorder")
        self.finished = Future()

    def recorded(self):
        return {"/work": Worker.ticks}

    def drain(self, end):
        pass

    def finalize(self):
        pass

seen = {}
quiesce = process.Host._quiesce

def spy(self, recorder):
    seen["before"] = Worker.ticks
    quiesce(self, recorder)
    seen["after"] = Worker.ticks

process.Host._quiesce = spy
code = process.host([Worker, Recorder], ["prog"], prog="prog")
print(json.dumps(seen), flush=True)
sys.exit(code)
"""


def test_after_the_stop_signal_only_the_recorder_is_dispatched(ros_domain: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.Popen([sys.executable, "-c", _QUIESCE_PROCESS], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ticking"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    seen = json.loads(out.strip().splitlines()[-1])
    assert seen["after"] == seen["before"] > 0, seen  # the worker's timer did not run while the recorder drained


def test_try_shutdown_accepts_a_context_another_thread_shut_down_meanwhile(monkeypatch: pytest.MonkeyPatch) -> None:
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    real = rclpy.try_shutdown

    def raced(context: rclpy.context.Context | None = None) -> None:
        real(context=context)  # what rclpy's signal-handler thread did between the check and the call
        raise RuntimeError("failed to shutdown: rcl_shutdown already called on the given context")

    monkeypatch.setattr(rclpy, "try_shutdown", raced)
    try_shutdown(context)
    assert not rclpy.ok(context=context)


def test_try_shutdown_raises_an_error_that_left_the_context_running(monkeypatch: pytest.MonkeyPatch) -> None:
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)

    def fails(context: rclpy.context.Context | None = None) -> None:
        raise RuntimeError("rmw_shutdown failed")

    monkeypatch.setattr(rclpy, "try_shutdown", fails)
    try:
        with pytest.raises(RuntimeError, match="rmw_shutdown failed"):
            try_shutdown(context)
    finally:
        monkeypatch.undo()
        rclpy.try_shutdown(context=context)
