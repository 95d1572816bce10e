"""A wall that slides in place (Block.wall_velocity) and the lid-driven cavity scene.

Reference: Ghia, Ghia & Shin (1982), shipped in sphkit.reference.data."""

from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.api.particles import WALL
from sphkit.api.plugins import Block, SceneSetup
from sphkit.engine.assembly import _particles_from_blocks, assemble, build_scene, plan
from sphkit_plugins.scenes.lid_driven_cavity import ghia_profiles

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RE100 = EXAMPLES / "lid_driven_cavity.toml"


def _config(**overrides):
    over = {"run.progress": False, **overrides}
    return sphkit.load_config(RE100, overrides=over)


def _lid_rows(sim):
    ps = sim.particles
    return np.flatnonzero((ps.kind == WALL) & (ps.wall_velocity[:, 0] != 0.0))


# -- the prescribed wall velocity ------------------------------------------------------------
def test_lid_velocity_is_stored_and_walls_have_zero_vel():
    sim = assemble(_config(**{"scene.dx": 0.1}))
    ps = sim.particles
    lid = _lid_rows(sim)
    walls = ps.indices(WALL)
    assert len(lid) > 0
    assert np.all(ps.pos[lid, 1] > 1.0)  # the lid is the rows above y = L
    np.testing.assert_array_equal(ps.wall_velocity[lid], [[1.0, 0.0]] * len(lid))
    others = np.setdiff1d(np.arange(len(ps)), lid)
    assert not np.any(ps.wall_velocity[others])  # side walls, bottom and fluid: none
    assert not np.any(ps.vel[walls])  # the lid does not move
    assert "wall_velocity" in plan(_config(**{"scene.dx": 0.1})).fields


@pytest.mark.parametrize("boundary, factor", [("dummy_particles", 2.0), ("dynamic", 1.0)])
def test_boundary_imposes_the_prescribed_velocity(boundary, factor):
    """Fluid at rest: the Adami extrapolation gives v_w = 2 U - 0 on every lid particle with
    a fluid neighbour (U on those without), a dynamic wall its own U; fixed walls 0."""
    sim = assemble(_config(**{"scene.dx": 0.1, "boundary.name": boundary}))
    ps = sim.particles
    sim.boundary.update()
    lid = _lid_rows(sim)
    fixed = np.setdiff1d(ps.indices(WALL), lid)
    np.testing.assert_array_equal(ps.vel_wall[fixed], 0.0)
    u = ps.vel_wall[lid, 0]
    assert np.all(ps.vel_wall[lid, 1] == 0.0)
    if factor == 2.0:
        assert set(np.unique(u)) == {1.0, 2.0}  # 2 U near the fluid, U beyond its support
        # the row touching the fluid always sees it (the corners beyond x = 0, L aside)
        x, y = ps.pos[lid].T
        assert np.all(u[(y < 1.0 + sim.dx) & (x > 0.0) & (x < 1.0)] == 2.0)
    else:
        np.testing.assert_array_equal(u, 1.0)


def test_wall_velocity_only_on_wall_blocks():
    cfg = _config(**{"scene.dx": 0.1})
    setup = build_scene(cfg)
    fluid = setup.blocks[0]
    assert fluid.kind == "fluid"
    bad = SceneSetup(blocks=[Block(fluid.pos, "fluid", fluid.material,
                                   wall_velocity=(1.0, 0.0))],
                     domain=setup.domain, dx=setup.dx, velocity_scale=1.0, length_scale=1.0)
    with pytest.raises(ConfigError, match=r"block 0 \(fluid\): wall_velocity is only for wall"):
        _particles_from_blocks(cfg, bad)
    wall = setup.blocks[1]
    for value, msg in [(np.zeros((3, 2)), r"one \(u, v\) pair.*got shape \(3, 2\)"),
                       ((np.nan, 0.0), "must be finite")]:
        bad = SceneSetup(blocks=[fluid, Block(wall.pos, "wall", wall_velocity=value)],
                         domain=setup.domain, dx=setup.dx, velocity_scale=1.0,
                         length_scale=1.0)
        with pytest.raises(ConfigError, match=msg):
            _particles_from_blocks(cfg, bad)
    # per-particle values are taken as given
    per = np.column_stack([np.arange(len(wall.pos)), np.zeros(len(wall.pos))])
    ok = SceneSetup(blocks=[fluid, Block(wall.pos, "wall", wall_velocity=per)],
                    domain=setup.domain, dx=setup.dx, velocity_scale=1.0, length_scale=1.0)
    ps, _ = _particles_from_blocks(cfg, ok)
    np.testing.assert_array_equal(ps.wall_velocity[len(fluid.pos):], per)
    np.testing.assert_array_equal(ps.wall_velocity[: len(fluid.pos)], 0.0)


def test_reynolds_option_must_match_the_viscosity():
    with pytest.raises(ConfigError, match=r"scene.reynolds = 1000: must equal rho U L / mu "
                       r"= 100 .* use mu = 0.001 Pa s"):
        build_scene(_config(**{"scene.reynolds": 1000.0}))
    setup = build_scene(_config(**{"scene.reynolds": 100.0}))
    assert setup.attrs["reynolds"] == pytest.approx(100.0)
    with pytest.raises(ConfigError, match="Ghia et al"):
        ghia_profiles(250.0)


# -- the lid stays in place and drags the fluid ----------------------------------------------
SCHEMES = [("wcsph", "dummy_particles"), ("wcsph", "dynamic"),
           ("isph_three_step", "dummy_particles")]


@pytest.mark.parametrize("scheme, boundary", SCHEMES)
def test_lid_stays_in_place_and_drags_the_fluid(scheme, boundary, tmp_path):
    """After t = 0.5 L/U on a 20 x 20 lattice: every wall particle is where it started (to
    the bit), and every particle of the top fluid row (dx/2 below the lid) moves along +x,
    on average at a good fraction of U. Ghia's steady u at y = 0.9766 is 0.84 U; the row
    average at t = 0.5 measured 0.61 U (wcsph, dummy_particles), 0.39 U (wcsph, dynamic: the
    wall's particles carry U itself, not 2 U - the fluid average, so the drag is weaker) and
    0.52 U (isph_three_step), the profile still developing. (0.3, 0.8) U separates a dragged
    fluid from a lid that does not drive it (0: the fluid starts at rest) or a row moving
    at the lid's own speed (U)."""
    over = {"scene.dx": 0.05, "run.end_time": 0.5, "run.output_interval": 0.5,
            "boundary.name": boundary}
    if scheme != "wcsph":
        # its defaults, not the example's wcsph options, with the step of
        # docs/scripts/lid_driven_cavity.py (the default alpha = 0.25 blows up within 15
        # steps in this closed cavity)
        over["scheme"] = {"name": scheme, "alpha": 0.05}
    ds = sphkit.run(_config(**over), output=tmp_path / "lid.nc")
    assert ds.attrs["status"] == "completed"
    walls = ds.kind.values == "wall"
    for c in ("x", "y"):
        np.testing.assert_array_equal(ds[c].values[-1, walls], ds[c].values[0, walls])
    fluid = ~walls
    y = ds.y.values[-1, fluid]
    top = y > 1.0 - 0.05
    u_top = ds.u.values[-1, fluid][top]
    assert 0.3 < u_top.mean() < 0.8, u_top.mean()
    assert np.all(u_top > 0.0)


# -- against Ghia et al. (1982) --------------------------------------------------------------
def _centreline(ds):
    """u along the vertical and v along the horizontal centreline, averaged over the last
    third of the run as docs/scripts/lid_driven_cavity.py does (nondimensional: L = U = 1 in
    the example), and Ghia's values at the same stations."""
    t = ds.probe_time.values
    last = t >= 2.0 / 3.0 * t[-1] - 1e-9
    u = ds.u_centreline.values[last].mean(axis=0)
    v = ds.v_centreline.values[last].mean(axis=0)
    g = ghia_profiles(100)
    gu = np.interp(ds.u_centreline_y.values, g["y"], g["u"])
    gv = np.interp(ds.v_centreline_x.values, g["x"], g["v"])
    return u, v, gu, gv


def test_coarse_re100_centreline_shape(tmp_path):
    """dx = L/20 to t = 8 L/U with WCSPH (about 40 s): the vertical centreline's u has its
    minimum (the return flow of the primary vortex) below the cavity centre, negative, near
    Ghia's -0.2109 at y = 0.4531. Measured -0.159 there (averaged over t = 5.3-8); it is
    -0.171, -0.179, -0.179 at L/25, L/36, L/50 (docs/validation/lid_driven_cavity.md).
    The band -0.21 +- 0.07 holds the coarse run's bias with a 0.02 margin and fails for a
    lid driving at half speed (min u ~ -0.1) or a vortex turning the wrong way."""
    ds = sphkit.run(_config(**{"scene.dx": 0.05, "run.end_time": 8.0,
                               "run.output_interval": 8.0}), output=tmp_path / "c.nc")
    u, v, gu, gv = _centreline(ds)
    y = ds.u_centreline_y.values
    k = int(np.argmin(u))
    assert -0.28 < u[k] < -0.14, u[k]
    assert 0.2 < y[k] < 0.5
    assert u[-1] > 0.5  # the station under the lid is dragged along +x (measured 0.64)
    # up on the left, down on the right (measured max 0.133, min -0.172; Ghia 0.175, -0.245)
    assert v.max() > 0.09 and v.min() < -0.12
    assert np.argmax(v) < np.argmin(v)


@pytest.mark.slow
def test_re100_against_ghia(tmp_path):
    """The L/50 case of docs/validation/lid_driven_cavity.md (dx = L/50 to t = 12 L/U, the
    profiles averaged over t = 8-12): RMS and largest deviation from Ghia's centreline
    profiles within the bounds measured there (RMS 0.030 for u, 0.026 for v; largest 0.052
    for both) plus a third: the margin is for platform differences in the floating-point
    sums, the run itself being deterministic."""
    ds = sphkit.run(_config(**{"scene.dx": 0.02, "run.end_time": 12.0,
                               "run.output_interval": 12.0, "run.probe_interval": 0.25}),
                    output=tmp_path / "f.nc")
    u, v, gu, gv = _centreline(ds)
    assert np.sqrt(np.mean((u - gu) ** 2)) < 0.04
    assert np.sqrt(np.mean((v - gv) ** 2)) < 0.035
    assert np.abs(u - gu).max() < 0.07
    assert np.abs(v - gv).max() < 0.07
