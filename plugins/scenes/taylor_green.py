"""Taylor-Green vortex in a periodic unit square: the viscous decay test."""

import math

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.errors import ConfigError
from sphkit.api.plugins import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.scenes.lattice import lattice, whole_spacings
from sphkit.scenes.probes import KineticEnergy, MaxSpeed


class TaylorGreenOptions(Options):
    length: float = Field(1.0, gt=0, description="side L of the periodic square, m")
    velocity: float = Field(1.0, gt=0, description="velocity amplitude U, m/s")
    dx: float = Field(0.02, gt=0, allow_inf_nan=False, description="particle spacing, m")
    material: str = Field("fluid", description="material of the fluid")
    perturbation: float = Field(0.0, ge=0, le=0.2,
                                description="random initial displacement, fraction of dx")
    seed: int = Field(0, description="random seed of the perturbation")

    @model_validator(mode="after")
    def _periodic(self):
        # periodic in x and y: a side the lattice cannot close leaves a gap at the seam
        whole_spacings(self.length, self.dx, "length", strict=True)
        return self


class TaylorGreen(Scene):
    """u = -U cos(2 pi x/L) sin(2 pi y/L), v = U sin(2 pi x/L) cos(2 pi y/L),
    p = -(rho U^2 / 4)(cos(4 pi x/L) + cos(4 pi y/L)); periodic in x and y, no gravity.
    Mean kinetic energy decays as exp(-16 pi^2 nu t / L^2)."""

    name = "taylor_green"
    description = "decaying Taylor-Green vortex, periodic unit square"
    citation = "Taylor & Green (1937), Proc. R. Soc. A 158:499-521"
    Options = TaylorGreenOptions

    @classmethod
    def build(cls, options: TaylorGreenOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        if ctx.gravity != (0.0, 0.0):
            raise ConfigError(f"gravity = {list(ctx.gravity)}: the taylor_green scene needs "
                              "gravity = [0.0, 0.0]")
        L, U = o.length, o.velocity
        pos = lattice(0.0, 0.0, L, L, o.dx)
        if o.perturbation > 0:
            rng = np.random.default_rng(o.seed)
            pos = pos + rng.uniform(-1, 1, pos.shape) * o.perturbation * o.dx
        k = 2 * math.pi / L
        x, y = pos[:, 0], pos[:, 1]
        vel = np.column_stack([-U * np.cos(k * x) * np.sin(k * y),
                               U * np.sin(k * x) * np.cos(k * y)])
        rho = ctx.density(o.material)
        p = -0.25 * rho * U**2 * (np.cos(2 * k * x) + np.cos(2 * k * y))
        return SceneSetup(
            blocks=[Block(pos, "fluid", o.material, vel=vel, pressure=p)],
            domain=((-L, 2 * L), (-L, 2 * L)),
            dx=o.dx, velocity_scale=U, length_scale=L,
            periodic=((0.0, L), (0.0, L)),
            probes=[KineticEnergy("kinetic_energy", "m2 s-2", "mean (u^2 + v^2)/2", mean=True),
                    MaxSpeed("max_speed", "m s-1", "largest particle speed")],
            attrs={"length": L, "velocity": U},
        )
