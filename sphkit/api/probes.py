"""The probe base class: a quantity sampled during a run into the output's probe series.

A probe has a ``name``, CF ``units``, a ``long_name``, optional ``points`` (for probes with
one value per location, e.g. surface gauges) and ``__call__(sim)`` returning a float or an
array over its points. Ready-made probes are in :mod:`sphkit.scenes.probes`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation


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
