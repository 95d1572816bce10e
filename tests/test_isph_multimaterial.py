"""isph_three_step with several densities: sand (1950-2650 kg/m3) under water.

The physical facts: hydrostatic pressure across a density jump gives no force (the volume
form of the pressure gradient), a two-layer tank stays at rest with both levels fixed, the
Shepard filter does not mix the materials' densities, and the slope of the landslide scenes
has no holes that the free-surface test would take for a surface inside the water."""

import numpy as np
import pytest

import sphkit
from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble
from sphkit.engine.config import validate_config
from sphkit_plugins.schemes._isph_loops import pressure_gradient_loop

G = 9.81
H, HS, W, DX = 0.5, 0.24, 1.0, 0.02  # water top, sand top, width, spacing (m)


def two_layer_tank(rho_s, scheme=None, end_time=1.0):
    return validate_config({
        "run": {"end_time": end_time, "output_interval": end_time / 4,
                "probe_interval": end_time / 20, "progress": False},
        "scene": {"name": "geometry", "dx": DX, "fluids": [
            {"shape": "rectangle", "x0": 0, "y0": 0, "x1": W, "y1": HS, "material": "sand"},
            {"shape": "rectangle", "x0": 0, "y0": HS, "x1": W, "y1": H, "material": "water"}],
            "walls": [{"shape": "box", "x0": 0, "y0": 0, "x1": W, "y1": 1.4 * H}]},
        "scheme": scheme or {"name": "isph_three_step"},
        "kernel": {"name": "cubic_spline", "h_over_dx": 1.5},
        "boundary": {"name": "dummy_particles"},
        "materials": [
            {"name": "water", "density": 1000.0,
             "rheology": {"model": "newtonian", "mu": 1e-3}},
            {"name": "sand", "density": rho_s, "rheology": {"model": "newtonian", "mu": 1e-3}}],
    })


def hydrostatic(y, rho_s):
    return np.where(y > HS, 1000 * G * (H - y), 1000 * G * (H - HS) + rho_s * G * (HS - y))


@pytest.mark.parametrize("rho_s", [1950.0, 2650.0])
def test_hydrostatic_pressure_across_the_interface_gives_no_spurious_force(rho_s):
    """With the exact two-layer hydrostatic pressure, grad p / rho = -g inside each layer.
    Within 2.5 dx of the interface the paper's form (40) is off by 22 m/s^2 (1.95) and
    50 m/s^2 (2.65); the volume form by 2.9 and 4.9 m/s^2 (the kernel smooths the kink
    of p(y)), measured: bounds 0.6 g for the volume form and > 2 g for (40)."""
    sim = assemble(two_layer_tank(rho_s))
    sim.scheme.initialise()
    ps, nb = sim.particles, sim.neighbors
    nb.update(ps)
    ps.p[:] = hydrostatic(ps.pos[:, 1], rho_s)
    f = ps.indices(FLUID)
    x, y = ps.pos[f, 0], ps.pos[f, 1]
    rows = f[(x > 0.1) & (x < 0.9) & (y > 0.1) & (y < 0.4)]
    near = np.abs(ps.pos[rows, 1] - HS) < 2.5 * DX
    no = np.zeros(len(ps), dtype=np.bool_)
    err = {}
    for volume in (False, True):
        out = np.zeros((len(ps), 2))
        pressure_gradient_loop(sim.kernel, volume)(rows, no, False, False, no, no, ps.pos,
                                                   ps.rho, ps.p, ps.m, nb.start, nb.index,
                                                   sim.h, nb.px, nb.py, out)
        res = np.hypot(out[rows, 0], out[rows, 1] + G)
        err[volume] = (res[near].max(), res[~near].max())
    print(f"\nrho_s = {rho_s}: |grad p/rho + g| at the interface: eq. 40 {err[False][0]:.2f}, "
          f"volume form {err[True][0]:.2f} m/s^2; away from it {err[True][1]:.3f} m/s^2")
    assert err[True][0] < 0.6 * G
    assert err[False][0] > 2 * G
    assert err[True][1] < 0.01 * G


def test_shepard_filter_keeps_each_materials_density():
    """At rest on the lattice the Shepard re-initialisation returns every density (over all
    materials it raised water next to sand by 24% and lowered the sand by 18%)."""
    cfg = sphkit.load_config(
        "examples/landslide.toml",
        overrides={"scene.dx": 0.05, "scheme": {"name": "isph_three_step"}})
    sim = assemble(cfg)
    sim.scheme.initialise()
    ps, nb = sim.particles, sim.neighbors
    f = ps.indices(FLUID)
    out = ps.rho.copy()
    sim.scheme._shepard(f, ps.pos, ps.rho, ps.m, ps.kind, ps.material, nb.start, nb.index,
                        sim.h, nb.px, nb.py, out)
    np.testing.assert_allclose(out[f], ps.rho[f], rtol=1e-12)


@pytest.mark.parametrize("dx", [0.05, 0.02])
def test_slope_has_no_holes_taken_for_a_free_surface(dx):
    """The landslide's fluid fills the lattice up to the slope: no particle more than
    1.5 dx below the still-water level is flagged as free surface at t = 0 (lattice points
    on the 45 degree slope line were dropped or kept by rounding, which left one-particle
    holes, 27 of them flagged inside the water at dx = 0.05, and water under the sand)."""
    cfg = sphkit.load_config("examples/landslide.toml", overrides={
        "scene.dx": dx, "scheme": {"name": "isph_three_step"}})
    sim = assemble(cfg)
    sim.scheme.initialise()
    ps = sim.particles
    f = ps.indices(FLUID)
    deep = ps.pos[f, 1] < 1.6 - 1.5 * dx
    assert not ps.free_surface[f][deep].any()
    sand = ps.material[f] == sim.material_names.index("sand")
    # the sand triangle: legs 0.65 m, its hypotenuse on the slope, area 0.65^2 / 2
    assert sand.sum() * dx**2 == pytest.approx(0.65**2 / 2, rel=0.1)


def test_two_layer_tank_stays_at_rest_with_fixed_levels(tmp_path):
    """Sand (1950 kg/m3) under water, both Newtonian, from p = 0, 1 s: the water surface and
    the interface stay within half a spacing of their initial heights and the largest speed
    stays below 0.15 sqrt(g H) (the spurious motion of an inviscid fluid at rest, see
    docs/schemes/isph.md, Known limits). Measured with the defaults (density_relaxation = 1,
    the corrected gradient of pressure_gradient = 'auto'): top within 0.0038 m, interface
    0.0023 m, 0.173 m/s. (density_relaxation = 0 with the corrected gradient lets the
    column settle: the top 0.036 m down by 1 s; with the symmetric gradient it was 0.14 m/s
    and within half a spacing.) The instantaneous pressure of that motion swings by ~20% at
    the bottom from frame to frame, so the pressure is checked by the test above, not
    here."""
    scheme = {"name": "isph_three_step", "artificial_viscosity": 0.1}
    ds = sphkit.run(two_layer_tank(1950.0, scheme), output=tmp_path / "two_layer.nc")
    fluid = ds.kind.values == "fluid"
    water = fluid & (ds.material.values == "water")
    sand = fluid & (ds.material.values == "sand")
    y = ds.y.values
    top = y[:, water].max(axis=1) + DX / 2
    interface = y[:, sand].max(axis=1) + DX / 2
    speed = np.hypot(ds.u.values[:, fluid], ds.v.values[:, fluid]).max(axis=1)
    print(f"\nwater top drift {np.abs(top - H).max():.4f} m, interface drift "
          f"{np.abs(interface - HS).max():.4f} m, max speed {speed.max():.3f} m/s")
    assert np.abs(top - H).max() < 0.5 * DX
    assert np.abs(interface - HS).max() < 0.5 * DX
    assert speed.max() < 0.15 * np.sqrt(G * H)
