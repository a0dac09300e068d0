"""Keep freed memory in the process for the next arrays, as the server and the
benches run.

glibc serves a block above its mmap threshold from a fresh mapping, and gives
the top of its heap back to the system once more than its trim threshold is
free; both thresholds follow the sizes freed so far.  A refit of J_t allocates
and frees arrays of a few hundred KB to a few MB dozens of times (the item
Laplacian, the margins of every pair), and with the adaptive thresholds the
memory went back to the system and was paged in again: at 400 policies, 3,560
page faults and 10-13 ms of system time per fit.  Fixed thresholds above those
sizes keep it: no page fault, and no system time.

The setting reaches this process through ``mallopt`` and the processes it
starts (server workers, joblib workers) through glibc's environment variables,
which it reads at start-up.  Elsewhere (not glibc) nothing changes.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["keep_freed_memory", "MMAP_THRESHOLD", "TRIM_THRESHOLD", "ENVIRONMENT"]

# Blocks above 16 MB still get a mapping of their own, and given back when freed;
# up to 64 MB of freed heap is kept.
MMAP_THRESHOLD = 16 << 20
TRIM_THRESHOLD = 64 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
ENVIRONMENT = {"MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD),
               "MALLOC_TRIM_THRESHOLD_": str(TRIM_THRESHOLD)}


def keep_freed_memory() -> bool:
    """Fix glibc's thresholds for this process and those it starts; False where
    the C library is not glibc, or where either variable is set already (the
    user's choice, which glibc applied at start-up: nothing is changed)."""
    if not sys.platform.startswith("linux") or any(name in os.environ for name in ENVIRONMENT):
        return False
    try:
        libc = ctypes.CDLL(None)
    except OSError:
        return False
    # gnu_get_libc_version is glibc's alone: musl's mallopt does nothing.
    if not hasattr(libc, "gnu_get_libc_version") or not hasattr(libc, "mallopt"):
        return False
    mallopt = libc.mallopt
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    if not (mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) and
            mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)):
        return False
    os.environ.update(ENVIRONMENT)
    return True
