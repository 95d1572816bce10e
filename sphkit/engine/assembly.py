"""Turn a validated config into a Simulation: only the stages, terms and fields it needs.

Assembly reads each plugin's declarations: an inviscid scene gets no viscous term and no
``mu`` field; a scene whose used materials all have a constant viscosity (Newtonian, or a
rheology at a Newtonian limit) no strain rate; a scene without bodies no body stage. Before
anything is allocated, :func:`check_contract` matches the scheme's (and the body stage's)
:class:`~sphkit.api.plugins.Requirement` s against what the boundary and the bodies declare.
:func:`plan` reports the same decisions, from the same declarations the scheme builds its
step from (:meth:`~sphkit.api.plugins.Scheme.stages`), without allocating or compiling
anything.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sphkit.api.errors import ConfigError, did_you_mean
from sphkit.api.particles import BODY, FLUID, KIND_NAMES, WALL, ParticleSet
from sphkit.api.plugins import (
    BODY_PARTICLES,
    MaterialNeeds,
    Needs,
    Plugin,
    Requirement,
    SceneContext,
    SceneSetup,
    Stage,
)
from sphkit.api.state import Simulation
from sphkit.engine.config import Config
from sphkit.engine.registry import Registry, get_registry
from sphkit.sph.kernel_ops import kernel_ops
from sphkit.sph.neighbors import NeighborList

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.engine.limits import Assessment

BASE_FIELDS = ("pos", "vel", "rho", "p", "m", "kind", "material", "id")
#: fields of the engine's stages: the viscosity stage's and the body stage's
VISCOUS_FIELDS = ("mu",)
STRAIN_RATE_FIELDS = ("shear_rate", "grad_v")
BODY_STAGE_FIELDS = ("body",)
#: what the body stage needs of the boundary: body particles' pressure and viscous velocity
BODY_STAGE_REQUIRES = (Requirement(
    "boundary", capability=(BODY_PARTICLES,),
    purpose="rigid bodies ([[bodies]]): the pressure and viscous velocity of body particles, "
            "extrapolated from the fluid like a wall's"),)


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
    """Run the scene plugin and check that every material it uses is defined; the config's
    ``[[probes]]`` are checked against the scene and appended to its probes."""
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
    if config.probes:  # [[probes]]: checked against the scene, recorded like its probes
        from sphkit.engine.probes import config_probes

        fields = fields_of(config, derive_needs(config, setup))
        setup.probes = [*setup.probes, *config_probes(config, setup, fields)]
    return setup


def material_needs(config: Config, setup: SceneSetup) -> tuple[MaterialNeeds, ...]:
    """Per ``[[materials]]`` entry: its rheology, whether the scene has particles of it and
    its constant viscosity (Pa s) or None (it needs the strain rate)."""
    used = {b.material for b in setup.blocks if b.kind == "fluid" and len(b.pos)}
    return tuple(
        MaterialNeeds(name=m.name, rheology=m.rheology.name, used=m.name in used,
                      constant_mu=m.rheology.cls.constant_viscosity(m.rheology.options))
        for m in config.materials)


def derive_needs(config: Config, setup: SceneSetup) -> Needs:
    """What this scene requires, from the plugins' declarations: a material the scene does
    not use, or one at a constant viscosity, asks for no strain rate."""
    mats = material_needs(config, setup)
    used = [m for m in mats if m.used]
    return Needs(
        viscous=any(m.constant_mu is None or m.constant_mu > 0.0 for m in used),
        strain_rate=any(m.needs_strain_rate for m in used),
        multi_material=len(used) > 1,
        bodies=bool(config.bodies) or any(b.kind == "body" for b in setup.blocks),
        periodic=(setup.periodic[0] is not None, setup.periodic[1] is not None),
        walls=any(b.kind == "wall" and len(b.pos) for b in setup.blocks),
        moving_bodies=bool(config.bodies),
        sliding_walls=any(b.wall_velocity is not None for b in setup.blocks),
        materials=mats,
    )


def requirements(config: Config, needs: Needs) -> tuple[Requirement, ...]:
    """The scheme's requirements for this scene, and the body stage's when it runs."""
    reqs = tuple(config.scheme.cls.requires(config.scheme.options, needs))
    if needs.moving_bodies:
        reqs += BODY_STAGE_REQUIRES
    return reqs


def _providers(req: Requirement, config: Config) -> list[tuple[str, type[Plugin]]]:
    if req.provider == "boundary":
        return [(f"boundary {config.boundary.name!r}", config.boundary.cls)]
    return [(f"body {b.name!r} (bodies.{k})", b.cls) for k, b in enumerate(config.bodies)]


def _declared(cls: type[Plugin], req: Requirement) -> str:
    items = getattr(cls, "provides", ()) if req.field else getattr(cls, "capabilities", ())
    what = "provides" if req.field else "declares the capabilities"
    return f"{what}: {', '.join(repr(i) for i in items) or '(none)'}"


def check_contract(config: Config, needs: Needs, registry: Registry | None = None) -> None:
    """Refuse a run whose plugins do not declare what the scheme (or the body stage)
    requires, naming what is missing, what the plugin provides and which plugins would do;
    also a config with ``[[bodies]]`` for a scheme that does not move them. Called before
    anything is allocated."""
    scheme = config.scheme.cls
    if config.bodies and not scheme.supports_bodies:
        reg = registry or get_registry()
        capable = [n for n in reg.names("scheme") if reg.get("scheme", n).supports_bodies]
        raise ConfigError(
            f"scheme.name = {config.scheme.name!r}: this scheme does not move rigid bodies "
            f"([[bodies]]); schemes that do: {', '.join(capable) or '(none)'}")
    for req in requirements(config, needs):
        if req.optional:
            continue
        for label, cls in _providers(req, config):
            if req.met_by(cls):
                continue
            reg = registry or get_registry()
            kind = req.provider
            would = [n for n in reg.names(kind) if req.met_by(reg.get(kind, n))]
            who = (f"scheme {config.scheme.name!r}" if req not in BODY_STAGE_REQUIRES
                   else "the body stage")
            msg = (f"{kind}.name = {cls.name!r}: {who} needs {req.describe()} from the "
                   f"{kind}")
            if req.purpose:
                msg += f" ({req.purpose})"
            msg += f"; {label} {_declared(cls, req)}."
            if req.why:
                msg += f" {req.why}"
            msg += f" {kind.capitalize()} plugins that do: {', '.join(would) or '(none)'}."
            raise ConfigError(msg)


def compatible(config: Config, kind: str, registry: Registry | None = None) -> list[str]:
    """Registered boundary (``kind="boundary"``) or body plugins that meet every
    non-optional requirement of this config's scheme and body stage (its scene included)."""
    reg = registry or get_registry()
    needs = derive_needs(config, build_scene(config))
    reqs = [r for r in requirements(config, needs) if r.provider == kind and not r.optional]
    return [n for n in reg.names(kind) if all(r.met_by(reg.get(kind, n)) for r in reqs)]


def fields_of(config: Config, needs: Needs) -> tuple[str, ...]:
    """Every per-particle field a run of this config allocates, in the plan's order: the base
    set, the viscosity stage's, the scheme's, the boundary's (with walls), the body
    stage's."""
    fields = list(BASE_FIELDS)
    if needs.viscous:
        fields += VISCOUS_FIELDS
    if needs.strain_rate:
        fields += STRAIN_RATE_FIELDS
    extra = list(config.scheme.cls.fields(config.scheme.options, needs))
    if needs.sliding_walls:
        extra.append("wall_velocity")
    if needs.walls:
        extra += config.boundary.cls.provides
    if needs.moving_bodies:
        extra += BODY_STAGE_FIELDS
    fields += [f for f in extra if f not in fields]
    return tuple(dict.fromkeys(fields))


@dataclass
class Plan:
    """The pipeline a config assembles to, as ``sphkit plan`` prints it: ``stages`` is the
    list the scheme's step runs (:meth:`~sphkit.api.plugins.Scheme.stages` for these needs),
    ``fields`` every per-particle field a run allocates."""

    config: Config
    needs: Needs
    stages: list[Stage]
    fields: tuple[str, ...]
    counts: dict[str, int]
    h: float
    dx: float
    requirements: tuple[Requirement, ...] = ()
    #: time-step limits, sound speed, speed bound, viscosities, schedule and cost estimates
    #: at the start (:func:`sphkit.engine.limits.assess`); None if not asked for
    limits: Assessment | None = None

    def __str__(self) -> str:
        c = self.config
        lines = [
            f"scene {c.scene.name}: {sum(self.counts.values())} particles ("
            + ", ".join(f"{v} {k}" for k, v in self.counts.items()) + ")",
            f"scheme {c.scheme.name}, kernel {c.kernel.name} (h = {self.h:.6g} m = "
            f"{c.kernel.h_over_dx:g} dx), boundary {c.boundary.name}",
            "materials:",
        ]
        for m in self.needs.materials:
            if not m.used:
                what = "no particles in this scene: not computed"
            elif m.constant_mu is None:
                what = "shear-rate dependent (needs the strain rate)"
            else:
                what = f"constant viscosity mu = {m.constant_mu:.6g} Pa s"
            lines.append(f"  {m.name}: {m.rheology}, {what}")
        for b in c.bodies:
            caps = ", ".join(getattr(b.cls, "capabilities", ())) or "prescribed motion"
            lines.append(f"body {b.options.body}: {b.name} ({caps})")
        lines.append("needs: " + ", ".join(
            f"{k}={v}" for k, v in vars(self.needs).items() if k != "materials"))
        if self.requirements:
            lines.append("contract:")
        for req in self.requirements:
            for label, cls in _providers(req, c):
                if req.met_by(cls):
                    what = (f"provides {req.field!r}" if req.field else "has " + next(
                        repr(x) for x in req.capability if x in cls.capabilities))
                else:  # only an optional requirement is unmet after check_contract
                    what = f"does not provide {req.field!r}: {req.fallback!r} is read instead"
                why = f" ({req.purpose})" if req.purpose else ""
                lines.append(f"  {label} {what}{why}")
        lines.append("stages per step:")
        for i, st in enumerate(self.stages, 1):
            terms = f" [{', '.join(st.terms)}]" if st.terms else ""
            note = f"  ({st.note})" if st.note else ""
            lines.append(f"  {i}. {st.name}{terms}{note}")
        lines.append("allocated fields: " + ", ".join(self.fields))
        if self.limits is not None:
            lines += self.limits.lines()
        return "\n".join(lines)


def plan(config: Config, registry: Registry | None = None, limits: bool = True) -> Plan:
    """Decide stages and fields for a config; the contract is checked as :func:`assemble`
    checks it. With ``limits`` (the default, what ``sphkit plan`` prints) the simulation is
    assembled and the scheme initialised (its first force evaluation, no step) to state the
    time-step limits of the first step, the sound speed, the speed bound, the viscosities
    and the run's cost (:func:`sphkit.engine.limits.assess`); the guards a run applies
    (:func:`sphkit.engine.limits.check`) raise here too. Without it only the scene geometry
    is built."""
    assessment = None
    if limits:
        from sphkit.engine.limits import assess, check

        sim = assemble(config, registry)
        sim.scheme.initialise()
        assessment = assess(sim)
        check(assessment, sim)
        setup, needs = sim.setup, sim.needs
    else:
        setup = build_scene(config)
        needs = derive_needs(config, setup)
        check_contract(config, needs, registry)
    stages = list(config.scheme.cls.stages(config.scheme.options, needs))
    counts = {name: 0 for name in KIND_NAMES}
    for b in setup.blocks:
        counts[b.kind] += len(b.pos)
    return Plan(config, needs, stages, fields_of(config, needs), counts,
                h=config.kernel.h_over_dx * setup.dx, dx=setup.dx,
                requirements=requirements(config, needs), limits=assessment)


def plan_of(sim: Simulation) -> Plan:
    """The plan of an assembled simulation (what :func:`plan` prints without limits),
    from its own scene and needs: nothing is built again."""
    config, needs = sim.config, sim.needs
    counts = {name: 0 for name in KIND_NAMES}
    for b in sim.setup.blocks:
        counts[b.kind] += len(b.pos)
    return Plan(config, needs, list(sim.scheme.pipeline), fields_of(config, needs), counts,
                h=sim.h, dx=sim.dx, requirements=requirements(config, needs))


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
    setup = build_scene(config)
    needs = derive_needs(config, setup)
    check_contract(config, needs, registry)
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
    nl.build(ps)
    if needs.viscous:
        from sphkit.sph.viscosity import ViscosityStage

        sim.viscosity = ViscosityStage(sim)
    if needs.moving_bodies:
        from sphkit.engine.bodies import BodyStage

        sim.body_stage = BodyStage(sim, labels["body"])
    sim.boundary = config.boundary.cls(config.boundary.options, sim)
    sim.scheme = scheme_cls(config.scheme.options, sim)
    if config.probes:  # the body stage adds probes of its own: a [[probes]] name may clash
        from sphkit.engine.probes import check_unique_names

        check_unique_names(setup.probes, [p.variable for p in config.probes])
    return sim
