"""The declared data contract: what a plan says is what a run computes and allocates, a
missing field or capability is refused before anything is allocated, and a material that
the scene does not use or whose viscosity is constant costs no strain rate."""

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.api.plugins import (
    BODY_PARTICLES,
    WALL_CONTINUITY,
    WALL_EXTRAPOLATED,
    Boundary,
    Requirement,
)
from sphkit.engine import assembly
from sphkit.engine.assembly import assemble, plan
from sphkit.engine.config import load_config, validate_config
from sphkit.engine.registry import build_registry, distribution_registry
from sphkit.testing import RATES
from sphkit_plugins.boundaries.dummy_particles import DummyParticles
from sphkit_plugins.rheology.bingham import Bingham
from sphkit_plugins.rheology.carreau_yasuda import CarreauYasuda
from sphkit_plugins.rheology.cross import Cross
from sphkit_plugins.rheology.herschel_bulkley import HerschelBulkley
from sphkit_plugins.rheology.newtonian import Newtonian
from sphkit_plugins.rheology.power_law import PowerLaw

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SIMULATIONS = sorted(p for p in EXAMPLES.glob("*.toml")
                     if "base" not in tomllib.loads(p.read_text()))
CY_PARAMS = {"mu_0": 135.0, "mu_inf": 5.0, "lambda": 0.036, "n": 0.9}
CARREAU = {"model": "carreau_yasuda", **CY_PARAMS}
WATER = {"name": "water", "density": 1000.0,
         "rheology": {"model": "newtonian", "mu": 1.0e-3}}

# every example as written, then variants covering the other scheme on each kind of scene,
# the other boundary, the other integrator, shifting, and the strain-rate decisions
CASES = [(p.stem, p.name, {}) for p in SIMULATIONS] + [
    ("landslide_isph", "landslide.toml",
     {"scheme": {"name": "isph_three_step", "artificial_viscosity": 0.05},
      "scene.dx": 0.04}),
    ("heinrich_isph", "heinrich.toml", {"scheme": {"name": "isph_three_step"},
                                        "scene.dx": 0.04}),
    ("taylor_green_isph", "taylor_green.toml", {"scheme": {"name": "isph_three_step"}}),
    ("dam_break_isph_summation_ppe_walls", "dam_break_isph.toml",
     {"scheme.density": "summation", "scheme.wall_pressure": "ppe", "scene.dx": 0.0146}),
    ("tank_dynamic_walls", "hydrostatic_tank.toml", {"boundary.name": "dynamic"}),
    ("dam_break_symplectic_shifting", "dam_break.toml",
     {"scheme.integrator": "symplectic", "scheme.shifting": 2.0, "scene.dx": 0.0146}),
    ("tank_unused_carreau", "hydrostatic_tank.toml",
     {"materials": [WATER, {"name": "mud", "density": 1500.0, "rheology": CARREAU}]}),
    ("tank_carreau_lambda_zero", "hydrostatic_tank_carreau.toml",
     {"materials.sand.rheology.lambda": 0.0}),
    ("tank_carreau_lambda_zero_isph_unused", "hydrostatic_tank_carreau.toml",
     {"materials": [{"name": "sand", "density": 800.0,
                     "rheology": {**CARREAU, "n": 1.0}},
                    {"name": "mud", "density": 1500.0, "rheology": CARREAU}]}),
]
# the geometry scene has no example file: a dam break made of its primitives (inviscid)
GEOMETRY = {
    "run": {"end_time": 0.1, "output_interval": 0.05, "progress": False},
    "scene": {"name": "geometry", "dx": 0.02,
              "fluids": [{"shape": "rectangle", "x0": 0, "y0": 0, "x1": 0.2, "y1": 0.4,
                          "material": "water"}],
              "walls": [{"shape": "box", "x0": 0, "y0": 0, "x1": 1.0, "y1": 0.6}]},
    "materials": [{"name": "water", "density": 1000.0}],
}
CASES += [("geometry_inviscid", GEOMETRY, {}),
          ("geometry_inviscid_isph", GEOMETRY, {"scheme": {"name": "isph_three_step"}})]
STEPS = 3


def case_config(source, over):
    if isinstance(source, dict):
        return validate_config({**source, **over})
    return load_config(EXAMPLES / source, overrides={**over, "run.progress": False})


def traced_run(cfg, steps=STEPS):
    """Assemble, initialise and take ``steps`` steps, recording the stages each step runs
    and counting the strain-rate loop's calls (the instrument is the loop itself, not the
    scheme's own report)."""
    sim = assemble(cfg)
    calls = {"strain_rate": 0}
    visc = sim.viscosity
    if visc is not None and hasattr(visc, "_gradient"):
        loop = visc._gradient

        def counted(*args):
            calls["strain_rate"] += 1
            return loop(*args)

        visc._gradient = counted
    scheme = sim.scheme
    scheme.initialise()
    per_step = []
    for _ in range(steps):
        scheme.trace = []
        dt = scheme.time_step()
        scheme.step(dt)
        sim.t += dt
        sim.step += 1
        per_step.append(list(scheme.trace))
    return sim, per_step, calls


def test_every_builtin_scene_is_covered():
    scenes = {case_config(f, {}).scene.name for _, f, _ in CASES}
    assert set(distribution_registry("sphkit").names("scene")) <= scenes


@pytest.mark.parametrize(("label", "file", "over"), CASES, ids=[c[0] for c in CASES])
def test_plan_is_what_a_run_computes_and_allocates(label, file, over):
    cfg = case_config(file, over)
    p = plan(cfg)
    assert len(set(p.fields)) == len(p.fields), p.fields
    sim, per_step, calls = traced_run(cfg)
    # fields: exactly the plan's, after assembly and a few steps
    assert set(sim.particles.fields) == set(p.fields), (
        f"run allocates {sorted(set(sim.particles.fields) - set(p.fields))} beyond the plan, "
        f"plan lists {sorted(set(p.fields) - set(sim.particles.fields))} never allocated")
    # stages: every step runs exactly the plan's stages, each at least once
    planned = [st.name for st in p.stages]
    assert len(set(planned)) == len(planned)
    assert [st.name for st in sim.scheme.pipeline] == planned  # the step's own list
    for names in per_step:
        assert set(names) == set(planned), (names, planned)
    # no hidden strain-rate stage: the velocity-gradient loop runs iff the plan says so
    strain = "strain rate and viscosity" in planned
    assert strain == p.needs.strain_rate
    if strain:
        assert calls["strain_rate"] >= STEPS
    else:
        assert calls["strain_rate"] == 0
        assert not sim.particles.has("shear_rate")
    text = str(p)
    for m in cfg.materials:  # the plan names each material's rheology
        assert f"  {m.name}: {m.rheology.name}, " in text


def test_unused_and_constant_materials_skip_the_strain_rate():
    unused = plan(load_config(EXAMPLES / "hydrostatic_tank.toml", overrides={
        "materials": [WATER, {"name": "mud", "density": 1500.0, "rheology": CARREAU}]}))
    assert not unused.needs.strain_rate and "shear_rate" not in unused.fields
    assert "mud: carreau_yasuda, no particles in this scene" in str(unused)
    limit = plan(load_config(EXAMPLES / "hydrostatic_tank_carreau.toml",
                             overrides={"materials.sand.rheology.lambda": 0.0}))
    assert not limit.needs.strain_rate and limit.needs.viscous
    assert "sand: carreau_yasuda, constant viscosity mu = 135 Pa s" in str(limit)
    used = plan(load_config(EXAMPLES / "hydrostatic_tank_carreau.toml"))
    assert used.needs.strain_rate and {"shear_rate", "grad_v"} <= set(used.fields)
    assert "sand: carreau_yasuda, shear-rate dependent" in str(used)


class _AlwaysVariable(CarreauYasuda):
    """Carreau-Yasuda that never reports its Newtonian limit: the strain-rate path."""

    name = "carreau_yasuda_variable"

    @classmethod
    def constant_viscosity(cls, params):
        return None


def test_skipping_the_strain_rate_changes_no_result():
    """At lambda = 0 the strain-rate path (a model that does not report the limit) and the
    constant path give bit-identical states: the skip saves work, not accuracy."""
    reg = build_registry()
    reg.add(_AlwaysVariable)
    states = {}
    for model in ("carreau_yasuda", "carreau_yasuda_variable"):
        cfg = load_config(EXAMPLES / "hydrostatic_tank_carreau.toml", registry=reg,
                          overrides={"materials.sand.rheology.model": model,
                                     "materials.sand.rheology.lambda": 0.0,
                                     "scene.dx": 0.05})
        sim, _, calls = traced_run(cfg, steps=3)
        assert (calls["strain_rate"] > 0) == (model == "carreau_yasuda_variable")
        order = np.argsort(sim.particles.id)
        states[model] = {k: sim.particles.fields[k][order].copy()
                         for k in ("pos", "vel", "p", "rho", "mu")}
    for k, v in states["carreau_yasuda"].items():
        np.testing.assert_array_equal(v, states["carreau_yasuda_variable"][k], err_msg=k)


# (model, parameters at a constant limit, the constant); each must hold at every rate
LIMITS = [
    (Newtonian, {"mu": 0.25}, 0.25),
    (CarreauYasuda, {**CY_PARAMS, "lambda": 0.0}, 135.0),
    (CarreauYasuda, {**CY_PARAMS, "n": 1.0}, 135.0),
    (CarreauYasuda, {**CY_PARAMS, "mu_inf": 135.0}, 135.0),
    (Cross, {"mu_0": 135.0, "mu_inf": 5.0, "K": 0.0, "m": 0.9}, 135.0),
    (Cross, {"mu_0": 7.0, "mu_inf": 7.0, "K": 0.036, "m": 0.9}, 7.0),
    (PowerLaw, {"K": 3.0, "n": 1.0}, 3.0),
    (PowerLaw, {"K": 3.0, "n": 1.0, "mu_max": 2.0}, 2.0),  # clipped by the cap
    (Bingham, {"mu_p": 2.0, "tau_y": 0.0, "m": 100.0}, 2.0),
    (Bingham, {"mu_p": 2.0, "tau_y": 0.0, "regularisation": "bi_viscosity", "gamma_c": 3.0},
     2.0),
    (HerschelBulkley, {"tau_y": 0.0, "K": 3.0, "n": 1.0, "m": 100.0}, 3.0),
    (HerschelBulkley, {"tau_y": 0.0, "K": 3.0, "n": 1.0, "m": 100.0, "mu_max": 2.5}, 2.5),
]
# near, but not at, each limit: the viscosity varies, so no constant may be reported
NOT_LIMITS = [
    (CarreauYasuda, {**CY_PARAMS, "lambda": 1e-3}),
    (CarreauYasuda, {**CY_PARAMS, "n": 0.999}),
    (Cross, {"mu_0": 135.0, "mu_inf": 5.0, "K": 1e-3, "m": 0.9}),
    (PowerLaw, {"K": 3.0, "n": 1.001}),
    (Bingham, {"mu_p": 2.0, "tau_y": 1e-3, "m": 100.0}),
    (HerschelBulkley, {"tau_y": 0.0, "K": 3.0, "n": 0.999, "m": 100.0}),
    (HerschelBulkley, {"tau_y": 1e-3, "K": 3.0, "n": 1.0, "m": 100.0}),
]


@pytest.mark.parametrize(("cls", "params", "mu"), LIMITS,
                         ids=[f"{c.name}-{i}" for i, (c, _, _) in enumerate(LIMITS)])
def test_constant_viscosity_limits(cls, params, mu):
    p = cls.Options.model_validate(params)
    assert cls.constant_viscosity(p) == mu
    # exactly what viscosity() gives at every rate, 0 to 1e12 1/s (so skipping the strain
    # rate reproduces the rate-dependent path bit for bit)
    np.testing.assert_array_equal(cls.viscosity(np.asarray(RATES), p), mu)


@pytest.mark.parametrize(("cls", "params"), NOT_LIMITS,
                         ids=[f"{c.name}-{i}" for i, (c, _) in enumerate(NOT_LIMITS)])
def test_no_constant_away_from_the_limits(cls, params):
    p = cls.Options.model_validate(params)
    assert cls.constant_viscosity(p) is None
    assert np.ptp(cls.viscosity(np.asarray(RATES), p)) > 0


@pytest.mark.parametrize("name", distribution_registry("sphkit").names("rheology"))
def test_registered_constant_viscosity_is_consistent(name):
    """For every built-in at its example parameters: a reported constant equals mu at
    every rate."""
    cls = distribution_registry("sphkit").get("rheology", name)
    p = cls.Options.model_validate(cls.example_params)
    const = cls.constant_viscosity(p)
    if const is not None:
        np.testing.assert_array_equal(cls.viscosity(np.asarray(RATES), p), const)


# -- the contract is checked before anything is allocated -----------------------------------
class BareWalls(Boundary):
    """Walls with no declared capability and no fields."""

    name = "bare_walls"
    description = "test boundary declaring nothing"
    citation = "test"

    @classmethod
    def wall_layers(cls, options, support_over_dx):
        return 3


class ExtrapolatedNoVelocity(BareWalls):
    """Extrapolated wall pressure, but no wall-velocity field."""

    name = "extrapolated_no_velocity"
    capabilities = (WALL_EXTRAPOLATED,)


@pytest.fixture
def registry():
    reg = build_registry()
    reg.add(BareWalls)
    reg.add(ExtrapolatedNoVelocity)
    return reg


def _refused_before_allocation(monkeypatch, cfg, registry):
    def no_allocation(*args, **kwargs):
        raise AssertionError("particles were allocated before the contract was checked")

    monkeypatch.setattr(assembly, "_particles_from_blocks", no_allocation)
    with pytest.raises(ConfigError) as plan_err:
        plan(cfg, registry=registry)
    with pytest.raises(ConfigError) as run_err:
        assemble(cfg, registry=registry)
    assert str(plan_err.value) == str(run_err.value)
    return str(run_err.value)


def test_missing_field_is_named(monkeypatch, registry):
    cfg = load_config(EXAMPLES / "dam_break_isph.toml", registry=registry,
                      overrides={"boundary": {"name": "extrapolated_no_velocity"}})
    msg = _refused_before_allocation(monkeypatch, cfg, registry)
    assert ("scheme 'isph_three_step' needs field 'vel_wall' from the boundary" in msg)
    assert "boundary 'extrapolated_no_velocity' provides: (none)" in msg
    assert "Boundary plugins that do: dummy_particles, dynamic." in msg


def test_missing_capability_is_named(monkeypatch, registry):
    cfg = load_config(EXAMPLES / "dam_break.toml", registry=registry,
                      overrides={"boundary": {"name": "bare_walls"}})
    msg = _refused_before_allocation(monkeypatch, cfg, registry)
    assert (f"scheme 'wcsph' needs capability '{WALL_EXTRAPOLATED}' or "
            f"'{WALL_CONTINUITY}' from the boundary") in msg
    assert "boundary 'bare_walls' declares the capabilities: (none)" in msg
    # a boundary qualifies by what it declares, never by its name
    assert ("Boundary plugins that do: dummy_particles, dynamic, extrapolated_no_velocity."
            in msg)
    # isph: only extrapolated walls, with the reason a continuity wall is refused
    cfg = load_config(EXAMPLES / "dam_break_isph.toml", registry=registry,
                      overrides={"boundary": {"name": "dynamic"}})
    msg = _refused_before_allocation(monkeypatch, cfg, registry)
    assert f"needs capability '{WALL_EXTRAPOLATED}' from the boundary" in msg
    assert f"boundary 'dynamic' declares the capabilities: '{WALL_CONTINUITY}'" in msg
    assert "equation of state" in msg


def test_body_stage_requires_body_particles(monkeypatch):
    cfg = load_config(EXAMPLES / "heinrich.toml", overrides={"boundary.name": "dynamic"})
    msg = _refused_before_allocation(monkeypatch, cfg, None)
    assert f"the body stage needs capability '{BODY_PARTICLES}' from the boundary" in msg


class ContinuityNoVelocity(BareWalls):
    """Continuity walls, and no wall-velocity field."""

    name = "continuity_no_velocity"
    capabilities = (WALL_CONTINUITY,)


def test_optional_field_falls_back_as_declared(registry):
    """wcsph reads the boundary's vel_wall if it provides one, else the walls' own
    velocity; the plan says which."""
    registry.add(ContinuityNoVelocity)
    bare = plan(load_config(EXAMPLES / "hydrostatic_tank.toml", registry=registry,
                            overrides={"boundary.name": "continuity_no_velocity"}),
                registry=registry)
    assert ("boundary 'continuity_no_velocity' does not provide 'vel_wall': 'vel' is read "
            "instead") in str(bare)
    assert "vel_wall" not in bare.fields
    dummy = plan(load_config(EXAMPLES / "hydrostatic_tank.toml"))
    assert "boundary 'dummy_particles' provides 'vel_wall'" in str(dummy)


def test_no_walls_no_wall_requirements():
    p = plan(load_config(EXAMPLES / "taylor_green.toml"))
    assert p.requirements == () and "vel_wall" not in p.fields and "contract:" not in str(p)


def test_unplanned_stage_is_an_error():
    sim = assemble(load_config(EXAMPLES / "taylor_green.toml", overrides={"scene.dx": 0.1}))
    sim.scheme.ran("wall update")  # not tracing: nothing recorded, nothing checked
    sim.scheme.trace = []
    with pytest.raises(RuntimeError, match="ran stage 'wall update', which its plan omits"):
        sim.scheme.ran("wall update")


def test_requirement_is_a_field_or_capabilities():
    with pytest.raises(ValueError, match="field or capabilities"):
        Requirement("boundary")
    with pytest.raises(ValueError, match="field or capabilities"):
        Requirement("boundary", field="vel_wall", capability=(WALL_EXTRAPOLATED,))
    assert Requirement("boundary", field="vel_wall").met_by(DummyParticles)
    assert not Requirement("boundary", capability=(WALL_CONTINUITY,)).met_by(DummyParticles)


def test_no_plugin_tests_another_plugins_name():
    """Plugins decide from declarations, never from the names in the config."""
    pattern = re.compile(r"config\.(boundary|scheme|kernel|scene)\.name|supported_boundaries|"
                         r"\.name\s*==\s*['\"]")
    offenders = [f"{p.relative_to(ROOT)}:{i}" for p in (ROOT / "plugins").rglob("*.py")
                 for i, line in enumerate(p.read_text().splitlines(), 1)
                 if pattern.search(line)]
    assert not offenders, offenders


def test_compatible_boundaries_come_from_declarations(registry):
    tank = EXAMPLES / "hydrostatic_tank.toml"
    assert assembly.compatible(sphkit.load_config(tank), "boundary", registry) == [
        "dummy_particles", "dynamic", "extrapolated_no_velocity"]
    isph = sphkit.load_config(tank, overrides={"scheme": {"name": "isph_three_step"}})
    assert assembly.compatible(isph, "boundary", registry) == ["dummy_particles"]
