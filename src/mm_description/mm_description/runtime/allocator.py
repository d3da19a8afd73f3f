"""glibc's allocator held steady for a long-running process: pure, no rclpy.

glibc serves an allocation from the heap or, from its mmap threshold on, with a mapping of its own that
``free`` returns to the OS. The threshold starts at 128 KiB and is dynamic: freeing a mapped block raises it
to that block's size, so the next blocks of that size come from the heap, where their fragments stay
resident. A process that allocates and frees buffers of a few MiB (the recorder's MCAP chunks) then shows
RSS steps and a sawtooth of a few MB that are no leak (docs/reliability.md, "Soak").
:func:`hold_mmap_threshold` fixes the threshold, which also turns the dynamic adjustment off (mallopt(3)).
Hand-written with ctypes: the standard library has no binding of ``mallopt``.
"""

from __future__ import annotations

import ctypes
import ctypes.util

#: mallopt(3)'s parameter number of M_MMAP_THRESHOLD (glibc's malloc.h).
_M_MMAP_THRESHOLD = -3
#: glibc's initial mmap threshold [B]: blocks from this size on are mapped, and unmapped on free.
MMAP_THRESHOLD_B = 128 * 1024
#: glibc's largest mmap threshold on a 64-bit system [B] (HEAP_MAX_SIZE / 2).
_MAX_MMAP_THRESHOLD_B = 32 * 1024 * 1024


def hold_mmap_threshold(size_b: int = MMAP_THRESHOLD_B) -> bool:
    """Fix this process's mmap threshold at `size_b` [B, 0..32 MiB]: every block of at least that size is
    mapped and, once freed, unmapped. Returns False where the C library has no ``mallopt`` (not glibc) or
    refuses the value; the process then keeps its allocator's own policy."""
    if isinstance(size_b, bool) or not isinstance(size_b, int) or not 0 <= size_b <= _MAX_MMAP_THRESHOLD_B:
        raise ValueError(f"mmap threshold size_b = {size_b!r} is invalid; allowed: integer in "
                         f"[0, {_MAX_MMAP_THRESHOLD_B}] bytes")
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return mallopt(_M_MMAP_THRESHOLD, size_b) == 1
