"""The channel-flow scenes (poiseuille, couette) and their velocity-profile probe: geometry,
validation errors, the moving plate, and the probe against a naive per-bin average."""

import numpy as np
import pytest

from sphkit.api.errors import ConfigError
from sphkit.api.particles import FLUID, WALL
from sphkit.engine.assembly import assemble, plan
from sphkit.engine.config import load_config, validate_config
from sphkit_plugins.scenes._probes import VelocityProfile, binned_mean

L = 1.0e-3  # m
N = 10  # particle rows across the channel


def config(scene="poiseuille", gravity=(10.0, 0.0), rheology=None, scheme=None, **scene_opts):
    raw = {
        "run": {"end_time": 1e-4, "output_interval": 1e-4, "progress": False},
        "scene": {"name": scene, "width": L, "dx": L / N, **scene_opts},
        "scheme": {"name": "wcsph", "sound_speed": 0.1, **(scheme or {})},
        "kernel": {"name": "cubic_spline", "h_over_dx": 1.5},
        "materials": [{"name": "fluid", "density": 1000.0,
                       "rheology": rheology or {"model": "newtonian", "mu": 1.0}}],
        "gravity": list(gravity),
    }
    return validate_config(raw)


def test_poiseuille_geometry_layers_and_periodicity():
    cfg = config()
    sim = assemble(cfg)
    ps = sim.particles
    layers = 3  # cubic spline, h = 1.5 dx: support 3 dx
    cols = 4 * layers + 4
    fluid, wall = ps.indices(FLUID), ps.indices(WALL)
    assert len(fluid) == N * cols
    assert len(wall) == 2 * layers * cols
    dx = L / N
    y_f = np.unique(np.round(ps.pos[fluid, 1] / dx, 6))
    np.testing.assert_allclose(y_f, np.arange(N) + 0.5)
    y_w = np.unique(np.round(ps.pos[wall, 1] / dx, 6))
    np.testing.assert_allclose(y_w, np.r_[-np.arange(layers)[::-1] - 0.5,
                                          N + np.arange(layers) + 0.5])
    assert sim.setup.periodic == ((0.0, cols * dx), None)
    assert sim.needs.periodic == (True, False) and sim.needs.walls
    assert sim.setup.velocity_scale == pytest.approx(np.sqrt(10.0 * L))
    assert sim.setup.attrs["body_force"] == 10.0


def test_poiseuille_free_surface_has_one_wall_and_hydrostatic_start():
    cfg = config(top="free_surface", gravity=(5.0, -8.0))
    sim = assemble(cfg)
    ps = sim.particles
    wall = ps.indices(WALL)
    assert ps.pos[wall, 1].max() < 0.0  # no upper wall
    fluid = ps.indices(FLUID)
    np.testing.assert_allclose(ps.p[fluid], 1000.0 * 8.0 * (L - ps.pos[fluid, 1]))


def test_plan_of_a_non_newtonian_channel_includes_the_strain_rate_stage():
    text = str(plan(config(rheology={"model": "power_law", "K": 1.0, "n": 0.5})))
    assert "strain rate and viscosity" in text and "viscous_shao_lo" in text
    assert "strain rate" not in str(plan(config()))


@pytest.mark.parametrize("opts, words", [
    ({"dx": 3e-4}, "not a whole number of particle spacings"),
    ({"dx": 5e-4}, "at least 4 are needed"),
    ({"length": 1.25e-3, "dx": 1e-4}, "not a whole number"),
    ({"top": "lid"}, "top"),
])
def test_bad_geometry_is_a_config_error_naming_the_field(opts, words):
    with pytest.raises(ConfigError, match=words):
        config(**opts)


def test_free_surface_without_downward_gravity_is_refused():
    with pytest.raises(ConfigError, match="downward gravity"):
        assemble(config(top="free_surface", gravity=(1.0, 0.0)))


def test_nothing_driving_the_flow_asks_for_a_velocity_scale():
    with pytest.raises(ConfigError, match="velocity_scale"):
        assemble(config(gravity=(0.0, 0.0)))
    sim = assemble(config(gravity=(0.0, 0.0), velocity_scale=1e-3))
    assert sim.scheme.c0 == 0.1  # scheme.sound_speed wins over the scale


def test_couette_plate_carries_u0_and_bottom_wall_is_at_rest():
    u0 = 2e-3
    sim = assemble(config("couette", gravity=(0.0, 0.0), wall_velocity=u0))
    ps = sim.particles
    wall = ps.indices(WALL)
    top = wall[ps.pos[wall, 1] > L]
    bottom = wall[ps.pos[wall, 1] < 0]
    assert np.all(ps.vel[top] == [u0, 0.0]) and np.all(ps.vel[bottom] == 0.0)
    assert sim.setup.velocity_scale == u0


def test_moving_plate_keeps_its_velocity_and_translates_through_the_period():
    """Walls get zero acceleration from the WCSPH integrator, so the plate keeps u0 exactly
    and moves u0 t (wrapping in x); the dummy boundary sees v_w = 2 u0 - fluid average."""
    u0 = 0.02  # fast, so that the plate crosses several neighbour-list skins
    sim = assemble(config("couette", gravity=(0.0, 0.0), wall_velocity=u0))
    ps = sim.particles
    wall = ps.indices(WALL)
    top_ids = np.sort(ps.id[wall[ps.pos[wall, 1] > L]])
    x0 = ps.in_id_order("pos")[top_ids, 0].copy()
    scheme = sim.scheme
    scheme.initialise()
    t = 0.0
    for _ in range(1000):
        dt = scheme.time_step()
        scheme.step(dt)
        t += dt
    pos = ps.in_id_order("pos")
    vel = ps.in_id_order("vel")
    assert np.all(vel[top_ids] == [u0, 0.0])
    period = sim.setup.periodic[0][1]
    shift = np.mod(pos[top_ids, 0] - x0, period)
    np.testing.assert_allclose(shift, np.mod(u0 * t, period), rtol=0, atol=1e-12)
    assert u0 * t > 0.5 * L / N  # really moved: neighbour rebuilds, and the last column
    assert sim.neighbors.builds > 1  # wrapped through x = period
    assert np.any(pos[top_ids, 0] < x0)
    # the fluid next to the plate is dragged forward, the bottom row much less
    fluid = ps.indices(FLUID)
    y = ps.pos[fluid, 1]
    u = ps.vel[fluid, 0]
    assert u[y > L - L / N].mean() > 0.05 * u0
    assert u[y > L - L / N].mean() > 10 * abs(u[y < L / N].mean())


def test_binned_mean_against_a_naive_loop():
    rng = np.random.default_rng(3)
    y = rng.uniform(-0.1, 1.1, 500)
    v = rng.normal(size=500)
    got = binned_mean(y, v, 0.0, 1.0, 7)
    edges = np.linspace(0.0, 1.0, 8)
    for k in range(7):
        sel = (y >= edges[k]) & (y < edges[k + 1])
        assert got[k] == pytest.approx(v[sel].mean(), rel=1e-12)
    assert np.isnan(binned_mean(np.array([0.05]), np.array([1.0]), 0.0, 1.0, 3)[1:]).all()


def test_profile_probe_points_are_bin_centres_and_read_u():
    sim = assemble(config(bins=5))
    probe = next(p for p in sim.setup.probes if isinstance(p, VelocityProfile))
    np.testing.assert_allclose(probe.centres, (np.arange(5) + 0.5) * L / 5)
    ps = sim.particles
    ps.vel[:, 0] = ps.pos[:, 1] * 3.0  # u = 3 y
    np.testing.assert_allclose(probe(sim), 3.0 * probe.centres, rtol=1e-12)
    with pytest.raises(ValueError, match="bins >= 1"):
        VelocityProfile("p", "m s-1", "x", y0=1.0, y1=0.0, bins=3)


def test_profile_probe_is_written_with_its_coordinates(tmp_path):
    from sphkit.engine.runner import run

    ds = run(config(), output=tmp_path / "p.nc", progress=False)
    assert ds["velocity_profile"].dims == ("probe_time", "velocity_profile_point")
    np.testing.assert_allclose(ds["velocity_profile_y"].values, (np.arange(N) + 0.5) * L / N)
    assert ds["velocity_profile"].attrs["units"] == "m s-1"


@pytest.mark.parametrize("name", ["poiseuille", "couette", "poiseuille_carreau"])
def test_examples_load_and_plan(examples, name):
    cfg = load_config(examples / f"{name}.toml")
    p = plan(cfg)
    assert p.counts["fluid"] > 0 and p.counts["wall"] > 0
