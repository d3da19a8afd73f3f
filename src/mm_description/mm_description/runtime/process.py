"""How every node process of the workspace runs and stops: the bridge, the trajectory generator, the
controllers (:func:`run_node`), and the container and the recorder, which host their nodes (:func:`host`).

    rclpy.init (no rclpy signal handlers) -> EventsExecutor -> SIGINT/SIGTERM handlers (Python)
    -> construct the node -> spin until it is done or a signal arrives -> destroy_node -> try_shutdown

The last two steps, the middleware's teardown, run under :func:`mm_description.runtime.watchdog.bounded_teardown`:
if they hang, the process still ends, with status 0 and its stacks on stderr.

A signal never interrupts a callback: it completes a future, the executor returns between two
callbacks, and the node is destroyed normally, so its last messages and files are complete. Exit
status: 0 when done or stopped by a signal, 2 when a parameter is invalid (the message names it).

A node outlives nothing: the process that started it (`mm run`, a launch, a shell) dying, even by
SIGKILL, stops it the same way, at the next signal poll: the node is re-parented (to init or a
subreaper), which :func:`~mm_description.runtime.parent.parent_exited` sees (one ``getppid`` per poll). `mm run`
also has the kernel send SIGTERM (:func:`~mm_description.runtime.parent.parent_death_signal`).

Built around three facts of rclpy 7.1.6's C++ EventsExecutor (the first and last measured here, the
leak held by tests/test_rclpy_events_executor.py; the second read in rclpy's events_executor.cpp):

- its untimed ``spin()`` and ``spin_until_future_complete()`` never dispatch these nodes' callbacks,
  and every timed call leaks (about 30 B of native memory and one Python object), so it is called in
  long slices of :data:`SPIN_S`;
- it handles SIGINT and SIGTERM itself, with a signal set armed once when it is constructed: the first
  signal shuts the context down under the running executor and every later one is ignored, and rclpy's
  own handler (``rclpy.init``'s default) also shuts the context down from another thread. A process
  that must finish its work on a signal (the recorder's bag) or stop for sure on a second one cannot
  use either, so :class:`StopSignals` installs Python handlers, after the executor exists (Python's
  ``signal.signal`` then replaces the executor's);
- a Python signal handler runs only when the interpreter runs, not while the executor waits in C++:
  :func:`spin_until` puts a wall timer of :data:`SIGNAL_POLL_S` on a hosted node so that it does.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from types import FrameType
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from mm_description.errors import MmError
from mm_description.runtime.hosted import RunClock, RunRecorder
from mm_description.runtime.parent import PARENT_AT_START, parent_exited
from mm_description.runtime.watchdog import bounded_teardown

#: Wall seconds of one executor call (it returns earlier when what it waits for completes).
SPIN_S = 3600.0
#: Wall period [s] of the signal poll: at most how long a signal waits before it is acted on.
SIGNAL_POLL_S = 0.1
#: The signals that stop a node process.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

class StopSignals:
    """SIGINT and SIGTERM as two futures: `stop` completes on the first, `abort` on the second (each with
    the signal's name). `install` the handlers after the EventsExecutor is constructed (see the module
    docstring); `restore` puts the previous ones back. Also a context manager doing both."""

    def __init__(self) -> None:
        self.stop: Future = Future()
        self.abort: Future = Future()
        self._previous: dict[int, Any] = {}

    def __call__(self, signum: int, _frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        for future in (self.stop, self.abort):
            if not future.done():
                future.set_result(name)
                return

    def install(self) -> StopSignals:
        self._previous = {s: signal.signal(s, self) for s in STOP_SIGNALS}
        return self

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def __enter__(self) -> StopSignals:
        return self.install()

    def __exit__(self, *exc: object) -> None:
        self.restore()


def spin_until(executor: EventsExecutor, poll_node: Node | None, futures: Iterable[Future]) -> None:
    """Dispatch `executor`'s callbacks until one of `futures` completes, this process's parent exits
    (:func:`parent_exited`, logged) or `poll_node`'s context is shut down.

    A STEADY wall timer of SIGNAL_POLL_S on `poll_node` (any node the executor hosts) lets pending Python
    signal handlers run and checks the parent; without a node there is no timer and the executor is called
    in SIGNAL_POLL_S slices instead.
    """
    either = Future()

    def complete(_future: Future) -> None:
        if not either.done():
            either.set_result(None)

    def check_parent() -> None:
        if not either.done() and parent_exited():
            text = f"the process that started this one (pid {PARENT_AT_START}) exited: stopping"
            if poll_node is not None:
                poll_node.get_logger().warning(text)
            else:
                print(text, file=sys.stderr)
            either.set_result(None)

    for future in futures:
        future.add_done_callback(complete)
    poll = None if poll_node is None else poll_node.create_timer(
        SIGNAL_POLL_S, check_parent, clock=Clock(clock_type=ClockType.STEADY_TIME))
    try:
        while not either.done() and (poll_node is None or poll_node.context.ok()):
            executor.spin_until_future_complete(either, timeout_sec=SIGNAL_POLL_S if poll is None else SPIN_S)
            if poll is None:
                check_parent()
    finally:
        if poll is not None and poll_node is not None:
            poll_node.destroy_timer(poll)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None, *,
             until: Callable[[Node], Future] | None = None) -> int:
    """The ``main()`` of one node process; returns its exit status.

    Constructs the node with `factory` (its parameters come from `args`' ``--ros-args``) and spins it
    until ``until(node)`` completes (never, without `until`) or SIGINT/SIGTERM arrives; then destroys
    it (a second signal meanwhile has its default effect: a supervisor's SIGTERM after its SIGINT always
    ends the process). An invalid parameter (an MmError such as ConfigError, or rclpy's range, type or
    name check) is logged with its name, value and allowed range, and the status is 2.
    """
    argv = list(sys.argv if args is None else args)
    name = os.path.basename(argv[0]) if argv else "mm"  # the logger of a failure: the node's, once it exists
    node: Node | None = None
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        executor = EventsExecutor()
        try:
            with StopSignals() as signals:
                node = factory()
                name = node.get_name()
                executor.add_node(node)
                spin_until(executor, node, [signals.stop] if until is None else [signals.stop, until(node)])
            # From here a second signal has its default effect: SIGTERM ends the process, SIGINT interrupts.
        finally:
            with bounded_teardown():
                executor.shutdown()
                if node is not None:
                    node.destroy_node()
                rclpy.try_shutdown()
    except (MmError, ParameterException, NameValidationException) as exc:
        rclpy.logging.get_logger(name).fatal(f"invalid parameter: {one_line(exc)}")
        return 2
    except KeyboardInterrupt:  # a SIGINT before the handlers were installed, or a second one: still a stop
        return 0
    finally:
        rclpy.try_shutdown()
    return 0



def try_shutdown(context: Context | None = None) -> None:
    """``rclpy.try_shutdown`` for a process that keeps rclpy's own signal handlers (a user's node, ``replay``):
    their thread may shut the context down between try_shutdown's check and its own call, and rcl then raises
    (ros2/rclpy#1352). A context found shut down after that error is what was asked; any other error is raised."""
    try:
        rclpy.try_shutdown(context=context)
    except RuntimeError:
        if rclpy.ok(context=context):
            raise

#: Wall seconds without a new message after which a hosted recorder is deemed to have taken everything.
QUIET_S = 0.05
#: Wall seconds a hosted recorder gets at the end (or after a signal) to take what DDS has delivered.
QUIESCE_TIMEOUT_S = 2.0


class Host:
    """Several nodes of the graph in one process, in start order, on one EventsExecutor
    (:mod:`mm_bringup.nodes.container`; the recorder's own process hosts it alone).

    The run ends with the hosted :class:`~mm_description.runtime.hosted.RunClock` (the bridge); without one, with
    the hosted :class:`~mm_description.runtime.hosted.RunRecorder`'s `finished` (a recorder that ends the run by
    itself), else on SIGINT/SIGTERM. A hosted recorder then drains the clock's run and takes what DDS has
    delivered to it, the other nodes not dispatched any more (until nothing new comes for QUIET_S, at most
    QUIESCE_TIMEOUT_S; a second signal cuts this short). `signals.stop` completes on the first SIGINT/SIGTERM,
    `signals.abort` on a second one.
    """

    def __init__(self) -> None:
        self.nodes: list[Node] = []
        self.executor = EventsExecutor()
        self.signals = StopSignals().install()  # after the executor exists (module docstring)

    def add(self, factory: Callable[[], Node]) -> None:
        """Construct a node with `factory` (its parameters come from the process's --ros-args) and add it."""
        node = factory()
        self.nodes.append(node)
        self.executor.add_node(node)

    def spin_until(self, done: Future) -> bool:
        """Dispatch callbacks until `done` or `signals.stop` completes; True if `done`."""
        spin_until(self.executor, self.nodes[0] if self.nodes else None, [done, self.signals.stop])
        return done.done()

    def run(self) -> None:
        clock = next((n for n in self.nodes if isinstance(n, RunClock)), None)
        recorder = next((n for n in self.nodes if isinstance(n, RunRecorder)), None)
        done = clock.finished if clock is not None else (
            recorder.finished if recorder is not None else self.signals.stop)
        finished = self.spin_until(done)
        if recorder is None:
            return
        if finished and clock is not None:
            recorder.drain(clock.progress())
            self.spin_until(recorder.finished)
        for node in self.nodes:  # the run is over: no more ticks, only the recorder takes what DDS delivered
            if node is not recorder:
                self.executor.remove_node(node)
        self._quiesce(recorder)

    def _quiesce(self, recorder: RunRecorder) -> None:
        """Spin until `recorder` takes nothing new for QUIET_S (at most QUIESCE_TIMEOUT_S, or until a second
        signal): the messages DDS delivered before the end, such as the nodes' last /diagnostics."""
        deadline = time.monotonic() + QUIESCE_TIMEOUT_S
        before = -1
        while not self.signals.abort.done() and time.monotonic() < deadline:
            total = sum(recorder.recorded().values())
            if total == before:
                return
            before = total
            self.executor.spin_until_future_complete(self.signals.abort, timeout_sec=QUIET_S)

    def close(self) -> None:
        """Shut the executor down, finalize every hosted recorder's files, then destroy every node, last started
        first, shut rclpy down and restore the signal handlers. The executor's and the middleware's teardown are
        bounded (:func:`~mm_description.runtime.watchdog.bounded_teardown`); the rest runs even when a finalize fails,
        whose error is raised at the end."""
        try:
            try:
                with bounded_teardown():
                    self.executor.shutdown()
                for node in self.nodes:
                    if isinstance(node, RunRecorder):
                        node.finalize()
            finally:
                with bounded_teardown():
                    for node in reversed(self.nodes):
                        node.destroy_node()
                    rclpy.try_shutdown()
        finally:
            self.signals.restore()


def one_line(exc: BaseException) -> str:
    """`exc`'s message on one line (rclpy's name errors add the name and a caret under the bad character)."""
    lines = [line.strip() for line in str(exc).splitlines()]
    return " ".join(line for line in lines if line and set(line) != {"^"})


def host(factories: Sequence[Callable[[], Node]], args: Sequence[str], *, prog: str) -> int:
    """The ``main()`` of a process hosting the nodes `factories` make, in order, on one :class:`Host`, until the
    run ends or a signal stops it. Exit status 0; 2 for a bad parameter of a hosted node (the message names it);
    1 when a recording's files cannot be finalized (said on stderr)."""
    rclpy.init(args=list(args), signal_handler_options=SignalHandlerOptions.NO)
    hosted = Host()
    code = 0
    try:
        for factory in factories:
            hosted.add(factory)
        hosted.run()
    except (MmError, ParameterException, NameValidationException) as exc:
        print(f"{prog}: invalid parameter: {one_line(exc)}", file=sys.stderr)
        code = 2
    finally:
        try:
            hosted.close()
        except OSError as exc:
            print(f"{prog}: the recording could not be finalized: {exc}", file=sys.stderr)
            code = code or 1
        rclpy.try_shutdown()
    return code
