"""Every kit of sphkit.testing on every registered plugin of its kind, and the deliberate bugs
each kit must catch: a scheme with a flipped pressure-gradient sign, and four scene bugs (a lid
overlapping the fluid, a wrong periodic length, a lid outside the domain, duplicated
particles)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sphkit.api.plugins import Block, Scheme
from sphkit.engine.registry import get_registry
from sphkit.testing import body_checks, boundary_checks, scene_checks, scheme_checks

REG = get_registry()

# -- what the built-ins need beyond their defaults (coarse, so the kits stay fast) -----------
#: scene options and config tables per built-in scene
SCENE_CASES: dict[str, tuple[dict, dict]] = {
    "taylor_green": ({"dx": 0.05}, {"gravity": [0.0, 0.0]}),
    "poiseuille": ({"dx": 1e-4}, {"gravity": [10.0, 0.0]}),
    "couette": ({"dx": 1e-4}, {"gravity": [0.0, 0.0]}),
    "hydrostatic_tank": ({"dx": 0.05}, {}),
    "dam_break": ({"dx": 0.02}, {}),
    "geometry": ({"dx": 0.02, "fluids": [{"shape": "rectangle", "x0": 0.0, "y0": 0.0,
                                          "x1": 0.2, "y1": 0.1, "material": "water"}],
                  "walls": [{"shape": "box", "x0": 0.0, "y0": 0.0, "x1": 0.4, "y1": 0.3}]},
                 {"materials": [{"name": "water", "density": 1000.0}]}),
    "heinrich_slide": ({"dx": 0.05, "length": 3.0},
                       {"bodies": [{"name": "incline_slide", "body": "prism", "angle": 45.0,
                                    "travel": 0.693}]}),
    "rzadkiewicz_landslide": ({"dx": 0.05}, {}),
}
#: the scheme options per built-in scheme (defaults) and checks a built-in fails for a
#: reason reported, not hidden

SCHEME_XFAIL: dict[str, dict[str, str]] = {
    "isph_three_step": {
        "fluid_at_rest": "inviscid water at rest develops spurious motion (rms 0.02 m/s = "
                         "0.04 g T after T = 0.05 s at dx = H/10), the known limit in "
                         "docs/schemes/isph.md",
        "conserves_mass_momentum": "a fully periodic box without a free surface: the "
                                   "density-ratio criterion flags interior particles as free "
                                   "surface (p = 0 inside), momentum drifts by 1.5e-3 of "
                                   "sum m|v| in 5 steps and the box blows up within 20",
    },
}
BOUNDARY_XFAIL: dict[str, dict[str, str]] = {}
_DRY_GAUGES = ("the SurfaceElevation probe returns NaN at gauges with no water particle "
               "within dx (the gauges over the prism / sand near the shore)")
SCENE_XFAIL: dict[str, dict[str, str]] = {
    "heinrich_slide": {"probes_finite": _DRY_GAUGES},
    "rzadkiewicz_landslide": {"probes_finite": _DRY_GAUGES},
}
BODY_XFAIL: dict[str, dict[str, str]] = {}
BODY_CASES = {
    "prescribed": ({"body": "prism", "times": [0.0, 0.02, 0.05], "x": [0.0, 0.002, 0.003],
                    "y": [0.0, -0.001, -0.004]},
                   lambda t: np.array([np.interp(t, [0.0, 0.02, 0.05], [0.0, 0.002, 0.003]),
                                       np.interp(t, [0.0, 0.02, 0.05], [0.0, -0.001, -0.004])])),
    "incline_slide": ({"body": "prism", "angle": 30.0, "travel": 1.0}, None),
}


def _cases(kind, make):
    return [c for name in REG.names(kind) for c in make(name, REG.get(kind, name))]


@pytest.mark.parametrize("check", _cases(
    "scheme", lambda n, cls: scheme_checks(cls, xfail=SCHEME_XFAIL.get(n))))
def test_scheme_kit(check):
    check()


@pytest.mark.parametrize("check", _cases(
    "scene", lambda n, cls: scene_checks(cls, *SCENE_CASES.get(n, ({}, {})),
                                         xfail=SCENE_XFAIL.get(n))))
def test_scene_kit(check):
    check()


@pytest.mark.parametrize("check", _cases(
    "boundary", lambda n, cls: boundary_checks(cls, xfail=BOUNDARY_XFAIL.get(n))))
def test_boundary_kit(check):
    check()


@pytest.mark.parametrize("check", _cases(
    "body", lambda n, cls: body_checks(cls, *BODY_CASES[n], xfail=BODY_XFAIL.get(n))
    if n in BODY_CASES else []))
def test_body_kit(check):
    check()


# -- the kits catch deliberate bugs ----------------------------------------------------------
def _check(params, name):
    """The check called ``name`` from a kit's list."""
    found = [p.values[0] for p in params if p.id.split("-", 1)[1] == name]
    assert len(found) == 1, f"no check {name!r} in {[p.id for p in params]}"
    return found[0]


WCSPH = REG.get("scheme", "wcsph")


class FlippedPressure(WCSPH):
    """wcsph with the pressure (and viscous) acceleration of the fluid reversed: a = 2 g - a,
    so gravity is unchanged and everything else points the other way."""

    def _evaluate(self) -> None:
        super()._evaluate()
        ps = self.sim.particles
        fluid = ps.indices(0)
        ps.acc[fluid] = 2.0 * self.sim.gravity - ps.acc[fluid]


@pytest.mark.parametrize("name", ["fluid_at_rest", "pressure_holds_column"])
def test_scheme_kit_catches_flipped_pressure_gradient(name):
    assert issubclass(FlippedPressure, Scheme)
    with pytest.raises(AssertionError):
        _check(scheme_checks(FlippedPressure), name)()


class UndeclaredField(WCSPH):
    """wcsph allocating a field its fields() does not declare: the plan would omit it."""

    def initialise(self) -> None:
        self.sim.particles.add_field("undeclared_work_array")
        super().initialise()


def test_scheme_kit_catches_undeclared_field():
    with pytest.raises(AssertionError, match="undeclared_work_array"):
        _check(scheme_checks(UndeclaredField), "plan_matches_run")()


TANK = REG.get("scene", "hydrostatic_tank")
TAYLOR_GREEN = REG.get("scene", "taylor_green")


class LidOverlapping(TANK):
    """A lid whose rows start one spacing below the fluid surface."""

    name = "bug_lid_overlapping"

    @classmethod
    def build(cls, options, ctx):
        s = super().build(options, ctx)
        o = options
        lid = _rows(0.0, o.width, o.depth - o.dx, o.depth + 2 * o.dx, o.dx)
        return dataclasses.replace(s, blocks=[*s.blocks, Block(lid, "wall")])


class LidOutsideDomain(TANK):
    """A lid laid above the top of the domain."""

    name = "bug_lid_outside_domain"

    @classmethod
    def build(cls, options, ctx):
        s = super().build(options, ctx)
        top = s.domain[1][1]
        lid = _rows(0.0, options.width, top + options.dx, top + 3 * options.dx, options.dx)
        return dataclasses.replace(s, blocks=[*s.blocks, Block(lid, "wall")])


class DuplicatedParticles(TANK):
    """The fluid block listed twice."""

    name = "bug_duplicated_particles"

    @classmethod
    def build(cls, options, ctx):
        s = super().build(options, ctx)
        return dataclasses.replace(s, blocks=[s.blocks[0], *s.blocks])


class PeriodNotWhole(TAYLOR_GREEN):
    """A period half a spacing longer than the lattice."""

    name = "bug_period_not_whole"

    @classmethod
    def build(cls, options, ctx):
        s = super().build(options, ctx)
        L = options.length + 0.5 * options.dx
        return dataclasses.replace(s, periodic=((0.0, L), (0.0, options.length)))


class PeriodOneSpacingLong(TAYLOR_GREEN):
    """A whole number of spacings, but one more than the lattice has: a gap at the seam."""

    name = "bug_period_one_spacing_long"

    @classmethod
    def build(cls, options, ctx):
        s = super().build(options, ctx)
        L = options.length
        return dataclasses.replace(s, periodic=((0.0, L), (0.0, L + options.dx)))


def _rows(x0, x1, y0, y1, dx):
    from sphkit.scenes.lattice import lattice

    return lattice(x0, y0, x1, y1, dx)


@pytest.mark.parametrize(("bug", "check", "cfg"), [
    (LidOverlapping, "no_overlap", {}),
    (LidOutsideDomain, "inside_domain", {}),
    (DuplicatedParticles, "no_overlap", {}),
    (PeriodNotWhole, "periodic_closes", {"gravity": [0.0, 0.0]}),
    (PeriodOneSpacingLong, "periodic_closes", {"gravity": [0.0, 0.0]}),
], ids=lambda v: v.name if isinstance(v, type) else None)
def test_scene_kit_catches_scene_bugs(bug, check, cfg):
    opts = {"dx": 0.05} if "period" in bug.name else {"dx": 0.05, "width": 0.5, "depth": 0.25}
    params = scene_checks(bug, opts, cfg)
    with pytest.raises(AssertionError):
        _check(params, check)()
    parent = scene_checks(bug.__mro__[1], opts, cfg)
    _check(parent, check)()  # the same check passes on the scene without the bug


DUMMY = REG.get("boundary", "dummy_particles")


class TooFewLayers(DUMMY):
    """One row of wall particles whatever the kernel support (it keeps the name
    dummy_particles: the kit's registry puts the class under test in its place, and the
    built-in schemes accept boundaries by name)."""

    @classmethod
    def wall_layers(cls, options, support_over_dx):
        return 1


class NoWallPressure(DUMMY):
    """Wall pressure left at zero: update() does nothing."""

    def update(self) -> None:
        pass


@pytest.mark.parametrize(("bug", "check"), [(TooFewLayers, "wall_layers_cover_support"),
                                            (NoWallPressure, "wall_pressure_hydrostatic")],
                         ids=lambda v: v.__name__ if isinstance(v, type) else v)
def test_boundary_kit_catches_boundary_bugs(bug, check):
    with pytest.raises(AssertionError):
        _check(boundary_checks(bug), check)()


PRESCRIBED = REG.get("body", "prescribed")
INCLINE = REG.get("body", "incline_slide")


class HalfSpeedPrescribed(PRESCRIBED):
    """Reports the prescribed displacement but moves its particles at half the speed."""

    name = "bug_half_speed"

    def advance(self, t, dt, force):
        return super().advance(t, dt, force) * 0.5


class UphillSlide(INCLINE):
    """Slides up the incline: the tangent's sign flipped."""

    name = "bug_uphill"

    def __init__(self, options, sim, mass, centroid):
        super().__init__(options, sim, mass, centroid)
        self.tangent = -self.tangent


def test_body_kit_catches_body_bugs():
    opts, prescription = BODY_CASES["prescribed"]
    with pytest.raises(AssertionError):
        _check(body_checks(HalfSpeedPrescribed, opts, prescription), "advance_finite")()
    with pytest.raises(AssertionError):
        _check(body_checks(HalfSpeedPrescribed, opts, prescription),
               "displacement_integrates")()
    with pytest.raises(AssertionError):
        _check(body_checks(UphillSlide, BODY_CASES["incline_slide"][0]),
               "no_climb_against_gravity")()


def test_kit_ids_are_unique_and_name_the_plugin():
    cls = REG.get("scheme", "wcsph")
    ids = [p.id for p in scheme_checks(cls)]
    assert len(set(ids)) == len(ids) and all(i.startswith("wcsph-") for i in ids)
    ids = [p.id for p in scene_checks(REG.get("scene", "dam_break"), label="db")]
    assert len(set(ids)) == len(ids) and all(i.startswith("db-") for i in ids)


def test_kit_import_is_light():
    import subprocess
    import sys

    code = ("import sys, sphkit.testing; heavy = [m for m in ('xarray', 'netCDF4', 'scipy', "
            "'numba', 'pytest', 'sphkit.engine') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "", f"import sphkit.testing loaded {out}"
