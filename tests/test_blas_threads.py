"""BLAS thread limits through threadpoolctl: inside ``blas_threads(1)`` every loaded BLAS
library runs one thread, its own count is restored on leaving, and the ISPH pressure solve
runs inside such a block."""

import numpy as np
import pytest
import scipy.linalg  # noqa: F401  (loads scipy's own BLAS beside numpy's)
from threadpoolctl import threadpool_info, threadpool_limits

from sphkit.sph.blas_threads import blas_info, blas_threads


def _blas_threads() -> dict[str, int]:
    return {d["filepath"]: d["num_threads"] for d in threadpool_info()
            if d["user_api"] == "blas"}


@pytest.fixture
def two_blas_threads():
    """Every BLAS library on two threads (so that a limit to one is seen)."""
    if not _blas_threads():
        pytest.skip("no BLAS library that threadpoolctl knows is loaded")
    with threadpool_limits(limits=2, user_api="blas"):
        got = _blas_threads()
        if min(got.values()) < 2:
            pytest.skip(f"a BLAS library here runs at most one thread: {got}")
        yield got


def test_blas_threads_holds_every_blas_library_to_the_limit_and_restores_it(
        two_blas_threads):
    with blas_threads(1):
        inside = _blas_threads()
    assert inside.keys() == two_blas_threads.keys()
    assert set(inside.values()) == {1}, inside
    assert _blas_threads() == two_blas_threads  # restored
    with pytest.raises(RuntimeError), blas_threads(1):
        raise RuntimeError("inside")
    assert _blas_threads() == two_blas_threads  # restored after an exception too
    assert {d["filepath"] for d in blas_info()} == set(two_blas_threads)


def test_blas_threads_refuses_a_limit_below_one():
    with pytest.raises(ValueError, match="limit = 0; must be an integer >= 1"), blas_threads(0):
        pass


def test_the_pressure_solve_runs_with_one_blas_thread(two_blas_threads, monkeypatch):
    from sphkit.engine.registry import get_registry
    from sphkit_plugins.schemes._isph_ppe import PressureSystem, SolveResult
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    seen = []

    def spy(self, x, o, backend="numba", reuse=False):
        seen.append(_blas_threads())
        return SolveResult(1, 0.0, True, 0.0, 0.0)

    monkeypatch.setattr(PressureSystem, "_solve", spy)
    system = PressureSystem(get_registry().get("kernel", "cubic_spline"), PPEOptions())
    system.solve(np.zeros(3))
    assert len(seen) == 1 and set(seen[0].values()) == {1}, seen
    assert _blas_threads() == two_blas_threads
