"""mm_description.runtime.allocator: a held mmap threshold keeps freed large buffers out of the heap (glibc)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mm_description.runtime.allocator import hold_mmap_threshold

#: Allocates and frees a 4 MiB buffer (the recorder's default chunk size) three times; prints, for each,
#: whether it was a mapping of its own (glibc's count of mapped blocks rose while it lived).
_PROBE = """
import ctypes, json, sys
class Mallinfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                               "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = Mallinfo2
if sys.argv[1] == "hold":
    from mm_description.runtime.allocator import hold_mmap_threshold
    assert hold_mmap_threshold()
mapped = []
for _ in range(3):
    before = libc.mallinfo2().hblks
    buffer = bytearray(4 << 20)
    mapped.append(libc.mallinfo2().hblks > before)
    del buffer
print(json.dumps(mapped))
"""


def _mapped(mode: str) -> list[bool]:
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def test_glibcs_own_policy_moves_a_freed_buffers_successors_into_the_heap() -> None:
    # The behaviour the module exists for: after the first 4 MiB block is unmapped the threshold rises past it.
    assert _mapped("default") == [True, False, False]


def test_a_held_threshold_maps_every_large_buffer_so_that_free_returns_it() -> None:
    assert _mapped("hold") == [True, True, True]


@pytest.mark.parametrize("size", [-1, 33 * 1024 * 1024, 1.5, True, "128k"])
def test_a_threshold_out_of_range_is_refused_with_its_range(size: object) -> None:
    with pytest.raises(ValueError, match=r"size_b = .* allowed: integer in \[0, 33554432\] bytes"):
        hold_mmap_threshold(size)  # type: ignore[arg-type]
