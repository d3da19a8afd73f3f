"""A bound on a process's teardown that holds while a C call keeps the GIL: pure, no rclpy.

The middleware's teardown (destroying the last node destroys the DDS participant) can hang inside one C
call that holds the GIL (docs/reliability.md, "Teardown"), where no Python timer or signal handler runs.
:func:`bounded_teardown` arms two native watchdogs instead: faulthandler's thread, which writes every
thread's stack to stderr, and a POSIX timer whose notification thread calls ``_exit`` (glibc's
``SIGEV_THREAD``; hand-written with ctypes because the standard library's only native exit timer,
faulthandler's, exits with status 1).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import faulthandler
import sys
from collections.abc import Iterator
from contextlib import contextmanager

#: Wall seconds a process's teardown may take before it ends without the rest: below the 5 s after which
#: `mm run`'s supervisor follows its SIGINT with a SIGTERM.
TEARDOWN_LIMIT_S = 4.0
#: Wall seconds between the stacks written to stderr and the exit.
_DUMP_LEAD_S = 0.25
_CLOCK_MONOTONIC = 1
_SIGEV_THREAD = 2


class _Sigevent(ctypes.Structure):
    """glibc's ``struct sigevent`` (64 bytes) with the ``SIGEV_THREAD`` members."""

    _fields_ = [("sigev_value", ctypes.c_void_p), ("sigev_signo", ctypes.c_int), ("sigev_notify", ctypes.c_int),
                ("sigev_notify_function", ctypes.c_void_p), ("sigev_notify_attributes", ctypes.c_void_p),
                ("_pad", ctypes.c_int * 8)]


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


class ExitTimer:
    """A one-shot native timer that ends this process with `status` after `delay_s` [s] unless cancelled;
    its notification runs on a thread of its own that never takes the GIL."""

    def __init__(self, delay_s: float, status: int = 0) -> None:
        if not delay_s > 0.0:
            raise ValueError(f"ExitTimer delay_s = {delay_s!r} is invalid; allowed: > 0 s")
        if not 0 <= status <= 255:
            raise ValueError(f"ExitTimer status = {status!r} is invalid; allowed: 0..255")
        self._libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        event = _Sigevent(sigev_value=status or None, sigev_notify=_SIGEV_THREAD,
                          # libc's _exit(2), a C function, not a private member
                          sigev_notify_function=ctypes.cast(self._libc._exit, ctypes.c_void_p).value)  # noqa: SLF001
        self._timer = ctypes.c_void_p()
        if self._libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(self._timer)) != 0:
            raise OSError(ctypes.get_errno(), "timer_create failed")
        whole = int(delay_s)
        spec = _Itimerspec(it_value=_Timespec(whole, round((delay_s - whole) * 1e9)))
        if self._libc.timer_settime(self._timer, 0, ctypes.byref(spec), None) != 0:
            errno = ctypes.get_errno()
            self._libc.timer_delete(self._timer)
            raise OSError(errno, "timer_settime failed")

    def cancel(self) -> None:
        """Disarm and delete the timer (idempotent)."""
        if self._timer is not None:
            self._libc.timer_delete(self._timer)
            self._timer = None


@contextmanager
def bounded_teardown(limit_s: float = TEARDOWN_LIMIT_S) -> Iterator[None]:
    """Run the block (what is left of a process once its work is done) under a bound: still running after
    `limit_s` [s], every thread's stack goes to stderr and the process ends with status 0. Where the native
    timer cannot be armed (not Linux with glibc), the block runs unbounded."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        timer: ExitTimer | None = ExitTimer(limit_s + _DUMP_LEAD_S)
    except (OSError, AttributeError):
        timer = None
    if timer is not None:
        faulthandler.dump_traceback_later(limit_s, exit=False)
    try:
        yield
    finally:
        if timer is not None:
            faulthandler.cancel_dump_traceback_later()
            timer.cancel()
