"""Fixed layers of wall (dummy) particles whose pressure and velocity are extrapolated from
the fluid each step (Adami, Hu & Adams 2012), as in the reference paper's edge + dummy rows."""

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from sphkit.api.plugins import BODY_PARTICLES, WALL_EXTRAPOLATED, Boundary, Options
from sphkit_plugins.boundaries._loops import adami_loop, nearest_fluid_loop


class DummyOptions(Options):
    layers: int | None = Field(
        None, ge=1, le=8,
        description="rows of wall particles (default: enough to cover the kernel support)")
    slip: Literal["no_slip", "free_slip"] = Field(
        "no_slip", description="wall condition for the viscous terms")
    velocity: Literal["shepard", "linear"] = Field(
        "shepard", description="no-slip wall velocity: shepard: 2 v_wall - the Shepard "
        "average of the fluid (Adami et al. 2012); linear: the line through v_wall at the "
        "wall surface and that average at the fluid's kernel centroid, continued to the wall "
        "particle's depth (Morris et al. 1997), exact for a linear shear; the depth is the "
        "distance to the nearest fluid particle at the start minus dx / 2, so walls dry at "
        "the start keep shepard")
    phases: Literal["mixed", "nearest"] = Field(
        "mixed", description="which fluid a wall's pressure and velocity are extrapolated "
        "from: mixed, every fluid neighbour (Adami et al. 2012); nearest, only those of the "
        "material of the nearest fluid particle, for layers of several densities, where a "
        "wall beside air over water would otherwise continue the water's hydrostatic "
        "pressure into the air (docs/validation/two_fluids.md)")


class DummyParticles(Boundary):
    """Wall particles with p_w = (sum p_f W + g . sum rho_f r_wf W) / sum W and, for no-slip,
    v_w = 2 v_prescribed - (sum v_f W) / sum W, so the viscous terms see the wall's own
    velocity at its surface. v_prescribed is the particle's ``vel`` plus, where the scene
    gives one, its ``wall_velocity`` (a lid that slides while staying in place). Body
    particles are treated the same way, with their body's velocity (the acceleration term
    of Adami et al. is left out)."""

    name = "dummy_particles"
    description = "fixed wall layers, pressure and velocity extrapolated from the fluid"
    citation = "Adami, Hu & Adams (2012), J. Comput. Phys. 231:7057-7075"
    Options = DummyOptions
    #: the velocity (m/s) the viscous terms see at wall and body particles
    provides: ClassVar[tuple[str, ...]] = ("vel_wall",)
    capabilities: ClassVar[tuple[str, ...]] = (WALL_EXTRAPOLATED, BODY_PARTICLES)

    @classmethod
    def wall_layers(cls, options: DummyOptions, support_over_dx: float) -> int:
        return options.layers or max(1, math.ceil(support_over_dx - 1e-9))

    def __init__(self, options, sim):
        super().__init__(options, sim)
        if sim.needs.walls:  # what ``provides`` declares, allocated when there are walls
            sim.particles.add_field("vel_wall", (2,))
        linear = options.velocity == "linear" and options.slip == "no_slip"
        self._loop = adami_loop(sim.kernel, options.slip == "no_slip", linear,
                                options.phases == "nearest")
        ps = sim.particles
        self._depth = self._initial_depth(sim) if linear else np.zeros(1)
        # prescribed velocity: vel, or vel + wall_velocity where a scene sets one
        self._vpres = np.empty_like(ps.vel) if ps.has("wall_velocity") else None

    @staticmethod
    def _initial_depth(sim) -> np.ndarray:
        """Per particle, the depth (m) of a wall or body particle below the wall surface:
        the distance to its nearest fluid neighbour at the start minus dx / 2 (the surface
        lies half a spacing from the outer wall row); 0 (unknown) for fluid particles and
        for wall particles without a fluid neighbour at the start."""
        ps = sim.particles
        nb = sim.neighbors
        walls = ps.solids()
        depth = np.zeros(len(ps))
        near = np.empty(len(walls))
        nearest_fluid_loop()(walls, ps.pos, ps.kind, nb.start, nb.index, nb.px, nb.py, near)
        depth[walls] = np.where(near > 0.0, near - 0.5 * sim.dx, 0.0)
        return depth

    def update(self) -> None:
        sim = self.sim
        ps = sim.particles
        walls = ps.solids()  # wall and body particles
        if len(walls) == 0:
            return
        nb = sim.neighbors
        vpres = ps.vel
        if self._vpres is not None:
            vpres = np.add(ps.vel, ps.wall_velocity, out=self._vpres)
        self._loop(walls, ps.pos, ps.vel, vpres, ps.rho, ps.p, ps.kind, ps.material, nb.start,
                   nb.index, sim.h, nb.px, nb.py, sim.gravity[0], sim.gravity[1], ps.vel_wall,
                   self._depth)
