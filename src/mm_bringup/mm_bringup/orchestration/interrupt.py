"""A stop asked of an `mm` command by SIGINT or SIGTERM, remembered.

Python raises KeyboardInterrupt wherever the signal's handler runs. When that is inside a C extension's
argument conversion (rclpy's pybind11 calls), the interruption can surface as another exception, e.g.
``RuntimeError: Unable to convert call argument``. The flag lets the code that catches such an exception
tell a stop the user asked for from a fault (:meth:`mm_bringup.nodes.supervisor.Supervisor.spin_until`).
"""

from __future__ import annotations

import signal

_asked: signal.Signals | None = None


def ask_stop(signum: int, _frame: object) -> None:
    """Signal handler: remember the stop, then raise KeyboardInterrupt (Ctrl-C's behaviour) for SIGINT and SIGTERM."""
    global _asked
    _asked = signal.Signals(signum)
    raise KeyboardInterrupt


def stop_asked() -> signal.Signals | None:
    """The signal that asked this process to stop, or None."""
    return _asked


def install() -> None:
    """Handle SIGTERM as Ctrl-C, and SIGINT unless it is ignored (a process started in the background)."""
    signal.signal(signal.SIGTERM, ask_stop)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, ask_stop)


def forget() -> None:
    """Clear the remembered stop (a process that goes on after handling one, e.g. a test)."""
    global _asked
    _asked = None
