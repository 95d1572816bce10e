"""The one place that sets numba options for every compiled loop in sphkit and its plugins.

Environment:
  ``SPHKIT_NUMBA_CACHE=0``   do not write or read numba's on-disk cache
  ``NUMBA_DISABLE_JIT=1``    numba's own switch: run every loop as plain Python (coverage)
  ``NUMBA_NUM_THREADS``      numba's own switch: threads of parallel loops
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numba
from numba import prange  # noqa: F401  (re-exported for loop modules)

# fastmath without nnan/ninf: NaNs must survive so that blow-up detection sees them.
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


def _cache() -> bool:
    return os.environ.get("SPHKIT_NUMBA_CACHE", "1") != "0"


def jit(fn: Callable[..., Any] | None = None, *, parallel: bool = False) -> Any:
    """``numba.njit`` with sphkit's options (cache, fastmath, nogil); ``parallel`` for prange."""

    def wrap(f: Callable[..., Any]) -> Any:
        return numba.njit(cache=_cache(), fastmath=_FASTMATH, nogil=True, parallel=parallel,
                          error_model="numpy")(f)

    return wrap(fn) if fn is not None else wrap


def threads() -> int:
    """Threads numba's parallel loops use now."""
    return numba.get_num_threads()
