"""The C allocator's thresholds for a process that runs a session.

Each implicit step allocates and frees arrays of megabytes (the assembled matrix, the
multigrid's levels, the element terms). glibc's malloc serves them from its heap and gives the
heap's free top back to the system past a threshold it adjusts by itself. Beside a session's
frame history (hundreds of long-lived arrays of a frame's size) that adjustment gave the top
back after every step, and the next step took it again page by page: 2,400 page faults a frame
at 61 x 61, which made the frame 1.3 to 1.7 times slower than the same steps without a history
(measured 2026-12-19 on the 2-core VM; 16.7 ms a frame without, 22-27 ms with). Fixed
thresholds keep the step's arrays in the heap, where the next step finds them.
"""

from __future__ import annotations

import ctypes
import functools

# mallopt's parameters (glibc's malloc.h)
M_TRIM_THRESHOLD = -1  # free bytes at the heap's top before they are given back
M_MMAP_THRESHOLD = -3  # allocations from this size on get pages of their own
KEPT = 32 * 2**20  # [B] both: far above a step's largest array at 101 x 101 (9.4 MB)


@functools.cache
def keep_step_memory() -> bool:
    """Set both thresholds to KEPT, once per process; False where the C library has no
    mallopt (not glibc), which leaves its allocator as it is."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, KEPT)) and bool(mallopt(M_TRIM_THRESHOLD, KEPT))
