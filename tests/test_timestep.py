"""WCSPH time-step control with variable viscosity: the viscous limit uses the largest
effective kinematic viscosity present, dt shrinks as the viscosity grows, the default safety
factor is stable, and a deliberately too-large one is caught by blow-up detection."""

import numpy as np
import pytest

from sphkit.api.errors import InstabilityError
from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble
from sphkit.engine.config import validate_config
from sphkit.engine.runner import open_run, run_simulation
from sphkit.reference.analytic import poiseuille_newtonian_transient
from sphkit_plugins.scenes.poiseuille import steady_profile

L = 1.0e-3  # m, channel width
RHO = 1000.0  # kg/m^3
F = 10.0  # m/s^2, driving acceleration
CARREAU = {"model": "carreau_yasuda", "mu_0": 1.0, "mu_inf": 0.05, "lambda": 0.5, "n": 0.3}


def channel(rheology, rows=10, scheme=None, end=1e-3, output=2.5e-4, force=F):
    raw = {
        "run": {"end_time": end, "output_interval": output, "progress": False},
        "scene": {"name": "poiseuille", "width": L, "dx": L / rows},
        "scheme": {"name": "wcsph", "sound_speed": 0.1, **(scheme or {})},
        "kernel": {"name": "cubic_spline", "h_over_dx": 1.5},
        "materials": [{"name": "fluid", "density": RHO, "rheology": rheology}],
        "gravity": [force, 0.0],
    }
    return validate_config(raw)


def limits(sim):
    """The three candidate limits of WCSPH.time_step, recomputed here (s)."""
    ps, o = sim.particles, sim.scheme.options
    f = ps.indices(FLUID)
    vmax = np.sqrt(np.max(np.sum(ps.vel[f] ** 2, axis=1)))
    amax = np.sqrt(np.max(np.sum(ps.acc[f] ** 2, axis=1)))
    acoustic = o.cfl * sim.h / (sim.scheme.c0 + vmax)
    force = o.force_factor * np.sqrt(sim.h / amax) if amax > 0 else np.inf
    return acoustic, force


def test_viscous_limit_uses_the_largest_effective_viscosity_of_a_sheared_fluid():
    """A Carreau-Yasuda channel with its exact steady profile imposed: mu varies across the
    channel (0.23 ... ~1 Pa s); dt must be viscous_factor h^2 / max(mu / rho), i.e. set by the
    centre rows (the least sheared), not by the mean viscosity nor by the rest value mu_0."""
    cfg = channel(CARREAU)
    sim = assemble(cfg)
    ps = sim.particles
    f = ps.indices(FLUID)
    ps.vel[f, 0] = steady_profile(cfg, ps.pos[f, 1])
    sim.scheme.initialise()  # computes shear rate, mu and forces for this state
    mu = ps.mu[f]
    assert mu.max() / mu.min() > 3.0  # really non-Newtonian across the channel
    # the mu the stage holds is the rheology's at the SPH shear rate
    from sphkit_plugins.rheology.carreau_yasuda import CarreauYasuda

    params = cfg.material("fluid").rheology.options
    np.testing.assert_allclose(mu, CarreauYasuda.viscosity(ps.shear_rate[f], params),
                               rtol=1e-14)
    nu_max = np.max(mu / ps.rho[f])
    viscous = sim.scheme.options.viscous_factor * sim.h**2 / nu_max
    acoustic, force = limits(sim)
    assert viscous < 0.5 * min(acoustic, force)  # the viscous limit binds
    dt = sim.scheme.time_step()
    assert dt == pytest.approx(viscous, rel=1e-12)
    h2 = sim.scheme.options.viscous_factor * sim.h**2
    assert dt < h2 / np.mean(mu / ps.rho[f]) * 0.9  # not the mean viscosity
    assert dt > h2 * RHO / params.mu_0 * 1.001  # not the rest value: no row is at rest


def test_viscous_limit_is_on_kinematic_viscosity_across_materials():
    """Two fluids at rest side by side: the lighter, less viscous one has the larger mu / rho
    and sets dt, although the other has the larger mu."""
    raw = {
        "run": {"end_time": 1e-3, "output_interval": 1e-3, "progress": False},
        "scene": {"name": "geometry", "dx": 1e-4, "velocity_scale": 1e-3,
                  "fluids": [
                      {"shape": "rectangle", "x0": 0.0, "y0": 0.0, "x1": 1e-3, "y1": 1e-3,
                       "material": "light"},
                      {"shape": "rectangle", "x0": 1e-3, "y0": 0.0, "x1": 2e-3, "y1": 1e-3,
                       "material": "heavy"}],
                  "walls": [{"shape": "box", "x0": 0.0, "y0": 0.0, "x1": 2e-3, "y1": 2e-3}]},
        "scheme": {"name": "wcsph", "sound_speed": 0.1},
        "kernel": {"name": "cubic_spline", "h_over_dx": 1.5},
        "materials": [
            {"name": "light", "density": 500.0,
             "rheology": {"model": "newtonian", "mu": 1.0}},  # nu = 2e-3 m^2/s
            {"name": "heavy", "density": 2650.0,
             "rheology": {**CARREAU, "mu_0": 2.0}}],  # at rest: nu = 7.5e-4 m^2/s
        "gravity": [0.0, 0.0],
    }
    sim = assemble(validate_config(raw))
    sim.scheme.initialise()
    ps = sim.particles
    f = ps.indices(FLUID)
    heavy = ps.material[f] == sim.material_names.index("heavy")
    assert ps.mu[f][heavy].max() == pytest.approx(2.0)  # rest viscosity mu_0
    nu_light = 1.0 / ps.rho[f][~heavy].min()
    dt = sim.scheme.time_step()
    assert dt == pytest.approx(sim.scheme.options.viscous_factor * sim.h**2 / nu_light,
                               rel=1e-12)


@pytest.mark.parametrize("mu", [0.1, 1.0, 10.0, 100.0])
def test_dt_shrinks_as_viscosity_grows_and_the_run_stays_stable(tmp_path, mu):
    """Newtonian start-up: the first dt is viscous_factor h^2 rho / mu (so dt ~ 1/mu), and a
    run over the same number of viscous times (same number of steps) stays stable and
    matches the Morris et al. (1997) series. The body force grows with mu (F = 10 mu m/s^2
    per Pa s) so that u_max = 1.25e-3 m/s and the Mach number stay the same."""
    nu = mu / RHO
    t_visc = L**2 / nu  # s
    force = F * mu
    cfg = channel({"model": "newtonian", "mu": mu}, end=0.2 * t_visc, output=0.1 * t_visc,
                  force=force)
    sim = assemble(cfg)
    sim.scheme.initialise()
    dt0 = sim.scheme.time_step()
    assert dt0 == pytest.approx(0.125 * sim.h**2 * RHO / mu, rel=1e-12)
    run_simulation(sim, tmp_path / "run.nc", progress=False)
    assert sim.step == pytest.approx(0.2 * t_visc / dt0, rel=0.02)
    ps = sim.particles
    f = ps.indices(FLUID)
    exact = poiseuille_newtonian_transient(ps.pos[f, 1], sim.t, force, nu, L)
    err = np.sqrt(np.sum((ps.vel[f, 0] - exact) ** 2) / np.sum(exact**2))
    print(f"mu = {mu} Pa s: dt = {dt0:.3e} s, {sim.step} steps, L2 error {err:.4f}")
    assert err < 0.03  # 10 rows: 1.1-1.3% measured at t = 0.2 L^2/nu


def test_default_viscous_factor_is_stable_for_a_shear_thinning_fluid(tmp_path):
    cfg = channel(CARREAU, end=2e-3)
    sim = assemble(cfg)
    run_simulation(sim, tmp_path / "run.nc", progress=False)
    ps = sim.particles
    f = ps.indices(FLUID)
    assert np.all(np.isfinite(ps.vel)) and np.all(np.abs(ps.vel[f, 1]) < 1e-3 * ps.vel[f, 0].max())
    exact = steady_profile(cfg, ps.pos[f, 1])
    assert 0.5 * exact.max() < ps.vel[f, 0].max() < 1.2 * exact.max()


@pytest.mark.parametrize("rheology", [{"model": "newtonian", "mu": 1.0}, CARREAU],
                         ids=["newtonian", "carreau_yasuda"])
def test_too_large_viscous_factor_is_caught_by_blow_up_detection(tmp_path, rheology):
    """viscous_factor = 0.5 (4x the default; the measured limit of this setup is 0.175-0.2 for
    the Newtonian fluid) makes the explicit viscous update unstable: the runner raises
    InstabilityError naming the step, the particle and the quantity, and the file keeps the
    frames written so far. (Measured: step 8 Newtonian, step 46 Carreau-Yasuda, whose
    shear-thinning first damps the growing mode; at 0.25 it saturates as visible noise instead,
    see docs/validation/channel_flows.md.)"""
    cfg = channel(rheology, scheme={"viscous_factor": 0.5}, end=4e-3)
    sim = assemble(cfg)
    out = tmp_path / "run.nc"
    with pytest.raises(InstabilityError) as info:
        run_simulation(sim, out, progress=False)
    exc = info.value
    msg = str(exc)
    print(msg)
    assert exc.quantity in ("speed", "velocity", "position")
    assert 0 < exc.step < 200 and exc.particle is not None
    assert f"step {exc.step}" in msg and f"particle {exc.particle}" in msg
    assert "safety factor" in msg or "not finite" in msg
    ds = open_run(out)
    assert ds.attrs["status"].startswith("unstable")
    assert ds.sizes["time"] >= 1 and np.all(np.isfinite(ds["u"].values[0]))
