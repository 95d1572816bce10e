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


class OutputError(ConfigError):
    """An output path is refused: an existing result (without overwrite), the run's own
    config, a file sphkit did not write, or a path another run holds."""


class ContinuationError(ConfigError):
    """A continued run (``sphkit run --continue``) is refused before anything runs: the file
    is not an sphkit run or holds no restart state, the frame time is not in it, or the
    continuation's config differs from the file's in a key that must not change."""


class OutputWriteError(SphkitError):
    """Writing the output failed (full disk, file-size limit): the file keeps every frame
    completed before the failure."""


class LatticeRoundingWarning(UserWarning):
    """A scene length is not a whole number of particle spacings dx: the lattice lays the
    nearest whole number of spacings, so the geometry built differs from the one asked (the
    message names the option, the length built and the nearest valid values). Made an
    error by a warning filter (``warnings.simplefilter("error", LatticeRoundingWarning)``,
    or ``python -W error::UserWarning``), it is a ConfigError naming the option."""


class RunInterruptedError(SphkitError):
    """A run was ended by SIGINT or SIGTERM at a frame boundary.

    ``signal_name`` is e.g. ``"SIGINT"``, ``time`` the simulated time reached (s) and
    ``exit_code`` the shell convention 128 + signal number (130, 143).
    """

    def __init__(self, message: str, *, signal_name: str, signum: int, time: float) -> None:
        super().__init__(message)
        self.signal_name = signal_name
        self.signum = signum
        self.time = time
        self.exit_code = 128 + signum

    def __reduce__(self) -> tuple:  # picklable across a process pool (keyword-only init)
        return (_interrupted, (str(self), self.signal_name, self.signum, self.time))


def _interrupted(message: str, signal_name: str, signum: int, time: float
                 ) -> RunInterruptedError:
    return RunInterruptedError(message, signal_name=signal_name, signum=signum, time=time)


def did_you_mean(value: str, choices: Iterable[str]) -> str:
    """Return ' Did you mean 'x'?' for the closest choice, or an empty string."""
    close = difflib.get_close_matches(str(value), list(choices), n=1, cutoff=0.6)
    return f" Did you mean '{close[0]}'?" if close else ""
