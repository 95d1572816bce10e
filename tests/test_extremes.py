"""Stability at the extremes, each test asserting a physical outcome: viscosity ratios to 1e6,
power-law indices 0.2 and 1.5, a fluid at rest (shear rate 0 everywhere), a Bingham layer on a
slope that must hold below its yield stress and flow above it.

Setups (SI): 1 mm channels of a rho = 1000 kg/m^3 fluid, cubic spline with h = 1.5 dx, WCSPH
with an explicit sound speed, Adami no-slip walls. Tolerances are the measured errors of the
stated resolution with a margin, quoted at each assertion.
"""

import math

import numpy as np
import pytest

from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble
from sphkit.engine.config import validate_config
from sphkit.engine.registry import get_registry
from sphkit.engine.runner import run_simulation
from sphkit_plugins.rheology import BUILTIN_RHEOLOGIES
from sphkit_plugins.scenes._probes import binned_mean
from sphkit_plugins.scenes.poiseuille import steady_profile

L = 1.0e-3  # m
RHO = 1000.0  # kg/m^3


def make(scene, rheology, rows, end, gravity=(0.0, 0.0), sound_speed=0.1, output=None,
         scheme=None, max_steps=None, **scene_opts):
    run_opts = {"end_time": end, "output_interval": output or end, "progress": False}
    if max_steps:
        run_opts["max_steps"] = max_steps
    raw = {
        "run": run_opts,
        "scene": {"name": scene, "width": L, "dx": L / rows, **scene_opts},
        "scheme": {"name": "wcsph", "sound_speed": sound_speed, **(scheme or {})},
        "kernel": {"name": "cubic_spline", "h_over_dx": 1.5},
        "materials": [{"name": "fluid", "density": RHO, "rheology": rheology}],
        "gravity": list(gravity),
    }
    return validate_config(raw)


def run(cfg, tmp_path, name="run.nc"):
    sim = assemble(cfg)
    run_simulation(sim, tmp_path / name, progress=False)
    return sim


def fluid_state(sim):
    ps = sim.particles
    f = ps.indices(FLUID)
    return ps, f


def rheology_of(cfg):
    mat = cfg.material("fluid")
    return mat.rheology.cls, mat.rheology.options


# -- Couette: steady profile u0 y / L and uniform mu = mu(u0 / L) for any rheology ----------
COUETTE_EXTREMES = {
    # mu_0 / mu_inf = 1e6; at rest mu = 1e4 Pa s (first dt 3e-10 s), at the plate's rate
    # u0 / L = 316 1/s mu = 1.01 Pa s
    "carreau_ratio_1e6": ({"model": "carreau_yasuda", "mu_0": 1.0e4, "mu_inf": 1.0e-2,
                           "lambda": 316.0, "n": 0.2}, 0.316, 5.0),
    # n = 0.2 with the default floor and cap (1e-6 ... 1e6 Pa s): rest 1e6 Pa s, flow 1 Pa s
    "power_law_n0.2": ({"model": "power_law", "K": 1.0, "n": 0.2}, 1.0e-3, 0.1),
    # n = 1.5: shear-thickening, rest at the floor 1e-3 Pa s, flow 1 Pa s
    "power_law_n1.5": ({"model": "power_law", "K": 1.0, "n": 1.5, "mu_min": 1e-3,
                        "mu_max": 1e3}, 1.0e-3, 0.1),
}


@pytest.mark.parametrize("case", list(COUETTE_EXTREMES))
def test_couette_at_extreme_rheologies_is_linear_with_uniform_viscosity(tmp_path, case):
    """Start-up Couette flow (10 rows, 5 ms = 5 rho L^2 / mu_flow): whatever the rheology, the
    steady profile is u0 y / L and mu = mu(u0 / L) everywhere. Measured: L2 profile error
    0.2-0.8 %, mu within 2.5 % in the interior rows and 8 % in the rows next to the walls
    (the wall rows' shear rate comes from the extrapolated wall velocity)."""
    rheology, u0, c0 = COUETTE_EXTREMES[case]
    rows = 10
    cfg = make("couette", rheology, rows, end=5e-3, sound_speed=c0, output=1e-3,
               wall_velocity=u0)
    sim = run(cfg, tmp_path)
    ps, f = fluid_state(sim)
    assert np.all(np.isfinite(ps.vel)) and np.all(np.isfinite(ps.mu))
    y = ps.pos[f, 1]
    u = ps.vel[f, 0]
    err = np.sqrt(np.sum((u - u0 * y / L) ** 2) / np.sum((u0 * y / L) ** 2))
    cls, params = rheology_of(cfg)
    mu_flow = float(cls.viscosity(np.array([u0 / L]), params)[0])
    mu_rest = float(cls.viscosity(np.zeros(1), params)[0])
    rows_mu = binned_mean(y, ps.mu[f], 0.0, L, rows) / mu_flow
    print(f"{case}: mu rest/flow = {mu_rest / mu_flow:.3g}, L2 error {err:.4f}, "
          f"mu/mu(u0/L) by row {np.round(rows_mu, 3)}")
    assert max(mu_rest / mu_flow, mu_flow / mu_rest) >= 1e3  # really spans the extreme range
    assert err < 0.015
    np.testing.assert_allclose(rows_mu[1:-1], 1.0, atol=0.04)
    np.testing.assert_allclose(rows_mu, 1.0, atol=0.12)
    assert np.all(np.abs(ps.vel[f, 1]) < 1e-3 * u0)


def test_first_step_of_a_ratio_1e6_fluid_at_rest_is_set_by_mu_0():
    """At rest the Carreau-Yasuda fluid has mu_0 = 1e6 mu_inf everywhere and dt is
    viscous_factor h^2 rho / mu_0; the run then adapts (the test above takes ~4400 steps, not
    the ~1e7 a step fixed by mu_0 would need)."""
    rheology, u0, c0 = COUETTE_EXTREMES["carreau_ratio_1e6"]
    sim = assemble(make("couette", rheology, 10, end=1e-3, sound_speed=c0, wall_velocity=u0))
    sim.scheme.initialise()
    ps, f = fluid_state(sim)
    # the plate has already sheared the top rows; everywhere else the fluid is at rest
    assert ps.mu[f].max() == pytest.approx(1.0e4, rel=1e-12)
    assert np.mean(np.isclose(ps.mu[f], 1.0e4, rtol=1e-9)) > 0.6
    assert sim.scheme.time_step() == pytest.approx(0.125 * sim.h**2 * RHO / 1.0e4, rel=1e-12)


# -- Poiseuille at n = 0.2 and n = 1.5 against the exact profile ----------------------------
POISEUILLE_N = {
    # n = 0.2, K = 5 Pa s^0.2: mu from 5 Pa s at the wall to the 50 Pa s cap (|y| < 0.56 L/2);
    # the SPH wall stress error is amplified 1/n = 5 times in the velocity
    "n0.2": ({"model": "power_law", "K": 5.0, "n": 0.2, "mu_max": 50.0}, 0.05),
    # n = 1.5: mu from 1.71 Pa s at the wall to the 0.1 Pa s floor near the centreline
    "n1.5": ({"model": "power_law", "K": 1.0, "n": 1.5, "mu_min": 0.1}, 0.1),
}


def test_poiseuille_power_law_n1_5_matches_the_exact_profile(tmp_path):
    """Shear-thickening n = 1.5, 10 rows, 4 ms (steady from ~1 ms): measured L2 error 4.8 %."""
    rheology, c0 = POISEUILLE_N["n1.5"]
    cfg = make("poiseuille", rheology, 10, end=4e-3, gravity=(10.0, 0.0), sound_speed=c0)
    sim = run(cfg, tmp_path)
    ps, f = fluid_state(sim)
    exact = steady_profile(cfg, ps.pos[f, 1])
    err = np.sqrt(np.sum((ps.vel[f, 0] - exact) ** 2) / np.sum(exact**2))
    print(f"power law n = 1.5, 10 rows: L2 error {err:.4f}")
    assert err < 0.07
    mu = ps.mu[f]
    assert mu.min() >= 0.1 and mu.max() < 2.0  # floor respected, thickest at the walls


def _poiseuille_error(tmp_path, case, rows):
    rheology, c0 = POISEUILLE_N[case]
    cfg = make("poiseuille", rheology, rows, end=2e-3, gravity=(10.0, 0.0), sound_speed=c0)
    sim = run(cfg, tmp_path, f"{case}_{rows}.nc")
    ps, f = fluid_state(sim)
    exact = steady_profile(cfg, ps.pos[f, 1])
    return float(np.sqrt(np.sum((ps.vel[f, 0] - exact) ** 2) / np.sum(exact**2)))


@pytest.mark.slow
def test_poiseuille_power_law_n1_5_at_20_rows_slow(tmp_path):
    """n = 1.5 at 20 rows: measured L2 error 1.46 % (4.8 % at 10 rows)."""
    err = _poiseuille_error(tmp_path, "n1.5", 20)
    print(f"power law n = 1.5, 20 rows: L2 error {err:.4f}")
    assert err < 0.025


@pytest.mark.slow
def test_poiseuille_power_law_n0_2_converges_slow(tmp_path):
    """n = 0.2 (cap 10 x the wall viscosity, 140 000 steps at 20 rows): the hardest case.
    The shear is concentrated in a wall layer where u ~ tau^(1/n) = tau^5, so the SPH
    near-wall stress error is amplified five-fold in the velocity: measured L2 errors 51 %
    at 10 rows and 29 % at 20 rows (order 0.8). Asserted: it converges, and the 20-row
    error stays below 35 %."""
    coarse = _poiseuille_error(tmp_path, "n0.2", 10)
    fine = _poiseuille_error(tmp_path, "n0.2", 20)
    print(f"power law n = 0.2: L2 error {coarse:.4f} (10 rows), {fine:.4f} (20 rows)")
    assert fine < 0.65 * coarse
    assert fine < 0.35


# -- a fluid at rest stays at rest -----------------------------------------------------------
@pytest.mark.parametrize("cls", BUILTIN_RHEOLOGIES, ids=lambda c: c.name)
def test_fluid_at_rest_stays_at_rest_with_its_rest_viscosity(tmp_path, cls):
    """No body force, walls at rest: the shear rate is 0 everywhere, every model must give its
    finite rest viscosity (the limit, not 0^negative), and nothing may move over 300 steps
    (the rest viscosities of the example parameters reach 1e5 Pa s, so the steps are tiny):
    |u| stays below 1e-15 m/s (the SPH forces on a uniform lattice at p = 0 vanish by
    symmetry up to rounding)."""
    params = dict(cls.example_params)
    cfg = make("poiseuille", {"model": cls.name, **params}, 10, end=1.0,
               velocity_scale=1e-3, max_steps=300)
    sim = run(cfg, tmp_path)
    ps, f = fluid_state(sim)
    assert sim.step == 300
    for field in ("pos", "vel", "rho", "p"):
        assert np.all(np.isfinite(ps.fields[field])), field
    assert np.abs(ps.vel).max() < 1e-15
    reg = get_registry()
    rest = float(np.asarray(reg.get("rheology", cls.name).viscosity(
        np.zeros(1), cls.Options.model_validate(params)))[0])
    if ps.has("shear_rate"):
        assert np.abs(ps.shear_rate[f]).max() < 1e-9
    np.testing.assert_allclose(ps.mu[f], rest, rtol=1e-9)
    assert np.isfinite(rest) and rest > 0


def tank_at_rest(tmp_path, rheology, name):
    """A 1 mm x 0.5 mm tank at rest under gravity for 1 ms (two acoustic crossings of the
    depth at c0 = 1 m/s), hydrostatic start; returns (max fluid speed m/s, mu min, mu max)."""
    raw = {
        "run": {"end_time": 1e-3, "output_interval": 5e-4, "progress": False},
        "scene": {"name": "hydrostatic_tank", "width": 1e-3, "depth": 5e-4, "dx": 5e-5,
                  "material": "fluid"},
        "scheme": {"name": "wcsph", "sound_speed": 1.0},
        "kernel": {"name": "cubic_spline", "h_over_dx": 1.5},
        "materials": [{"name": "fluid", "density": RHO, "rheology": rheology}],
    }
    sim = run(validate_config(raw), tmp_path, name)
    ps, f = fluid_state(sim)
    assert np.all(np.isfinite(ps.vel)) and np.all(np.isfinite(ps.p))
    speed = float(np.sqrt(np.sum(ps.vel[f] ** 2, axis=1)).max())
    return speed, float(ps.mu[f].min()), float(ps.mu[f].max()), sim


@pytest.mark.parametrize("model", [
    {"model": "carreau_yasuda", "mu_0": 1.0, "mu_inf": 1e-6, "lambda": 1.0, "n": 0.2},
    {"model": "power_law", "K": 1.0, "n": 0.2, "mu_max": 2.0},
    {"model": "bingham", "mu_p": 0.2, "tau_y": 2.0, "regularisation": "papanastasiou",
     "m": 0.9},
], ids=["carreau_1e6", "power_law_0.2", "bingham"])
def test_tank_at_rest_under_gravity_is_as_quiet_as_a_newtonian_one(tmp_path, model):
    """A strongly shear-thinning fluid at rest, where its viscosity is most sensitive to
    noise in the shear rate (near-zero rates give the rest viscosity, 1 to 2 Pa s here):
    no instability, the viscosity stays at its rest value, and the spurious motion of the
    hydrostatic start is no larger than that of a Newtonian fluid with the rest viscosity
    (measured: equal to within 0.4 %; max speeds 1e-6 to 1.7e-6 m/s, i.e. displacements below
    1e-4 dx over the run)."""
    cls = get_registry().get("rheology", model["model"])
    params = cls.Options.model_validate({k: v for k, v in model.items() if k != "model"})
    rest = float(cls.viscosity(np.zeros(1), params)[0])
    speed, mu_lo, mu_hi, sim = tank_at_rest(tmp_path, model, "nn.nc")
    ref, _, _, _ = tank_at_rest(tmp_path, {"model": "newtonian", "mu": rest}, "ref.nc")
    print(f"{model['model']}: max speed {speed:.3e} m/s (Newtonian mu = {rest:.3g}: "
          f"{ref:.3e}), mu {mu_lo:.4g} ... {mu_hi:.4g} Pa s, {sim.step} steps")
    assert speed <= 1.1 * ref
    assert speed * sim.t < 1e-3 * sim.dx
    assert rest >= mu_hi > (1 - 1e-3) * rest and mu_lo > 0.99 * rest


# -- a Bingham layer on a slope --------------------------------------------------------------
SLOPE = math.radians(30.0)
G_SLOPE = (9.81 * math.sin(SLOPE), -9.81 * math.cos(SLOPE))  # m/s^2
TAU_DRIVE = RHO * 9.81 * math.sin(SLOPE) * L  # Pa: shear stress at the bed, 4.9 Pa


def slope(tau_y, rows, end, m=10.0, mu_p=0.2):
    """A 1 mm Bingham (Papanastasiou m = 10 s) layer on a 30 degree slope, free surface."""
    rheology = {"model": "bingham", "mu_p": mu_p, "tau_y": tau_y,
                "regularisation": "papanastasiou", "m": m}
    return make("poiseuille", rheology, rows, end=end, gravity=G_SLOPE, sound_speed=1.0,
                output=end / 4, top="free_surface")


def surface_speed(sim):
    ps, f = fluid_state(sim)
    y = ps.pos[f, 1]
    return float(ps.vel[f, 0][y > y.max() - 0.5 * sim.dx].mean())


def test_bingham_layer_on_a_slope_holds_above_and_flows_below_its_yield_stress(tmp_path):
    """tau_y = 1.5 tau_drive: the regularised layer only creeps at its rest viscosity
    mu_p + tau_y m = 75 Pa s, reaching the exact creep speed (channel_flow of the same law)
    within 5 % (measured 1.5 %) in 0.5 ms, 270 x slower than a mu_p fluid would flow.
    tau_y = 0.5 tau_drive: after the same 0.5 ms the layer is already > 10 x faster than the
    creep (measured 18 x) and still accelerating (it yields in its lower half; the slow test
    follows it to steady state)."""
    hold_cfg = slope(1.5 * TAU_DRIVE, 10, end=5e-4)
    hold = run(hold_cfg, tmp_path, "hold.nc")
    creep = float(steady_profile(hold_cfg, np.array([L]))[0])
    newtonian = RHO * G_SLOPE[0] * L**2 / (2 * 0.2)  # a mu_p fluid: 1.2e-2 m/s
    u_hold = surface_speed(hold)
    print(f"hold: surface {u_hold:.3e} m/s, exact creep {creep:.3e}, mu_p fluid {newtonian:.3e}")
    assert creep < 0.01 * newtonian
    assert u_hold == pytest.approx(creep, rel=0.05)
    ps, f = fluid_state(hold)
    assert np.abs(ps.vel[f, 1]).max() < 0.05 * creep  # no slumping, no surface motion
    flow_cfg = slope(0.5 * TAU_DRIVE, 10, end=5e-4)
    flow = run(flow_cfg, tmp_path, "flow.nc")
    u_flow = surface_speed(flow)
    print(f"flow: surface {u_flow:.3e} m/s after 0.5 ms")
    assert u_flow > 10 * creep
    import xarray as xr

    with xr.open_dataset(tmp_path / "flow.nc") as ds:
        top = ds["velocity_profile"].values[:, -1]
    assert np.all(np.diff(top) > 0)  # still accelerating


@pytest.mark.slow
def test_bingham_layer_below_yield_reaches_the_plug_flow_slow(tmp_path):
    """tau_y = 0.5 tau_drive followed to steady state (10 ms, 163 000 steps at 10 rows): the
    upper half moves as a plug (its speed varies by < 3 % of the surface speed; measured
    1.6 %) more than 50 x faster than the held layer creeps. The plug is 14.5 % slower than
    the exact regularised profile (L2 error 14.4 %): the viscosity jumps from ~0.3 Pa s in
    the yielded layer to mu_p + tau_y m = 25 Pa s in the plug, and the Shao-Lo term's
    arithmetic mean (mu_a + mu_b) / 2 stiffens the few yielded rows next to the plug (see
    docs/validation/channel_flows.md; a closed channel with m = 1 s is within 2.2 % at 20
    rows)."""
    cfg = slope(0.5 * TAU_DRIVE, 10, end=1e-2)
    sim = run(cfg, tmp_path)
    ps, f = fluid_state(sim)
    y = ps.pos[f, 1]
    exact = steady_profile(cfg, y)
    u = ps.vel[f, 0]
    err = np.sqrt(np.sum((u - exact) ** 2) / np.sum(exact**2))
    plug = y > 0.5 * L
    spread = (u[plug].max() - u[plug].min()) / u.max()
    creep = float(steady_profile(slope(1.5 * TAU_DRIVE, 10, end=1e-3), np.array([L]))[0])
    u_surf = surface_speed(sim)
    print(f"Bingham slope steady: L2 error {err:.4f}, plug spread {spread:.4f}, surface "
          f"{u_surf:.3e} m/s (exact {exact.max():.3e}, held creep {creep:.3e})")
    assert spread < 0.03
    assert u_surf > 50 * creep
    assert u_surf == pytest.approx(float(steady_profile(cfg, np.array([L]))[0]), rel=0.2)
    assert err < 0.18
