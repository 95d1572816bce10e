"""sphkit: smoothed particle hydrodynamics in 2D where every piece of physics is a plugin."""

from sphkit.compare import compare
from sphkit.config import Config, load_config
from sphkit.errors import (
    ConfigError,
    InstabilityError,
    PluginError,
    SolverError,
    SphkitError,
)
from sphkit.hookspecs import hookimpl
from sphkit.runner import open_run, run

__version__ = "0.1.0"

__all__ = ["Config", "ConfigError", "compare", "InstabilityError", "PluginError", "SolverError",
           "SphkitError", "hookimpl", "load_config", "open_run", "run", "__version__"]
