"""The simulation object a plugin is handed: particles, neighbours, kernel, plugins, time.

Assembly (:mod:`sphkit.engine.assembly`) builds one :class:`Simulation` per run; schemes,
boundaries, bodies and probes read and update it. The engine's neighbour list and kernel
operators are described here by the protocols they satisfy, so this layer imports nothing
above it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from sphkit.api.particles import ParticleSet
from sphkit.api.plugins import Needs, SceneSetup


class Neighbors(Protocol):
    """A Verlet pair list in CSR form: the neighbours of row i are
    ``index[start[i]:start[i + 1]]`` (pairs within support + skin, self excluded)."""

    start: np.ndarray
    index: np.ndarray
    px: float  # period along x, m (0: not periodic)
    py: float  # period along y, m (0: not periodic)

    def wrap(self, pos: np.ndarray) -> None:
        """Put positions back into the periodic interval, in place."""

    def update(self, ps: ParticleSet) -> bool:
        """Rebuild the list if some particle moved more than half the skin; True if rebuilt."""


class KernelOperators(Protocol):
    """W(r, h) and dW/dr(r, h) of the kernel, inlinable into jitted loops, and its support."""

    w: Callable[[float, float], float]
    dwdr: Callable[[float, float], float]
    support: float


@dataclass
class Simulation:
    """A simulation ready to step.

    ``config`` is the validated :class:`sphkit.engine.config.Config`; ``setup`` what the scene
    built; ``needs`` what the scene requires; ``h`` the smoothing length (m), ``dx`` the
    initial spacing (m), ``gravity`` (m/s^2), ``rho0`` the reference density of each material
    (kg/m^3, indexed by ``particles.material``); ``t`` (s) and ``step`` the current time and
    step count. ``scheme``, ``boundary``, ``viscosity`` and ``body_stage`` are the instances
    assembly made (``viscosity`` and ``body_stage`` are None when the scene needs neither).
    """

    config: Any
    setup: SceneSetup
    needs: Needs
    particles: ParticleSet
    neighbors: Neighbors
    kernel: type
    kops: KernelOperators
    h: float
    dx: float
    gravity: np.ndarray
    rho0: np.ndarray
    material_names: tuple[str, ...]
    scheme: Any = None
    boundary: Any = None
    viscosity: Any = None
    body_stage: Any = None
    t: float = 0.0
    step: int = 0
    initial_names: dict[str, np.ndarray] = field(default_factory=dict)
