"""The boundary kit: named checks of a wall-treatment plugin.

The physical checks assemble a hydrostatic tank (H = 0.1 m, dx = H/10, water, g = 9.81
m/s^2) with the boundary under test and a scheme that accepts it (default: ``wcsph`` if it
does, else the first registered scheme that does), call the scheme's ``initialise()`` (the
scene's hydrostatic pressure becomes the fluid state) and then the boundary's ``update()``.
Lengths in m, pressures in Pa.

=========================  ==================================================================
check                      what is asserted
=========================  ==================================================================
wall_layers_cover_support  for support/dx in 2 ... 6: an int >= 1 with layers dx >= support
                           - dx / 2, so the support of the first fluid row (dx/2 from the
                           wall surface) lies wholly in wall particles
declarations               ``provides`` and ``capabilities`` are tuples of non-empty strings
fields_provided            every field in ``provides`` exists after assembly, one row per
                           particle
wall_pressure_finite       after ``update()`` every wall particle's p and rho are finite
wall_pressure_hydrostatic  bottom-wall particles under the middle half of the tank within the
                           first fluid row's support: |p - rho g (H - y)| <= 2 % of rho g H
                           (the extrapolation of a linear field is exact; the margin covers
                           the weakly-compressible density change, gH/c0^2 = 0.5 %)
=========================  ==================================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sphkit.api.particles import FLUID, WALL
from sphkit.api.plugins import Boundary, Needs

from ._common import (
    Check,
    as_params,
    assemble_config,
    cached,
    metadata_check,
    options_checks,
    registry_with,
    xfail_marks,
)

TANK_DEPTH = 0.1
TANK_ROWS = 10
GRAVITY = 9.81
DENSITY = 1000.0
#: support / dx values the layer check asks about (h/dx 1 ... 2 for supports 2 and 3)
SUPPORTS_OVER_DX = (2.0, 2.6, 3.0, 4.0, 4.5, 6.0)
#: allowed wall-pressure error, as a fraction of rho g H
PRESSURE_TOL = 0.02


_WALLS = Needs(viscous=True, strain_rate=False, multi_material=False, bodies=False,
               periodic=(False, False), walls=True)


def _pick_scheme(reg: Any, boundary: str) -> str:
    cls = reg.get("boundary", boundary)

    def accepts(name: str) -> bool:
        s = reg.get("scheme", name)
        reqs = s.requires(s.Options(), _WALLS)
        return all(r.met_by(cls) for r in reqs if r.provider == "boundary" and not r.optional)

    ok = [n for n in reg.names("scheme") if accepts(n)]
    if "wcsph" in ok:
        return "wcsph"
    assert ok, f"no registered scheme accepts the boundary {boundary!r}"
    return ok[0]


def _boundary_check_functions(cls: type[Boundary], options: Mapping[str, Any],
                              scheme: str | None) -> list[Check]:
    opts = dict(options)
    registry = cached(lambda: registry_with(cls))

    def tank():
        reg = registry()
        H = TANK_DEPTH
        sim = assemble_config({
            "scene": {"name": "hydrostatic_tank", "width": H, "depth": H, "dx": H / TANK_ROWS},
            "scheme": {"name": scheme or _pick_scheme(reg, cls.name)},
            "boundary": {"name": cls.name, **opts},
            "materials": [{"name": "water", "density": DENSITY}],
            "gravity": [0.0, -GRAVITY]}, reg)
        sim.scheme.initialise()
        sim.boundary.update()
        return sim

    sim_ = cached(tank)

    def wall_layers_cover_support() -> None:
        o = cls.Options.model_validate(opts)
        for s in SUPPORTS_OVER_DX:
            n = cls.wall_layers(o, s)
            assert isinstance(n, int | np.integer) and n >= 1, \
                f"{cls.name}: wall_layers(options, {s}) = {n!r}, must be an int >= 1"
            assert n >= s - 0.5 - 1e-9, (
                f"{cls.name}: wall_layers(options, support/dx = {s}) = {n}: {n} rows leave "
                f"the support of the first fluid row (dx/2 from the wall) {s - 0.5 - n:.3g} dx "
                "short of wall particles")

    def declarations() -> None:
        for attr in ("provides", "capabilities"):
            value = getattr(cls, attr)
            assert isinstance(value, tuple) and all(isinstance(v, str) and v for v in value), (
                f"{cls.name}: {attr} = {value!r}, must be a tuple of non-empty strings")

    def fields_provided() -> None:
        sim = sim_()
        ps = sim.particles
        declared = tuple(cls.provides)
        missing = [f for f in declared if not ps.has(f)]
        assert not missing, f"{cls.name}: declares fields {missing} but never allocates them"
        short = [f for f in declared if len(ps.fields[f]) != len(ps)]
        assert not short, f"{cls.name}: fields {short} do not have one row per particle"

    def wall_pressure_finite() -> None:
        sim = sim_()
        ps = sim.particles
        solid = ps.solids()
        for name in ("p", "rho"):
            arr = ps.fields[name][solid]
            assert np.isfinite(arr).all(), \
                f"{cls.name}: wall {name} not finite after update(): {arr[~np.isfinite(arr)]}"

    def wall_pressure_hydrostatic() -> None:
        sim = sim_()
        ps = sim.particles
        H, dx = TANK_DEPTH, sim.dx
        reach = sim.kops.support * sim.h - 0.5 * dx  # depth the first fluid row's support reaches
        w = ps.indices(WALL)
        x, y = ps.pos[w, 0], ps.pos[w, 1]
        sel = (x > 0.25 * H) & (x < 0.75 * H) & (y < 0.0) & (y > -reach)
        assert sel.any(), f"{cls.name}: no bottom-wall particles found under the tank"
        rho = sim.rho0[ps.material[ps.indices(FLUID)][0]]
        exact = rho * GRAVITY * (H - y[sel])
        err = np.abs(ps.p[w][sel] - exact) / (rho * GRAVITY * H)
        k = int(np.argmax(err))
        print(f"{cls.name} wall_pressure_hydrostatic: largest error {100 * err[k]:.3g} % of "
              f"rho g H over {int(sel.sum())} wall particles")
        assert err[k] <= PRESSURE_TOL, (
            f"{cls.name}: wall pressure at y = {y[sel][k]:.4g} m below a hydrostatic tank "
            f"(H = {H} m) is {ps.p[w][sel][k]:.6g} Pa, rho g (H - y) = {exact[k]:.6g} Pa: an "
            f"error of {100 * err[k]:.3g} % of rho g H (allowed {100 * PRESSURE_TOL:g} %)")

    return [metadata_check(cls, "boundary"), *options_checks(cls, opts),
            ("wall_layers_cover_support", wall_layers_cover_support),
            ("declarations", declarations),
            ("fields_provided", fields_provided),
            ("wall_pressure_finite", wall_pressure_finite),
            ("wall_pressure_hydrostatic", wall_pressure_hydrostatic)]


def boundary_checks(boundary_cls: type[Boundary], options: Mapping[str, Any] | None = None,
                    scheme: str | None = None, label: str | None = None,
                    xfail: Mapping[str, str] | None = None) -> list[Any]:
    """The conformance checks of a boundary plugin, as ``pytest.param`` objects.

    ``options`` is the boundary table (without ``name``); ``scheme`` the scheme of the tank
    runs (default: ``wcsph`` if it accepts the boundary, else the first that does).
    ``xfail`` maps a check name to why it is known to fail (``xfail(strict=True)``).
    """
    label = label or boundary_cls.name or boundary_cls.__qualname__
    return as_params(label, _boundary_check_functions(boundary_cls, options or {}, scheme),
                     xfail_marks(xfail))
