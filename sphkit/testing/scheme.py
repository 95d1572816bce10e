"""The scheme kit: named checks of a time-integration scheme plugin, each a small run.

Every physical check assembles a coarse built-in scene with the scheme under test (through a
registry holding it, so a subclass may reuse a built-in's name) and steps it with the
scheme's own ``time_step()``; nothing is written to disk. SI units throughout.

=========================  ===================================================================
check                      what is asserted
=========================  ===================================================================
time_step_positive_finite  ``time_step()`` > 0 and finite after ``initialise()`` and after steps
declarations               ``stages``/``fields`` return Stage lists / field names for every
                           combination of needs; ``requires`` returns Requirements
plan_matches_run           after a few steps of an inviscid tank and of a Carreau-Yasuda
                           channel, the allocated fields are exactly ``sphkit plan``'s
fluid_at_rest              hydrostatic tank (H = 0.1 m, dx = H/10, inviscid water) after
                           T = 0.5 sqrt(H/g): max fluid speed < 0.1 g T, rms < 0.02 g T
pressure_holds_column      same run: mean fluid vertical velocity |<v>| < 0.1 g T, i.e. the
                           pressure carries >= 90 % of the column's weight on average (free
                           fall gives g T; a flipped pressure gradient 2 g T or more)
conserves_mass_momentum    perturbed Taylor-Green box, periodic, no walls, 20 steps: masses
                           bitwise unchanged, |total momentum change| <= steps N eps sum m|v|
converges_poiseuille       start-up Poiseuille (L = 1 mm, nu = 1e-3 m^2/s, F = 10 m/s^2) at
                           t = 0.2 L^2/nu, 8 and 16 rows, against the Morris et al. (1997)
                           series: the L2 error shrinks by 0.6 or more and is below 3 % at 16
=========================  ===================================================================
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sphkit.api.particles import FLUID
from sphkit.api.plugins import Needs, Requirement, Scheme, Stage

from ._common import (
    Check,
    advance,
    as_params,
    assemble_config,
    cached,
    metadata_check,
    options_checks,
    registry_with,
    xfail_marks,
)

#: hydrostatic tank of the rest checks: depth = width (m), rows across the depth, gravity
TANK_DEPTH = 0.1
TANK_ROWS = 10
GRAVITY = 9.81
#: the rest checks run to this many sqrt(H / g) (s)
REST_TIME = 0.5
#: bounds of the rest checks, as fractions of the free-fall speed g T
REST_MAX = 0.1
REST_RMS = 0.02
REST_MEAN = 0.1
#: Taylor-Green box of the conservation check: side (m), spacing (m), steps
BOX_LENGTH = 1.0
BOX_DX = 0.05
BOX_STEPS = 20
#: Poiseuille start-up of the convergence check
CHANNEL_WIDTH = 1.0e-3  # m
CHANNEL_FORCE = 10.0  # m/s^2
CHANNEL_RHO = 1000.0  # kg/m^3
CHANNEL_MU = 1.0  # Pa s
CHANNEL_TIME = 0.2  # in units of L^2 / nu
CHANNEL_ROWS = (8, 16)
#: the fine error must be at most this fraction of the coarse one (order >= 0.74) ...
CONVERGENCE_RATIO = 0.6
#: ... and below this L2 relative error
CONVERGENCE_FINE = 0.03


def _scheme_check_functions(cls: type[Scheme], options: Mapping[str, Any],
                            boundary: str | None, kernel: str) -> list[Check]:
    opts = dict(options)
    registry = cached(lambda: registry_with(cls))
    bname = boundary or "dummy_particles"

    def raw(scene: dict[str, Any], materials: list[dict[str, Any]],
            gravity: tuple[float, float], h_over_dx: float = 1.5) -> dict[str, Any]:
        return {"scene": scene, "scheme": {"name": cls.name, **opts},
                "kernel": {"name": kernel, "h_over_dx": h_over_dx},
                "boundary": {"name": bname}, "materials": materials,
                "gravity": list(gravity)}

    def tank():
        H = TANK_DEPTH
        sim = assemble_config(raw(
            {"name": "hydrostatic_tank", "width": H, "depth": H, "dx": H / TANK_ROWS},
            [{"name": "water", "density": 1000.0}], (0.0, -GRAVITY)), registry())
        sim.scheme.initialise()
        return sim

    def tank_at_rest():
        sim = tank()
        T = REST_TIME * math.sqrt(TANK_DEPTH / GRAVITY)
        advance(sim, T)
        return sim, T

    rest = cached(tank_at_rest)

    def time_step_positive_finite() -> None:
        sim = tank()
        for k in range(3):
            dt = sim.scheme.time_step()
            assert isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0, \
                f"{cls.name}: time_step() = {dt!r} after {k} steps (must be finite and > 0)"
            sim.scheme.step(float(dt))
            sim.t += float(dt)
            sim.step += 1

    def declarations() -> None:
        o = cls.Options.model_validate(opts)
        for combo in itertools.product((False, True), repeat=5):
            viscous, strain, multi, bodies, walls = combo
            if strain and not viscous:
                continue
            needs = Needs(viscous=viscous, strain_rate=strain, multi_material=multi,
                          bodies=bodies, periodic=(not walls, False), walls=walls)
            stages = cls.stages(o, needs)
            assert isinstance(stages, list) and stages and all(
                isinstance(s, Stage) for s in stages), (
                f"{cls.name}: stages() must return a non-empty list of Stage for {needs}, "
                f"got {stages!r}")
            fields = cls.fields(o, needs)
            assert all(isinstance(f, str) and f for f in fields), \
                f"{cls.name}: fields() must return field names, got {fields!r}"
            reqs = cls.requires(o, needs)
            assert all(isinstance(r, Requirement) for r in reqs), \
                f"{cls.name}: requires() must return Requirement records, got {reqs!r}"
        assert 0.0 <= cls.neighbor_skin <= 1.0, \
            f"{cls.name}: neighbor_skin = {cls.neighbor_skin!r} must be in [0, 1]"

    def plan_matches_run() -> None:
        from sphkit.engine.assembly import plan

        shear_thinning = {"model": "carreau_yasuda", "mu_0": CHANNEL_MU, "mu_inf": 0.05,
                          "lambda": 0.5, "n": 0.3}
        channel = assemble_config(raw(
            {"name": "poiseuille", "width": CHANNEL_WIDTH, "dx": CHANNEL_WIDTH / 8},
            [{"name": "fluid", "density": CHANNEL_RHO, "rheology": shear_thinning}],
            (CHANNEL_FORCE, 0.0)), registry())
        channel.scheme.initialise()
        advance(channel, steps=3)
        for sim, case in ((rest()[0], "inviscid hydrostatic tank"),
                          (channel, "Carreau-Yasuda channel")):
            ps = sim.particles
            planned = set(plan(sim.config).fields)
            have = set(ps.fields)
            assert have == planned, (
                f"{cls.name}, {case}: sphkit plan lists fields {sorted(planned - have)} that "
                f"the run never allocated, and the run allocated {sorted(have - planned)} "
                "that the plan omits (declare them in fields())")
            short = [f for f in have if len(ps.fields[f]) != len(ps)]
            assert not short, f"{cls.name}: fields {short} do not have one row per particle"

    def fluid_at_rest() -> None:
        sim, T = rest()
        ps = sim.particles
        f = ps.indices(FLUID)
        speed = np.sqrt(np.einsum("ij,ij->i", ps.vel[f], ps.vel[f]))
        free_fall = GRAVITY * T
        vmax, rms = float(speed.max()), float(np.sqrt(np.mean(speed**2)))
        print(f"{cls.name} fluid_at_rest: T = {T:.4g} s, max speed {vmax:.3g} m/s = "
              f"{vmax / free_fall:.3g} g T, rms {rms:.3g} m/s = {rms / free_fall:.3g} g T")
        assert vmax < REST_MAX * free_fall and rms < REST_RMS * free_fall, (
            f"{cls.name}: a hydrostatic tank (H = {TANK_DEPTH} m, dx = H/{TANK_ROWS}) does not "
            f"stay at rest: after T = {T:.4g} s the max fluid speed is {vmax:.3g} m/s and the "
            f"rms {rms:.3g} m/s; allowed {REST_MAX} and {REST_RMS} of the free-fall speed "
            f"g T = {free_fall:.3g} m/s")

    def pressure_holds_column() -> None:
        sim, T = rest()
        ps = sim.particles
        f = ps.indices(FLUID)
        mean_v = float(np.mean(ps.vel[f, 1]))
        free_fall = GRAVITY * T
        print(f"{cls.name} pressure_holds_column: mean v_y {mean_v:.3g} m/s = "
              f"{mean_v / free_fall:.3g} g T")
        assert abs(mean_v) < REST_MEAN * free_fall, (
            f"{cls.name}: the pressure gradient does not hold a hydrostatic column up: its "
            f"mean vertical velocity after T = {T:.4g} s is {mean_v:.3g} m/s (free fall: "
            f"{-free_fall:.3g} m/s; allowed |v| < {REST_MEAN * free_fall:.3g}); is the sign "
            "of the pressure gradient right?")

    def conserves_mass_momentum() -> None:
        sim = assemble_config(raw(
            {"name": "taylor_green", "length": BOX_LENGTH, "dx": BOX_DX, "perturbation": 0.1,
             "seed": 1},
            [{"name": "fluid", "density": 1.0,
              "rheology": {"model": "newtonian", "mu": 0.01}}], (0.0, 0.0)), registry())
        ps = sim.particles
        n0 = len(ps)
        sim.scheme.initialise()
        m0 = ps.in_id_order("m").copy()
        p0 = ps.m @ ps.vel
        advance(sim, steps=BOX_STEPS)
        assert len(ps) == n0, f"{cls.name}: particle count changed from {n0} to {len(ps)}"
        m1 = ps.in_id_order("m")
        assert np.array_equal(m0, m1), (f"{cls.name}: particle masses changed in a periodic "
                                        f"box (total {m0.sum()!r} -> {m1.sum()!r} kg/m)")
        dp = ps.m @ ps.vel - p0
        scale = float(np.sum(ps.m * np.sqrt(np.einsum("ij,ij->i", ps.vel, ps.vel))))
        bound = BOX_STEPS * n0 * np.finfo(float).eps * scale
        print(f"{cls.name} conserves_mass_momentum: |dP| = {np.abs(dp).max():.3g}, "
              f"bound {bound:.3g}, sum m|v| = {scale:.3g} (kg m/s per m)")
        assert np.all(np.abs(dp) <= bound), (
            f"{cls.name}: total momentum of a periodic box without walls changed by "
            f"{dp.tolist()} kg m/s per m in {BOX_STEPS} steps; round-off allows {bound:.3g} "
            f"(steps x N x eps x sum m|v| = {scale:.3g}): the pair forces are not "
            "antisymmetric")

    def channel_error(rows: int) -> float:
        from sphkit.reference.analytic import poiseuille_newtonian_transient

        L = CHANNEL_WIDTH
        nu = CHANNEL_MU / CHANNEL_RHO
        sim = assemble_config(raw(
            {"name": "poiseuille", "width": L, "dx": L / rows},
            [{"name": "fluid", "density": CHANNEL_RHO,
              "rheology": {"model": "newtonian", "mu": CHANNEL_MU}}],
            (CHANNEL_FORCE, 0.0)), registry())
        sim.scheme.initialise()
        advance(sim, CHANNEL_TIME * L * L / nu)
        ps = sim.particles
        f = ps.indices(FLUID)
        row = np.clip(np.floor(ps.pos[f, 1] / (L / rows)).astype(int), 0, rows - 1)
        u = np.bincount(row, ps.vel[f, 0], rows) / np.maximum(np.bincount(row, None, rows), 1)
        y = (np.arange(rows) + 0.5) * L / rows
        exact = poiseuille_newtonian_transient(y, sim.t, CHANNEL_FORCE, nu, L)
        return float(np.sqrt(np.sum((u - exact) ** 2) / np.sum(exact**2)))

    def converges_poiseuille() -> None:
        coarse, fine = (channel_error(r) for r in CHANNEL_ROWS)
        print(f"{cls.name} converges_poiseuille: L2 error {100 * coarse:.3g} % "
              f"({CHANNEL_ROWS[0]} rows), {100 * fine:.3g} % ({CHANNEL_ROWS[1]} rows), "
              f"observed order {math.log(coarse / fine) / math.log(2.0):.2f}")
        assert fine <= CONVERGENCE_RATIO * coarse and fine < CONVERGENCE_FINE, (
            f"{cls.name}: start-up Poiseuille flow at t = {CHANNEL_TIME} L^2/nu: L2 error "
            f"{100 * coarse:.2f} % at {CHANNEL_ROWS[0]} rows and {100 * fine:.2f} % at "
            f"{CHANNEL_ROWS[1]}; refinement must cut it to {CONVERGENCE_RATIO} of the coarse "
            f"error or less, and below {100 * CONVERGENCE_FINE:g} %")

    def config_rejects_unknown_option() -> None:
        from sphkit.api.errors import ConfigError

        key = "not_an_option_of_" + cls.name
        try:
            assemble_config(raw({"name": "hydrostatic_tank"}, [{"name": "water",
                                                               "density": 1000.0}],
                                (0.0, -GRAVITY)) | {"scheme": {"name": cls.name, **opts,
                                                                key: 1}}, registry())
        except ConfigError as exc:
            assert f"scheme.{key}" in str(exc), f"{cls.name}: the error does not name " \
                f"scheme.{key}: {exc}"
            return
        raise AssertionError(f"{cls.name}: a config with scheme.{key} was accepted")

    return [metadata_check(cls, "scheme"), *options_checks(cls, opts),
            ("config_rejects_unknown_option", config_rejects_unknown_option),
            ("declarations", declarations),
            ("time_step_positive_finite", time_step_positive_finite),
            ("plan_matches_run", plan_matches_run),
            ("fluid_at_rest", fluid_at_rest),
            ("pressure_holds_column", pressure_holds_column),
            ("conserves_mass_momentum", conserves_mass_momentum),
            ("converges_poiseuille", converges_poiseuille)]


def scheme_checks(scheme_cls: type[Scheme], options: Mapping[str, Any] | None = None,
                  boundary: str | None = None, kernel: str = "cubic_spline",
                  label: str | None = None, xfail: Mapping[str, str] | None = None
                  ) -> list[Any]:
    """The conformance checks of a scheme plugin, as ``pytest.param`` objects.

    ``options`` is the scheme table of the runs (without ``name``; default: the scheme's
    defaults); ``boundary`` the boundary plugin of the walled scenes (default: the first of
    ``dummy_particles``; the scheme's ``requires`` must accept it); ``kernel`` a registered
    kernel name.
    ``xfail`` maps a check name to the reason it is known to fail (marked
    ``xfail(strict=True)``, so a fix is noticed). Ids are ``"<label>-<check>"``.
    """
    label = label or scheme_cls.name or scheme_cls.__qualname__
    return as_params(label, _scheme_check_functions(scheme_cls, options or {}, boundary,
                                                    kernel), xfail_marks(xfail))

