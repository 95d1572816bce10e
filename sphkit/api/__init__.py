"""The plugin contract: everything a plugin author needs, and nothing else.

Base classes per plugin kind (:mod:`sphkit.api.plugins`), the particle state a scheme steps
(:mod:`sphkit.api.particles`), the simulation object a plugin is handed
(:mod:`sphkit.api.state`), probes (:mod:`sphkit.api.probes`), the error hierarchy
(:mod:`sphkit.api.errors`) and the one registration hook (:mod:`sphkit.api.hooks`). This
layer imports numpy, pydantic and pluggy only, never the engine, numba, scipy, xarray or
netCDF4, so ``import sphkit.api`` is quick and a plugin's tests start in a blink.
"""

from sphkit.api.errors import (
    ConfigError,
    InstabilityError,
    PluginError,
    SolverError,
    SphkitError,
)
from sphkit.api.hooks import hookimpl
from sphkit.api.particles import BODY, FLUID, WALL, ParticleSet
from sphkit.api.plugins import (
    BODY_PARTICLES,
    KINDS,
    VISCOSITY_STAGE,
    WALL_CONTINUITY,
    WALL_EXTRAPOLATED,
    WALL_STAGE,
    WALL_VELOCITY,
    Block,
    Body,
    Boundary,
    CaseInfo,
    Kernel,
    MaterialNeeds,
    Needs,
    NoOptions,
    Options,
    Plugin,
    Requirement,
    Restartable,
    Rheology,
    Scene,
    SceneContext,
    SceneSetup,
    Scheme,
    ShearRateOptions,
    Stage,
    Transform,
    explicit_stages,
    model_rate,
    wall_requirements,
)
from sphkit.api.probes import PROBE_FIELDS, Probe, ProbeContext, ProbePlugin, Snapshot
from sphkit.api.state import Simulation

__all__ = [
    "BODY", "BODY_PARTICLES", "FLUID", "KINDS", "PROBE_FIELDS", "ProbeContext", "ProbePlugin",
    "Snapshot", "WALL", "WALL_CONTINUITY", "WALL_EXTRAPOLATED", "WALL_STAGE", "WALL_VELOCITY",
    "VISCOSITY_STAGE", "Block", "Body", "Boundary", "CaseInfo", "ConfigError", "InstabilityError",
    "Kernel", "MaterialNeeds", "Needs", "NoOptions", "Options", "ParticleSet", "Plugin",
    "PluginError", "Probe", "Requirement", "Restartable", "Rheology", "Scene", "SceneContext",
    "SceneSetup", "Scheme", "ShearRateOptions", "Simulation", "SolverError", "SphkitError",
    "Stage", "Transform", "explicit_stages", "hookimpl", "model_rate", "wall_requirements",
]
