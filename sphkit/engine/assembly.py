"""Turn a validated config into a Simulation: only the stages, terms and fields it needs.

Assembly reads each plugin's declared needs: an inviscid scene gets no viscous term and no
``mu`` field, a Newtonian scene no strain rate, a scene without bodies no body stage.
:func:`plan` reports the same decisions without allocating or compiling anything.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphkit.api.errors import ConfigError, did_you_mean
from sphkit.api.particles import BODY, FLUID, KIND_NAMES, WALL, ParticleSet
from sphkit.api.plugins import Needs, SceneContext, SceneSetup, Stage
from sphkit.api.state import Simulation
from sphkit.engine.config import Config
from sphkit.engine.registry import Registry, get_registry
from sphkit.sph.kernel_ops import kernel_ops
from sphkit.sph.neighbors import NeighborList

BASE_FIELDS = ("pos", "vel", "rho", "p", "m", "kind", "material", "id")


def scene_context(config: Config, registry: Registry | None = None) -> SceneContext:
    """What the scene is told: wall layers (from the boundary plugin), h/dx, materials."""
    kernel = config.kernel.cls
    boundary = config.boundary.cls
    layers = boundary.wall_layers(config.boundary.options,
                                  kernel.support * config.kernel.h_over_dx)
    return SceneContext(wall_layers=int(layers), h_over_dx=config.kernel.h_over_dx,
                        materials=config.material_names,
                        densities={m.name: m.density for m in config.materials},
                        gravity=config.gravity,
                        viscosities={m.name: m.rheology.cls.constant_viscosity(
                            m.rheology.options) for m in config.materials})


def build_scene(config: Config) -> SceneSetup:
    """Run the scene plugin and check that every material it uses is defined."""
    setup = config.scene.cls.build(config.scene.options, scene_context(config))
    known = config.material_names
    for block in setup.blocks:
        if block.kind == "fluid" and block.material not in known:
            raise ConfigError(
                f"scene {config.scene.name!r} uses material {block.material!r}, which no "
                f"[[materials]] table defines.{did_you_mean(block.material, known)} "
                f"Defined materials: {', '.join(known)}")
    if not any(b.kind == "fluid" and len(b.pos) for b in setup.blocks):
        raise ConfigError(f"scene {config.scene.name!r} produced no fluid particles; "
                          "check its dimensions against dx")
    return setup


def derive_needs(config: Config, setup: SceneSetup) -> Needs:
    """What this scene requires, from the plugins' declarations."""
    used = {b.material for b in setup.blocks if b.kind == "fluid" and len(b.pos)}
    mats = [m for m in config.materials if m.name in used]
    viscous = False
    strain = False
    for m in mats:
        const = m.rheology.cls.constant_viscosity(m.rheology.options)
        if const is None:
            viscous = strain = True
        elif const > 0.0:
            viscous = True
    return Needs(
        viscous=viscous,
        strain_rate=strain,
        multi_material=len(used) > 1,
        bodies=bool(config.bodies) or any(b.kind == "body" for b in setup.blocks),
        periodic=(setup.periodic[0] is not None, setup.periodic[1] is not None),
        walls=any(b.kind == "wall" and len(b.pos) for b in setup.blocks),
    )


@dataclass
class Plan:
    """The pipeline a config assembles to, as ``sphkit plan`` prints it."""

    config: Config
    needs: Needs
    stages: list[Stage]
    fields: tuple[str, ...]
    counts: dict[str, int]
    h: float
    dx: float

    def __str__(self) -> str:
        c = self.config
        lines = [
            f"scene {c.scene.name}: {sum(self.counts.values())} particles ("
            + ", ".join(f"{v} {k}" for k, v in self.counts.items()) + ")",
            f"scheme {c.scheme.name}, kernel {c.kernel.name} (h = {self.h:.6g} m = "
            f"{c.kernel.h_over_dx:g} dx), boundary {c.boundary.name}",
            "needs: " + ", ".join(f"{k}={v}" for k, v in vars(self.needs).items()),
            "stages per step:",
        ]
        for i, st in enumerate(self.stages, 1):
            terms = f" [{', '.join(st.terms)}]" if st.terms else ""
            note = f"  ({st.note})" if st.note else ""
            lines.append(f"  {i}. {st.name}{terms}{note}")
        lines.append("allocated fields: " + ", ".join(self.fields))
        return "\n".join(lines)


def plan(config: Config) -> Plan:
    """Decide stages and fields for a config; builds the scene geometry, nothing else."""
    setup = build_scene(config)
    needs = derive_needs(config, setup)
    scheme = config.scheme.cls
    stages = scheme.stages(config.scheme.options, needs)
    fields = list(BASE_FIELDS)
    if needs.viscous:
        fields.append("mu")
    if needs.strain_rate:
        fields += ["shear_rate", "grad_v"]
    fields += [f for f in scheme.fields(config.scheme.options, needs) if f not in fields]
    if any(b.wall_velocity is not None for b in setup.blocks):
        fields.append("wall_velocity")
    bfields = getattr(config.boundary.cls, "fields", ())
    fields += [f for f in bfields if f not in fields] if needs.walls else []
    counts = {name: 0 for name in KIND_NAMES}
    for b in setup.blocks:
        counts[b.kind] += len(b.pos)
    return Plan(config, needs, stages, tuple(fields), counts,
                h=config.kernel.h_over_dx * setup.dx, dx=setup.dx)


def _particles_from_blocks(config: Config, setup: SceneSetup) -> tuple[ParticleSet, dict]:
    names = config.material_names
    rho0 = np.array([m.density for m in config.materials])
    pos, kind, mat, vel, p, mat_label, dens, body = [], [], [], [], [], [], [], []
    wall_vel = []
    moving = any(b.wall_velocity is not None for b in setup.blocks)
    for i, b in enumerate(setup.blocks):
        n = len(b.pos)
        if moving:
            wall_vel.append(_wall_velocity(config, i, b))
        if n == 0:
            continue
        code = {"fluid": FLUID, "wall": WALL, "body": BODY}[b.kind]
        k = names.index(b.material) if b.kind == "fluid" else 0
        if b.kind == "body" and not (b.density and b.density > 0):
            raise ConfigError(f"scene {config.scene.name!r}: body block {b.body!r} needs a "
                              "density > 0 (kg/m^3)")
        dens.append(np.full(n, b.density if b.kind == "body" else rho0[k]))
        body.append(np.full(n, b.body if b.kind == "body" else "", dtype=object))
        pos.append(np.asarray(b.pos, dtype=float).reshape(n, 2))
        kind.append(np.full(n, code))
        mat.append(np.full(n, k))
        vel.append(np.zeros((n, 2)) if b.vel is None else np.asarray(b.vel, float))
        p.append(np.zeros(n) if b.pressure is None else np.asarray(b.pressure, float))
        mat_label.append(np.full(n, b.material if b.kind == "fluid" else b.kind, dtype=object))
    P = np.concatenate(pos)
    K = np.concatenate(kind)
    M = np.concatenate(mat)
    D = np.concatenate(dens)
    # walls and bodies take the fluid's reference density as their density variable
    ps = ParticleSet(P, K, M, D * setup.dx**2, rho0[M])
    ps.vel[:] = np.concatenate(vel)
    ps.p[:] = np.concatenate(p)
    if moving:
        ps.add_field("wall_velocity", (2,))[:] = np.concatenate(wall_vel)
    labels = {"material": np.concatenate(mat_label).astype(str),
              "kind": np.array(KIND_NAMES, dtype=object)[K].astype(str),
              "body": np.concatenate(body).astype(str)}
    return ps, labels


def _wall_velocity(config: Config, i: int, block) -> np.ndarray:
    """Block ``i``'s prescribed wall velocity as (n, 2) m/s (zeros if it sets none)."""
    n = len(block.pos)
    if block.wall_velocity is None:
        return np.zeros((n, 2))
    where = f"scene {config.scene.name!r}, block {i} ({block.kind})"
    if block.kind != "wall":
        raise ConfigError(
            f"{where}: wall_velocity is only for wall blocks (the velocity a wall's surface "
            f"imposes on the fluid while its particles stay in place); a {block.kind} block "
            "moves with its own vel")
    wv = np.asarray(block.wall_velocity, dtype=float)
    if wv.shape == (2,):
        wv = np.broadcast_to(wv, (n, 2))
    if wv.shape != (n, 2):
        raise ConfigError(
            f"{where}: wall_velocity must be one (u, v) pair in m/s for the block or an "
            f"({n}, 2) array, one per particle; got shape {np.shape(block.wall_velocity)}")
    if not np.all(np.isfinite(wv)):
        raise ConfigError(f"{where}: wall_velocity must be finite (m/s); got "
                          f"{wv[~np.isfinite(wv).all(axis=1)][0].tolist()}")
    return wv


def assemble(config: Config, registry: Registry | None = None) -> Simulation:
    """Build particles, neighbour list and plugin instances for a config (no stepping)."""
    registry = registry or get_registry()
    setup = build_scene(config)
    needs = derive_needs(config, setup)
    kernel = config.kernel.cls
    ops = kernel_ops(kernel)
    h = config.kernel.h_over_dx * setup.dx
    ps, labels = _particles_from_blocks(config, setup)
    cutoff = ops.support * h
    skin = config.run.neighbor_skin
    if skin is None:
        skin = config.scheme.cls.neighbor_skin
    nl = NeighborList(cutoff, skin * cutoff, setup.periodic)
    sim = Simulation(
        config=config, setup=setup, needs=needs, particles=ps, neighbors=nl, kernel=kernel,
        kops=ops, h=h, dx=setup.dx, gravity=np.array(config.gravity, dtype=float),
        rho0=np.array([m.density for m in config.materials]),
        material_names=config.material_names, initial_names=labels)
    scheme_cls = config.scheme.cls
    supported = scheme_cls.supported_boundaries
    if needs.walls and supported and config.boundary.name not in supported:
        raise ConfigError(
            f"boundary.name = {config.boundary.name!r}: scheme {scheme_cls.name!r} works with "
            f"the boundaries {', '.join(supported)}")
    nl.build(ps)
    if needs.viscous:
        from sphkit.sph.viscosity import ViscosityStage

        sim.viscosity = ViscosityStage(sim)
    if config.bodies:
        if not scheme_cls.supports_bodies:
            capable = [n for n in registry.names("scheme") if registry.get("scheme", n)
                       .supports_bodies]
            raise ConfigError(
                f"scheme.name = {config.scheme.name!r}: this scheme does not move rigid bodies "
                f"([[bodies]]); schemes that do: {', '.join(capable) or '(none)'}")
        if config.boundary.cls.wall_density != "extrapolated":
            raise ConfigError(
                f"boundary.name = {config.boundary.name!r}: rigid bodies need a boundary whose "
                "wall pressure is extrapolated from the fluid (e.g. dummy_particles)")
        from sphkit.engine.bodies import BodyStage

        sim.body_stage = BodyStage(sim, labels["body"])
    sim.boundary = config.boundary.cls(config.boundary.options, sim)
    sim.scheme = scheme_cls(config.scheme.options, sim)
    return sim
