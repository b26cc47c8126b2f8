"""Keep freed memory in the process, so that the next run does not fault its pages in.

A 10 s run at 10 kHz writes about 26 MB of states and outputs, and its results take as
much again. glibc's ``malloc`` serves blocks of that size with ``mmap`` and returns them
to the system when they are freed (up to its dynamic thresholds), so a worker that runs
one simulation after the other touched fresh pages each time: about 4,000 page faults
per run, 5-10 ms of a 50 ms simulation (measured, ``docs/solver.md``). Raising the
thresholds once keeps such blocks in the heap for reuse; blocks above 32 MB (records
longer than about 20 s) are still mapped and unmapped as before.

Only glibc has ``mallopt``; elsewhere this does nothing.
"""

from __future__ import annotations

import ctypes

#: glibc's mallopt parameters
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: blocks up to this size come from the heap (glibc's largest allowed value on 64 bit)
MMAP_THRESHOLD = 32 * 2**20
#: free memory at the top of the heap kept before it is returned to the system
TRIM_THRESHOLD = 128 * 2**20

_done = False


def retain_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds (once per process); ``True`` when set."""
    global _done
    if _done:
        return True
    _done = True
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the C library the interpreter is linked to
    except (OSError, AttributeError, TypeError):
        return False
    ok = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    return mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1 and ok
