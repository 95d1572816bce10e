"""sphkit.sph.jit's numba settings: the threading layer it prefers and OpenMP's short spin."""

import os
import subprocess
import sys

import pytest


def _in_fresh_process(code: str, **env) -> str:
    """Runs ``code`` in a new interpreter (numba's threading layer is chosen once per
    process) with the environment ``env`` added; returns its stdout."""
    full = {k: v for k, v in os.environ.items()
            if k not in ("NUMBA_THREADING_LAYER", "GOMP_SPINCOUNT")}
    full.update(env)
    out = subprocess.run([sys.executable, "-c", code], env=full, capture_output=True,
                         text=True, check=True, timeout=300)
    return out.stdout.strip()


PARALLEL_SUM = """
import os, numpy as np, numba
from sphkit.sph.jit import jit, prange
@jit(parallel=True)
def total(a):
    s = 0.0
    for i in prange(a.shape[0]):
        s += a[i]
    return s
assert total(np.ones(1000)) == 1000.0
print(numba.threading_layer(), os.environ.get("GOMP_SPINCOUNT"))
"""


def _has_openmp() -> bool:
    try:
        from numba.np.ufunc import omppool  # noqa: F401
    except ImportError:
        return False
    return True


def test_openmp_layer_with_a_short_spin_by_default():
    layer, spin = _in_fresh_process(PARALLEL_SUM, SPHKIT_NUMBA_CACHE="0").split()
    assert layer == ("omp" if _has_openmp() else "workqueue")
    assert spin == "20000"


@pytest.mark.skipif(not _has_openmp(), reason="no OpenMP runtime for numba")
def test_the_environment_overrides_layer_and_spin():
    layer, spin = _in_fresh_process(PARALLEL_SUM, SPHKIT_NUMBA_CACHE="0",
                                    NUMBA_THREADING_LAYER="workqueue",
                                    GOMP_SPINCOUNT="50000").split()
    assert (layer, spin) == ("workqueue", "50000")
