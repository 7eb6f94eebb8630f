"""Keep freed memory in the process for reuse instead of handing it back to the OS after every
request.

Each gains request allocates channels of a few MB (6 x 625 x 81 doubles at T = 4) and frees them at
the end. glibc serves blocks that large with a fresh mmap and unmaps them on free, so every request
paid the page faults of zero-filling them again: composing the T = 4 channels took 2.7 ms inside a
run against 1.3 ms in a loop that reused one block. Raising glibc's mmap and trim thresholds keeps
those blocks on the heap. Measured side by side: the lava room at T = 4 ran 12.4 -> 7.7 ms a step,
the open room at T = 3 3.7 -> 2.9 ms (first 2,000 steps), with the same decisions. The cost: memory
freed below the thresholds stays with the process, which holds its peak working set (a few MB here)
rather than returning it."""

from __future__ import annotations

import ctypes
import ctypes.util
import os

#: mallopt parameters of glibc (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: glibc's largest mmap threshold on 64-bit systems (32 MiB); larger blocks are still mmapped.
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
#: Free memory at the top of the heap is returned to the OS only beyond this.
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024
#: Set to 1 to leave the allocator as it is.
OPT_OUT_VARIABLE = "EG_ROS_DEFAULT_MALLOC"

_done: bool | None = None


def reuse_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process, once; whether they are now in
    force.

    A no-op (False) without glibc, or when ``EG_ROS_DEFAULT_MALLOC=1``. Process-wide and
    idempotent: the explorer and the nodes call it, so library users get it with an Explorer."""
    global _done
    if _done is not None:
        return _done
    _done = False
    if os.environ.get(OPT_OUT_VARIABLE) == "1":
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False  # not glibc (musl, macOS): nothing to tune
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    _done = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )
    return _done
