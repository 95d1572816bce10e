"""Thread limits of the BLAS libraries loaded in the process (OpenBLAS, MKL, BLIS, Apple's
Accelerate ...), through threadpoolctl.

Why: numba's worker threads and the BLAS library's threads share the cores. While a Krylov
solver runs BLAS dot products on short vectors, the two pools contend and the solve runs
about ten times slower on two cores (measured: 1020 ms against 106 ms per step of a
12k-particle dam break), so the pressure solves run with one BLAS thread.

threadpoolctl finds every BLAS the process has loaded, whatever its build (numpy's and
scipy's pip wheels each bundle their own OpenBLAS; conda's numpy links MKL or a shared
OpenBLAS; macOS and Windows name the libraries differently), and sets the thread count
through each library's own API. OpenMP pools (numba's threading layer among them) are left
alone: only ``user_api="blas"`` is limited.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

_controller: Any = None


def _blas_controller() -> Any:
    """The threadpoolctl controller of the BLAS libraries loaded when it is first asked for
    (made once: scanning the process's libraries costs more than a limit; by the first
    pressure solve numpy and scipy, with their BLAS, are loaded)."""
    global _controller
    if _controller is None:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController().select(user_api="blas")
    return _controller


@contextlib.contextmanager
def blas_threads(limit: int = 1) -> Iterator[None]:
    """Hold every loaded BLAS library to at most ``limit`` threads inside the block, and
    restore each library's own count on leaving it (also on an exception). A process with
    no BLAS library loaded runs the block unchanged."""
    if limit < 1:
        raise ValueError(f"blas_threads: limit = {limit!r}; must be an integer >= 1")
    ctl = _blas_controller()
    if not ctl.lib_controllers:
        yield
        return
    with ctl.limit(limits=limit, user_api="blas"):
        yield


def blas_info() -> list[dict[str, Any]]:
    """threadpoolctl's description of each loaded BLAS library (``internal_api``,
    ``filepath``, ``version``, ``num_threads`` ...), for logs and tests."""
    from threadpoolctl import threadpool_info

    return [d for d in threadpool_info() if d.get("user_api") == "blas"]


__all__ = ["blas_info", "blas_threads"]
