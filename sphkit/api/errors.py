"""The sphkit exception hierarchy: catch by kind, print one paragraph."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class SphkitError(Exception):
    """Base class of every error sphkit raises on purpose."""


class ConfigError(SphkitError, ValueError):
    """A configuration value or file is invalid."""


class PluginError(SphkitError):
    """A plugin is unknown, duplicated, malformed or failed to load."""


class InstabilityError(SphkitError):
    """A run went unstable (NaN, runaway speed, particle left the domain).

    Attributes carry the step, the simulated time, the particle id and the quantity.
    """

    def __init__(self, message: str, *, step: int, time: float, particle: int | None,
                 quantity: str) -> None:
        super().__init__(message)
        self.step = step
        self.time = time
        self.particle = particle
        self.quantity = quantity


class SolverError(SphkitError):
    """A linear solver (e.g. the pressure Poisson equation) failed to converge."""


def did_you_mean(value: str, choices: Iterable[str]) -> str:
    """Return ' Did you mean 'x'?' for the closest choice, or an empty string."""
    close = difflib.get_close_matches(str(value), list(choices), n=1, cutoff=0.6)
    return f" Did you mean '{close[0]}'?" if close else ""
