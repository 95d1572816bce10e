"""Probes: quantities sampled during a run into the output's probe series.

Two things live here:

- :class:`Probe`, what the run samples: a ``name``, CF ``units``, a ``long_name``, optional
  ``points`` (for probes with one value per location, e.g. surface gauges) and
  ``__call__(sim)`` returning a float or an array over its points. Scenes return these
  (ready-made ones are in :mod:`sphkit.scenes.probes`).
- :class:`ProbePlugin`, the ``probe`` plugin kind behind a config's ``[[probes]]`` tables: it
  reads a :class:`Snapshot` (particle fields in id order, as a run holds them or as a saved
  frame stores them), so the same code samples during a run and after it
  (``sphkit probe RUN.nc``). The engine wraps each one in a :class:`Probe`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from sphkit.api.errors import ConfigError
from sphkit.api.plugins import Options, Plugin

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation

#: particle fields a config probe may read, by output variable name, with units and meaning
#: (a run has ``mu`` and ``shear_rate`` only where its scene needs them)
PROBE_FIELDS: Mapping[str, tuple[str, str]] = {
    "p": ("Pa", "pressure"),
    "rho": ("kg m-3", "density"),
    "u": ("m s-1", "x velocity"),
    "v": ("m s-1", "y velocity"),
    "mu": ("Pa s", "apparent dynamic viscosity"),
    "shear_rate": ("s-1", "shear rate sqrt(2 D:D)"),
}


@dataclass
class Probe:
    """Base probe: a named scalar (or vector over ``points``) with CF units."""

    name: str
    units: str
    long_name: str
    points: np.ndarray | None = field(default=None, kw_only=True)
    point_units: str = field(default="m", kw_only=True)

    def __call__(self, sim: Simulation) -> float | np.ndarray:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True)
class Snapshot:
    """The particle state a config probe reads at one time, rows in particle id order.

    ``pos`` (n, 2) m; ``kind`` (n,) codes of :mod:`sphkit.api.particles` (0 fluid, 1 wall,
    2 body); ``mass`` (n,) kg per m of width; ``rho`` (n,) kg/m^3; ``fields`` the fields the
    probe declared in :meth:`ProbePlugin.reads`, by output name (:data:`PROBE_FIELDS`);
    ``t`` the time (s).
    """

    t: float
    pos: np.ndarray
    kind: np.ndarray
    mass: np.ndarray
    rho: np.ndarray
    fields: Mapping[str, np.ndarray]

    def field(self, name: str) -> np.ndarray:
        """One field by output name (``rho`` included)."""
        if name == "rho":
            return self.rho
        return self.fields[name]


@dataclass(frozen=True)
class ProbeContext:
    """What a probe knows of the run it samples, fixed for the run.

    ``domain`` ((xmin, xmax), (ymin, ymax)) m and ``periodic`` (per axis the periodic
    interval or None) from the scene; ``dx`` the initial spacing (m); ``h`` the smoothing
    length (m); ``kernel`` the kernel plugin class; ``fields`` the output names of the
    particle fields this run has (what :meth:`ProbePlugin.reads` may ask for); ``source``
    names where they come from in messages.
    """

    domain: tuple[tuple[float, float], tuple[float, float]]
    periodic: tuple[tuple[float, float] | None, tuple[float, float] | None]
    dx: float
    h: float
    kernel: type
    fields: tuple[str, ...]
    #: what the fields come from, for messages ("this run", "the frames of run.nc")
    source: str = "this run"

    def inside(self, point: np.ndarray | tuple[float, float]) -> bool:
        """Whether (x, y) (m) lies in the closed domain box."""
        (x0, x1), (y0, y1) = self.domain
        x, y = float(point[0]), float(point[1])
        return x0 <= x <= x1 and y0 <= y <= y1


class ProbePlugin(Plugin):
    """A probe kind for ``[[probes]]`` tables: ``name`` (the output variable), ``type``
    (this plugin) and its ``Options``.

    An instance is made per run (and per ``sphkit probe`` call) with the options and the
    :class:`ProbeContext`; ``__init__`` refuses what the context rules out (a point outside
    the domain, a field the run lacks) with a :class:`~sphkit.api.errors.ConfigError` whose
    message starts with ``where`` (e.g. ``probes.wall``). :meth:`sample` returns a float, or
    an array over :attr:`points` (NaN where nothing can be sampled, e.g. no fluid near a
    point); it must be vectorised (no Python loop over particles).
    """

    kind = "probe"
    #: units of :attr:`points` (m for positions)
    point_units: ClassVar[str] = "m"
    #: options valid in the conformance kit's tank (water at rest in [0, 0.1] m x [0, 0.1] m,
    #: :func:`sphkit.testing.probe_checks`), without name and type
    example_options: ClassVar[dict] = {}

    def __init__(self, options: Options, context: ProbeContext, where: str = "probe") -> None:
        self.options = options
        self.context = context
        self.where = where
        for name in self.reads():
            if name not in context.fields:
                raise ConfigError(
                    f"{where}.field = {name!r}: not a particle field of {context.source}; valid: "
                    f"{', '.join(f for f in context.fields if f in PROBE_FIELDS)}")

    def reads(self) -> tuple[str, ...]:
        """Output names of the particle fields :meth:`sample` reads besides position, kind,
        mass and density (default: none)."""
        return ()

    @property
    def units(self) -> str:
        """CF units of the sampled value."""
        raise NotImplementedError

    @property
    def long_name(self) -> str:
        """What the sampled value is, for the output's ``long_name``."""
        raise NotImplementedError

    @property
    def points(self) -> np.ndarray | None:
        """(k, 2) positions or (k,) x positions (m) of a vector probe; None for a scalar."""
        return None

    def check_point(self, key: str, point: np.ndarray | tuple[float, float]) -> None:
        """Refuse a position (m) outside the scene's domain, naming the key and the domain."""
        if not self.context.inside(point):
            (x0, x1), (y0, y1) = self.context.domain
            raise ConfigError(
                f"{self.where}.{key} = {[float(point[0]), float(point[1])]}: outside the "
                f"scene's domain [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m")

    def sample(self, snap: Snapshot) -> float | np.ndarray:
        """The probe's value for one snapshot."""
        raise NotImplementedError
