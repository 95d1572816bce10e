"""sphkit: smoothed particle hydrodynamics in 2D where every piece of physics is a plugin.

The layers, each importing only those before it: :mod:`sphkit.api` (the plugin contract),
:mod:`sphkit.sph` (shared SPH numerics), :mod:`sphkit.engine` (config, registry, assembly,
time loop, output), :mod:`sphkit.scenes` (scene helpers and probes), :mod:`sphkit.reference`
(exact solutions, shipped data), :mod:`sphkit.study` (studies). The names below load their
layer on first use, so ``import sphkit.api`` does not pay for xarray, numba or netCDF4.
"""

from __future__ import annotations

import importlib
import os
from typing import Any

# HDF5 (1.10 and later) locks every file it opens, and a file written under a lock cannot be
# opened by a reader that uses the lock ("NetCDF: HDF error"). sphkit keeps one run per path
# with its own lock file (sphkit.engine.output_policy), so its processes turn HDF5's lock off
# before HDF5 loads (HDF5 reads the variable once, when it loads): a file sphkit writes then
# opens in any reader, even one that locks (docs/output.md). HDF5_USE_FILE_LOCKING=TRUE in
# the environment keeps HDF5's lock.
os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

from sphkit.api.errors import (
    ConfigError,
    InstabilityError,
    PluginError,
    SolverError,
    SphkitError,
)
from sphkit.api.hooks import hookimpl

__version__ = "0.1.0"

_LAZY = {
    "Config": "sphkit.engine.config",
    "load_config": "sphkit.engine.config",
    "run": "sphkit.engine.runner",
    "continue_run": "sphkit.engine.runner",
    "open_run": "sphkit.engine.runner",
    "compare": "sphkit.study.execution",
}

__all__ = ["Config", "ConfigError", "compare", "continue_run", "InstabilityError", "PluginError",
           "SolverError", "SphkitError", "hookimpl", "load_config", "open_run", "run",
           "__version__"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sphkit' has no attribute {name!r}")
