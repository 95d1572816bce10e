"""The one place that sets numba options for every compiled loop in sphkit and its plugins.

Environment:
  ``SPHKIT_NUMBA_CACHE=0``   do not write or read numba's on-disk cache
  ``NUMBA_DISABLE_JIT=1``    numba's own switch: run every loop as plain Python (coverage)
  ``NUMBA_NUM_THREADS``      numba's own switch: threads of parallel loops
  ``NUMBA_THREADING_LAYER``  numba's own switch; sphkit defaults to "workqueue"
  ``SPHKIT_CHUNKSIZE``       iterations per dynamically scheduled chunk (default 256, 0: static)

Why workqueue with chunks: measured with benchmarks/bench_wcsph.py on 2 cores while another
process keeps one core busy, OpenMP's spinning threads made two threads 3x slower than one,
while workqueue with 256-iteration chunks (threads take chunks as they finish) stayed faster
than one thread.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numba
from numba import prange  # noqa: F401  (re-exported for loop modules)

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"
_CHUNK = int(os.environ.get("SPHKIT_CHUNKSIZE", "256"))
if _CHUNK > 0:
    numba.set_parallel_chunksize(_CHUNK)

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
