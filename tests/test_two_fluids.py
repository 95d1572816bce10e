"""Two fluids at rest in a tank (issue 13, target 5): a heavier layer under a lighter one.

The facts: the hydrostatic start of the geometry scene is the weight of the fluid above in
each lattice column; the density-weighted pressure and harmonic viscosity terms reduce to the
volume forms for one density and conserve momentum pairwise; walls keep their volumes and,
with ``phases = 'nearest'``, continue the pressure of their own material; and wcsph with the
volume forms keeps sand under water (1.95:1) and water under oil (1:1.25) at rest, interface
within dx/2 and speeds below a quarter of sqrt(g dx), where the mass forms do not. Water under
air (1000:1) at rest is a strict xfail with the measured failure; the water column collapsing
in air follows the single-phase front (slow; docs/validation/two_fluids.md)."""

import numpy as np
import pytest

import sphkit
from sphkit.api.particles import FLUID, WALL
from sphkit.engine.assembly import assemble, build_scene
from sphkit.engine.config import validate_config
from sphkit.scenes.hydrostatic import column_hydrostatic
from sphkit.scenes.lattice import lattice
from sphkit.sph import terms

G = 9.81
W, H1, H2, DX = 0.4, 0.2, 0.2, 0.02  # tank width, lower and upper layer depths, spacing (m)
#: spurious speeds at rest must stay below this fraction of sqrt(g dx), the speed a particle
#: gains falling one spacing; measured peaks over 2 s 0.013 and 0.015 m/s (1.95:1, 1:1.25;
#: frames every 0.05 s, docs/validation/two_fluids.md), 0.051 and 0.033 m/s with frames every
#: 0.2 s (the steps land on the frames),
#: against 0.11 m/s here, while the mass forms reach 0.85 m/s by 0.4 s at 1.95:1
SPEED_FRACTION = 0.25
#: the settings of the runs below (docs/validation/two_fluids.md): volume forms, delta-SPH
#: within each material, a little artificial viscosity, masses from the hydrostatic start
WCSPH = {"name": "wcsph", "momentum_forms": "volume", "initial_mass": "density",
         "artificial_viscosity": 0.02, "delta": 0.1}


def two_layers(rho_lower, rho_upper, scheme, end_time, closed=False, mu_upper=1e-3,
               phases="nearest"):
    """A tank W wide with a layer of ``rho_lower`` (H1 deep) under one of ``rho_upper`` (H2),
    hydrostatic start; ``closed``: a lid on the upper layer (air fills the tank)."""
    sides = ["left", "bottom", "right", "top"] if closed else ["left", "bottom", "right"]
    top = H1 + H2 if closed else 1.4 * (H1 + H2)
    return validate_config({
        "run": {"end_time": end_time, "output_interval": end_time / 10,
                "probe_interval": end_time / 50, "progress": False},
        "scene": {"name": "geometry", "dx": DX, "initial_pressure": "hydrostatic", "fluids": [
            {"shape": "rectangle", "x0": 0, "y0": 0, "x1": W, "y1": H1, "material": "lower"},
            {"shape": "rectangle", "x0": 0, "y0": H1, "x1": W, "y1": H1 + H2,
             "material": "upper"}],
            "walls": [{"shape": "box", "x0": 0, "y0": 0, "x1": W, "y1": top, "sides": sides}]},
        "scheme": scheme,
        "kernel": {"name": "wendland_c2", "h_over_dx": 1.5},
        "boundary": {"name": "dummy_particles", "phases": phases},
        "materials": [
            {"name": "lower", "density": rho_lower,
             "rheology": {"model": "newtonian", "mu": 1e-3}},
            {"name": "upper", "density": rho_upper,
             "rheology": {"model": "newtonian", "mu": mu_upper}}],
    })


def interface_and_speed(ds):
    """(largest |interface height - H1| over the frames, m; largest fluid speed, m/s), the
    interface being the top of the lower layer's highest particle (y + dx/2)."""
    fluid = ds.kind.values == "fluid"
    lower = fluid & (ds.material.values == "lower")
    top = ds.y.values[:, lower].max(axis=1) + DX / 2
    speed = np.hypot(ds.u.values[:, fluid], ds.v.values[:, fluid]).max()
    return float(np.abs(top - H1).max()), float(speed)


# -- the pieces ---------------------------------------------------------------------------------
def test_column_hydrostatic_is_the_weight_above_each_particle():
    """Oil (800) over water (1000) on a 0.05 m lattice: p = g int rho dy from the top to each
    particle centre, exactly; a gap of two cells starts the sum again."""
    pts = lattice(0.0, 0.0, 0.1, 0.2, 0.05)
    rho = np.where(pts[:, 1] < 0.1, 1000.0, 800.0)
    p = column_hydrostatic(pts, rho, 0.05, G)
    y = pts[:, 1]
    exact = np.where(y > 0.1, 800 * G * (0.2 - y), 800 * G * 0.1 + 1000 * G * (0.1 - y))
    np.testing.assert_allclose(p, exact, rtol=1e-12)
    gap = np.array([[0.025, 0.025], [0.025, 0.125]])  # two cells apart: separate stacks
    np.testing.assert_allclose(column_hydrostatic(gap, np.full(2, 1000.0), 0.05, G),
                               [1000 * G * 0.025] * 2)


def test_geometry_scene_starts_layers_hydrostatic():
    """initial_pressure = 'hydrostatic' gives each fluid particle the two-layer hydrostatic
    pressure of its height (before the scheme turns it into densities)."""
    setup = build_scene(two_layers(1950.0, 1000.0, WCSPH, 0.1))
    fluid = [b for b in setup.blocks if b.kind == "fluid"]
    y = np.concatenate([b.pos[:, 1] for b in fluid])
    p = np.concatenate([b.pressure for b in fluid])
    top = H1 + H2
    exact = np.where(y > H1, 1000 * G * (top - y), 1000 * G * H2 + 1950 * G * (H1 - y))
    np.testing.assert_allclose(p, exact, rtol=1e-9)


def test_zero_is_the_default_start():
    cfg = two_layers(1950.0, 1000.0, WCSPH, 0.1)
    assert type(cfg.scene.options).model_fields["initial_pressure"].default == "zero"


def test_weighted_pressure_reduces_to_volume_form_and_conserves_momentum():
    m_b, rho_a, p_a, p_b = 0.39, 1000.0, 250.0, 310.0
    vol = terms.pressure_volume(m_b, rho_a, rho_a, p_a, p_b)
    assert terms.pressure_weighted(m_b, rho_a, rho_a, p_a, p_b) == pytest.approx(vol, rel=1e-14)
    # pairwise: m_a C_ab = m_b C_ba at equal volumes V_a = V_b (air 1.2, water 1000)
    v = 4e-4
    ma, mb, ra, rb = 1.2 * v, 1000.0 * v, 1.2, 1000.0
    cab = terms.pressure_weighted(mb, ra, rb, 3.0, 900.0)
    cba = terms.pressure_weighted(ma, rb, ra, 900.0, 3.0)
    assert ma * cab == pytest.approx(mb * cba, rel=1e-12)
    # across 1000:1 the pair pressure is nearly the light particle's: 4.07 Pa from the air's
    # 3 Pa and the water's 900 Pa (the mean, 451.5 Pa, in the volume form)
    ptilde = (rb * 3.0 + ra * 900.0) / (ra + rb)
    assert cab == pytest.approx(2 * v * ptilde / ra, rel=1e-12)
    assert ptilde == pytest.approx(4.075, abs=1e-3)


def test_harmonic_viscosity_keeps_the_thin_fluids_viscosity():
    m_b, rho_a, rho_b, rdw, r2, eta2 = 0.4, 1000.0, 1000.0, -3e3, 4e-4, 9e-6
    same = terms.viscous_volume(m_b, rho_a, rho_b, 1e-3, 1e-3, rdw, r2, eta2)
    assert terms.viscous_harmonic(m_b, rho_a, rho_b, 1e-3, 1e-3, rdw, r2, eta2) == \
        pytest.approx(same, rel=1e-14)
    # air (1.8e-5) next to water (1e-3): 2 mu_a mu_b / (mu_a + mu_b) = 3.54e-5 Pa s, about
    # twice the air's, where the arithmetic mean would give the air half the water's
    k = terms.viscous_harmonic(m_b, rho_a, rho_b, 1.8e-5, 1e-3, rdw, r2, eta2)
    assert k / same == pytest.approx(2 * 1.8e-5 * 1e-3 / (1.8e-5 + 1e-3) / 1e-3, rel=1e-12)
    assert terms.viscous_harmonic(m_b, rho_a, rho_b, 0.0, 0.0, rdw, r2, eta2) == 0.0


def _air_over_water(phases="nearest"):
    cfg = two_layers(1000.0, 1.2, {**WCSPH, "momentum_forms": "weighted"}, 0.1, closed=True,
                     phases=phases)
    sim = assemble(cfg)
    sim.scheme.initialise()
    return sim


def test_walls_keep_their_lattice_volume_across_steps_and_reorderings():
    """A wall takes the material of its nearest fluid particle; under the volume forms its
    m / rho stays dx^2 (it was 1000 dx^2 beside the air), through neighbour rebuilds that
    reorder the particles."""
    sim = _air_over_water()
    ps = sim.particles
    for _ in range(12):
        sim.scheme.step(1e-4)
        walls = ps.indices(WALL)
        sim.scheme._evaluate()
        np.testing.assert_allclose(ps.m[walls] / ps.rho[walls], DX**2, rtol=1e-12)
    assert sim.neighbors.builds >= 1


def test_nearest_phase_walls_continue_the_airs_pressure():
    """The side walls beside the first air row that have fluid within the kernel's support
    (the outermost layer has none and keeps p = 0): with phases = 'nearest' their pressure
    is the air's (a few Pa); with 'mixed' Adami's extrapolation carries the water's
    hydrostatic gradient up into them (-19 to -23 Pa measured)."""
    out = {}
    for phases in ("nearest", "mixed"):
        sim = _air_over_water(phases)
        ps = sim.particles
        w = ps.indices(WALL)
        fluid = ps.pos[ps.indices(FLUID)]
        reach = sim.kops.support * sim.h
        row = w[(np.abs(ps.pos[w, 1] - (H1 + DX / 2)) < 1e-9) & (ps.pos[w, 0] < 0)]
        wet = [i for i in row if np.min(np.hypot(*(fluid - ps.pos[i]).T)) < reach]
        assert len(wet) == 2  # of the three layers
        out[phases] = ps.p[wet]
    assert np.all(np.abs(out["nearest"]) < 1.2 * G * H2 + 1.0)
    assert np.all(out["mixed"] < -10.0)


# -- at rest ------------------------------------------------------------------------------------
@pytest.mark.parametrize("rho_lower, rho_upper", [(1950.0, 1000.0), (1000.0, 800.0)],
                         ids=["sand_under_water", "water_under_oil"])
def test_two_layers_stay_at_rest_with_the_volume_forms(rho_lower, rho_upper, tmp_path):
    """0.4 s (CI): interface within dx/2, speeds below SPEED_FRACTION sqrt(g dx)."""
    ds = sphkit.run(two_layers(rho_lower, rho_upper, WCSPH, 0.4), output=tmp_path / "t.nc")
    drift, speed = interface_and_speed(ds)
    print(f"\n{rho_lower}:{rho_upper} interface drift {drift:.4f} m, max speed {speed:.3f}")
    assert drift < 0.5 * DX
    assert speed < SPEED_FRACTION * np.sqrt(G * DX)


def test_mass_forms_do_not_keep_sand_under_water_at_rest(tmp_path):
    """The same tank with the mass forms (the default): the spurious force across the
    density jump sets the interface moving, above the bound within 0.4 s (0.85 m/s measured
    by 0.4 s in a 2 s run; 0.095 m/s by 0.2 s in a 0.2 s run)."""
    ds = sphkit.run(two_layers(1950.0, 1000.0, {**WCSPH, "momentum_forms": "mass"}, 0.4),
                    output=tmp_path / "t.nc")
    assert interface_and_speed(ds)[1] > SPEED_FRACTION * np.sqrt(G * DX)


@pytest.mark.slow
@pytest.mark.parametrize("rho_lower, rho_upper", [(1950.0, 1000.0), (1000.0, 800.0)],
                         ids=["sand_under_water", "water_under_oil"])
def test_two_layers_stay_at_rest_for_two_seconds(rho_lower, rho_upper, tmp_path):
    """Target 5 at rest: 2 s, interface within dx/2 (measured 0.0006 m at 1.95:1, 0.0042 m
    at 1:1.25; 0.0005 and 0.0038 m on the docs page), speeds below SPEED_FRACTION sqrt(g dx)."""
    ds = sphkit.run(two_layers(rho_lower, rho_upper, WCSPH, 2.0), output=tmp_path / "t.nc")
    drift, speed = interface_and_speed(ds)
    assert drift < 0.5 * DX
    assert speed < SPEED_FRACTION * np.sqrt(G * DX)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=sphkit.InstabilityError,
                   reason="water under air (1000:1) at rest with wcsph: blows up at 0.75-0.84 s "
                   "with the weighted forms (docs/validation/two_fluids.md)")
def test_water_under_air_stays_at_rest(tmp_path):
    scheme = {**WCSPH, "momentum_forms": "weighted"}
    ds = sphkit.run(two_layers(1000.0, 1.2, scheme, 2.0, closed=True, mu_upper=1.8e-5),
                    output=tmp_path / "t.nc")
    drift, speed = interface_and_speed(ds)
    assert drift < 0.5 * DX
    assert speed < SPEED_FRACTION * np.sqrt(G * DX)


@pytest.mark.slow
def test_water_column_collapsing_in_air_follows_the_single_phase_front():
    """Target 5, the collapse: the dam-break column at L/10 to T = 6, alone and in air
    (weighted forms, docs/scripts/two_fluids.py's configs): both complete and the fronts
    differ by less than 5 % while the single-phase front is short of the far wall."""
    import runpy
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "docs" / "scripts" / "two_fluids.py"
    mod = runpy.run_path(str(script), run_name="check")
    single, air = mod["collapse_front"](False), mod["collapse_front"](True)
    assert single[0][-1] == pytest.approx(6.0, rel=1e-6)
    assert air[0][-1] == pytest.approx(6.0, rel=1e-6)
    diff, _ = mod["front_difference"](single, air)
    assert diff < 0.05
