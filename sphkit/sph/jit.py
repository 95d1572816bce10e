"""The one place that sets numba options for every compiled loop in sphkit and its plugins.

Environment:
  ``SPHKIT_NUMBA_CACHE=0``   do not write or read numba's on-disk cache
  ``NUMBA_DISABLE_JIT=1``    numba's own switch: run every loop as plain Python (coverage)
  ``NUMBA_NUM_THREADS``      numba's own switch: threads of parallel loops
  ``NUMBA_THREADING_LAYER``  numba's own switch; sphkit prefers "omp", then "workqueue"
  ``GOMP_SPINCOUNT``         GNU OpenMP's busy-wait after a parallel loop (sphkit: 20000)
  ``SPHKIT_CHUNKSIZE``       iterations per dynamically scheduled chunk (default 256, 0: static)

Why OpenMP with a short spin, and chunks. Measured on the 2-core machine class with the
12k-particle dam break (ISPH steps from t = 0.15 or 0.3 s; runs alternated, because the
machine's speed drifts by up to 30% within minutes):

- numba's workqueue layer made two threads slower than one (35-37 ms a step against
  31-41 ms): each parallel loop costs it 30-130 us to start, and a step has dozens.
- OpenMP's threads busy-wait GOMP_SPINCOUNT iterations after a loop before they sleep, and
  waking a sleeping thread costs this virtual machine a few hundred microseconds (a
  Galerkin product of 0.02 ms took 0.3 ms as a parallel loop). Idle machine: 23-29 ms a step
  with a spin of 2000, 22-23 ms with 20000, 21-23 ms with 100000. With a second process
  keeping one core busy: one thread 36-37 ms, a spin of 2000 36-38 ms, 20000 42-50 ms,
  100000 65-70 ms (OpenMP's default, 300000: 72-86 ms). 20000 is near the best idle and
  at most 1.4x one thread's time under contention; there, NUMBA_NUM_THREADS=1 is fastest.
- bench_wcsph.py at 12k particles, 2 threads: 1.71-1.92x PySPH's figure with OpenMP
  (spin 2000) against 1.01-1.25x with workqueue.

Dynamic chunks of 256 iterations let a thread that finishes early take more work (the cores
are not always equally free). Without an OpenMP runtime (libgomp), numba falls back to
workqueue.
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
os.environ.setdefault("GOMP_SPINCOUNT", "20000")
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
