"""What the periodic channel scenes (``poiseuille``, ``couette``) share: their options about
the channel and its lattice, the periodic length, the velocity scale and the probes."""

from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.errors import ConfigError
from sphkit.api.plugins import Options
from sphkit.scenes.lattice import whole_spacings
from sphkit.scenes.probes import KineticEnergy, MaxSpeed
from sphkit_plugins.scenes._probes import VelocityProfile


def periodic_length(length: float | None, dx: float, wall_layers: int) -> tuple[float, int]:
    """The periodic length (m) and its number of columns: ``length`` or, by default,
    (4 wall_layers + 4) dx (at least three neighbour cut-offs)."""
    if length is None:
        cols = 4 * wall_layers + 4
        return cols * dx, cols
    return length, whole_spacings(length, dx, "length", strict=True)


def velocity_scale(given: float | None, speed: float, scene: str) -> float:
    """The velocity scale (m/s): ``given``, else the scene's estimate ``speed`` if it is
    positive, else a ConfigError asking for scene.velocity_scale."""
    if given is not None:
        return given
    if speed > 0:
        return speed
    raise ConfigError(f"scene {scene!r}: nothing drives the flow (zero body force and wall "
                      "speed), so set scene.velocity_scale (m/s) to size the sound speed")


class ChannelOptions(Options):
    """Options of a channel between y = 0 and y = width, periodic in x."""

    width: float = Field(1.0e-3, gt=0, allow_inf_nan=False,
                         description="channel width L (fluid from y = 0 to y = L), m; with "
                                     "poiseuille's top = 'free_surface' the layer depth")
    dx: float = Field(5.0e-5, gt=0, allow_inf_nan=False, description="particle spacing, m")
    length: float | None = Field(
        None, gt=0, allow_inf_nan=False,
        description="periodic length along x, m (a whole number of dx; default "
                    "(4 layers + 4) dx, enough for the neighbour search)")
    material: str = Field("fluid", description="material of the fluid")
    velocity_scale: float | None = Field(
        None, gt=0, allow_inf_nan=False,
        description="velocity scale for the weakly-compressible sound speed, m/s (default: "
                    "sqrt(|F| L) for poiseuille, |u0| + sqrt(|F| L) for couette, with F = "
                    "gravity[0] and u0 the plate speed)")
    bins: int | None = Field(
        None, ge=1, description="bins of the velocity-profile probe across the channel "
                                "(default: one per particle row)")

    @model_validator(mode="after")
    def _fits(self):
        rows = whole_spacings(self.width, self.dx, "width", strict=True)
        if rows < 4:
            raise ValueError(f"dx = {self.dx} m leaves {rows} particle rows across "
                             f"width = {self.width} m; at least 4 are needed")
        if self.length is not None:
            whole_spacings(self.length, self.dx, "length", strict=True)
        return self


def channel_probes(width: float, length: float, bins: int) -> list:
    """The channel scenes' probes: ``velocity_profile`` (u in ``bins`` bins of y, m/s),
    ``kinetic_energy`` (J/m) and ``max_speed`` (m/s)."""
    return [
        VelocityProfile("velocity_profile", "m s-1", "x velocity averaged across x",
                        y0=0.0, y1=width, bins=bins, x_label=0.5 * length),
        KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy per unit width"),
        MaxSpeed("max_speed", "m s-1", "largest fluid particle speed"),
    ]


def hydrostatic_start(rho: float, gy: float, top: float, fluid: np.ndarray) -> np.ndarray | None:
    """Hydrostatic pressure (Pa) below a free level y = ``top``; None without gravity in y."""
    return rho * abs(gy) * (top - fluid[:, 1]) if gy != 0 else None
