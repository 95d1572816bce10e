"""The one place that sets numba options for every compiled loop in sphkit and its plugins.

Environment:
  ``SPHKIT_NUMBA_CACHE=0``   do not write or read numba's on-disk cache
  ``NUMBA_DISABLE_JIT=1``    numba's own switch: run every loop as plain Python (coverage)
  ``NUMBA_NUM_THREADS``      numba's own switch: threads of parallel loops
  ``NUMBA_THREADING_LAYER``  numba's own switch; sphkit prefers "omp", then "workqueue"
  ``GOMP_SPINCOUNT``         GNU OpenMP's busy-wait after a parallel loop (sphkit: 2000)
  ``SPHKIT_CHUNKSIZE``       iterations per dynamically scheduled chunk (default 256, 0: static)

Why OpenMP with a short spin, and chunks. Measured on the 2-core machine class with the
12k-particle dam break (100 ISPH steps from t = 0.3 s; runs alternated, because the
machine's speed drifts by up to 30% within minutes): with numba's workqueue layer two
threads were slower than one (35-37 ms a step against 31-41 ms), because each parallel loop
costs it 30-130 us to start and a step has dozens; OpenMP took 26-27 ms. With its default
spin (threads busy-wait ~300k iterations after each loop) OpenMP is a little faster idle
(24-25 ms), but while another process keeps one core busy two threads ran 2x slower than
one (72-86 ms against 33-40 ms); with GOMP_SPINCOUNT=2000 they ran as fast as one there
(33-41 ms). bench_wcsph.py at 12k particles, 2 threads: 1.71-1.92x PySPH's figure with
OpenMP against 1.01-1.25x with workqueue. Dynamic chunks of 256 iterations let a thread
that finishes early take more work (the cores are not always equally free). Without an
OpenMP runtime (libgomp), numba falls back to workqueue.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numba
from numba import prange  # noqa: F401  (re-exported for loop modules)

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
    numba.config.THREADING_LAYER = "default"
# read by GNU OpenMP when numba first loads it (the first parallel loop), so set here
os.environ.setdefault("GOMP_SPINCOUNT", "2000")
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
