"""numba set-up shared by every compiled function of the engine.

The on-disk cache of numba is keyed by the file of each compiled function only, not by
the files of the functions it calls. To keep a changed callee from being served stale
from the cache, the cache folder is named after a hash of all engine sources that hold
compiled code (``engine/physics`` and ``engine/solver``): any edit gives a fresh folder.
The hash is of the files' bytes, so an edit of a comment or docstring also gives one (a
rebuild of about 10 s, once); hashing their syntax trees instead, as the stored runs'
model version does, cost 60 ms of every fresh process. ``NUMBA_CACHE_DIR`` set by the
user wins.
"""

from __future__ import annotations

import os
from pathlib import Path

from engine.fingerprint import compiled_source_hash


def cache_dir() -> Path:
    """The numba cache folder this engine build uses."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return root / "damperlab" / "numba" / compiled_source_hash()


_CACHE = cache_dir()
os.environ.setdefault("NUMBA_CACHE_DIR", str(_CACHE))

import numba  # noqa: E402  (after the cache folder is chosen)

numba.config.CACHE_DIR = str(_CACHE)


def jit(func):
    """Compile ``func`` in nopython mode, cached on disk, releasing the GIL, without numba's
    reference counting (``_nrt=False``): for functions that allocate no array.

    With reference counting on, numba increments and decrements the count of array
    arguments (atomic operations, calls into its runtime) around any loop or call it
    cannot prove harmless; in the right-hand side that cost about 40 ns of 125 ns
    (measured, ``docs/solver.md``). A function compiled so cannot create arrays.
    """
    return numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy",
                      _nrt=False)(func)  # fmt: skip


def jit_inline(func):
    """As :func:`jit`, and inlined into its callers by numba (no call in the hot loop)."""
    return numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy",
                      _nrt=False, inline="always")(func)  # fmt: skip


def jit_alloc(func):
    """As :func:`jit` with numba's reference counting: for functions that create arrays."""
    return numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")(func)
