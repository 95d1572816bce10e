"""isph_three_step on the bed of a deep, multi-density scene (the Rzadkiewicz landslide,
sand of 1950 kg/m3 under 1.6 m of water): the defaults run it, the bed holds the water, and
the water level over x = 0.7-3.9 m against the issue-13 target.

Diagnosed (2026-12-20): the symmetric volume form of grad p / rho,
(1 / rho_a) sum_b V_b (p_a + p_b) grad W, is evaluated at x*, where the fluid has fallen by
g dt^2 (~0.09 dx at alpha = 0.25) towards the static bed while the density source discounts
that fall (u' = u** - g dt). The p_a sum_b V_b grad W term, with p_a the full hydrostatic
pressure, turns the fall into an upward kick of the bottom rows (0.15 m/s in the first step
at dx = 0.05 m, ~1 g; ~3.7 g on Heinrich at dx = 0.02 m), the carried density error
(density_relaxation = 1) answers with a column-wide pressure swing (+7.8 kPa, then
-10 kPa) and the run blows up (the landslide with the bare defaults at t = 0.079 s).
The renormalised (corrected) gradient has no p_a term: pressure_gradient = 'auto' uses it
with several densities.
"""

import numpy as np
import pytest

import sphkit
from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble
from sphkit.engine.config import load_config
from sphkit.reference.metrics import mean_level

DX = 0.05
DEPTH = 1.6


def landslide(examples, **scheme):
    over = {"run.progress": False, "scene.dx": DX,
            "scheme": {"name": "isph_three_step", **scheme}}
    return assemble(load_config(examples / "landslide.toml", overrides=over))


def bottom_row_kick(examples, **scheme) -> float:
    """Mean upward speed (m/s) of the bottom fluid row over 2.5 < x < 3.8 m, far from the
    sand, after the first step from rest (hydrostatic start)."""
    sim = landslide(examples, **scheme)
    sc, ps = sim.scheme, sim.particles
    sc.initialise()
    fluid = ps.indices(FLUID)
    far = fluid[(ps.pos[fluid, 0] > 2.5) & (ps.pos[fluid, 0] < 3.8) & (ps.pos[fluid, 1] < DX)]
    ids = ps.id[far]
    sc.step(sc.time_step())
    rows = np.empty(len(ps), dtype=np.int64)
    rows[ps.id] = np.arange(len(ps))
    return float(ps.vel[rows[ids], 1].mean())


def test_defaults_do_not_kick_the_bottom_row_off_the_bed(examples):
    """Water at rest on the flat bed: after one step (dt = 0.0147 s) the bottom row rises at
    under 0.01 m/s with the defaults (measured 0.0023 m/s; g dt = 0.144 m/s), and at over
    0.1 m/s with the symmetric gradient (measured 0.1475 m/s), the mechanism above."""
    assert landslide(examples).scheme.corrected_gradient  # auto: two materials
    assert bottom_row_kick(examples) < 0.01
    assert bottom_row_kick(examples, pressure_gradient="symmetric") > 0.1


def test_single_density_keeps_the_symmetric_gradient(examples):
    """'auto' changes nothing for one density (the dam break keeps eq. 40)."""
    sim = assemble(load_config(examples / "dam_break_isph.toml",
                               overrides={"run.progress": False}))
    assert not sim.scheme.corrected_gradient


def _run(examples, tmp_path, end, **scheme):
    return sphkit.run(examples / "landslide.toml", output=tmp_path / "ls.nc", overrides={
        "run.progress": False, "scene.dx": DX, "run.end_time": end,
        "scheme": {"name": "isph_three_step", **scheme}})


def test_landslide_runs_with_the_defaults_and_keeps_its_volume(examples, tmp_path):
    """The bare defaults (density_relaxation = 1, alpha = 0.25, no artificial viscosity) run
    0.3 s at dx = 0.05 m (the symmetric gradient: unstable at t = 0.079 s); the fluid's
    continuity volume sum m / rho stays within 0.1 % in every frame (measured at most
    0.064 %, at 0.1 s; with density_relaxation = 0 it drifts, -0.44 % by 0.8 s with this
    gradient, +0.3 % with the symmetric one), and the mean level over x = 0.7-3.9 m stays
    within 0.015 m of still water (measured +0.0083 m at 0.2 s; wcsph +0.0031 m)."""
    ds = _run(examples, tmp_path, 0.3)
    # completed; the health check flags a local density error of 7.5 % at 0.3 s (bound 5 %)
    assert ds.attrs["status"].startswith("completed"), ds.attrs["status"]
    fluid = ds.kind.values == "fluid"
    vol = (ds.mass.values[fluid] / ds.rho.values[:, fluid]).sum(axis=1)
    assert np.abs(vol / vol[0] - 1).max() < 1e-3
    level = mean_level(ds.surface_x.values, ds.water_level.values, 0.7, 3.9) - DEPTH
    assert np.all(np.isfinite(level)) and np.max(np.abs(level)) < 0.015


def test_mean_level_leaves_out_dry_gauges():
    x = np.array([0.5, 1.0, 2.0, 3.0])
    lv = np.array([[np.nan, 1.0, 2.0, 3.0], [9.0, np.nan, np.nan, np.nan]])
    np.testing.assert_allclose(mean_level(x, lv, 0.7, 3.9), [2.0, np.nan])
    assert mean_level(x, lv[0], 0.0, 1.0)[0] == 1.0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 13 target 6 not met: the mean level over "
                   "0.7-3.9 m at 0.8 s is +0.025 m with the defaults (+0.021 m with "
                   "artificial_viscosity = 0.05; wcsph +0.0074 m at this dx and +0.0131 m "
                   "at dx 0.02, where isph has +0.0204 m: the mean holds the wave)")
def test_landslide_level_target(examples, tmp_path):
    """Target 6 as written: the mean level over x = 0.7-3.9 m within 0.006 m of still water
    at 0.8 s, dx = 0.05 m, defaults."""
    ds = _run(examples, tmp_path, 0.8)
    level = mean_level(ds.surface_x.values, ds.water_level.values, 0.7, 3.9) - DEPTH
    assert level[-1] <= 0.006
