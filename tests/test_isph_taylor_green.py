"""isph_three_step in a closed domain: the Taylor-Green vortex (issue 13, target 1).

A fluid that fills a periodic box has no free surface. Before, the density-ratio detector
flagged interior particles wherever the particles of the vortex had drawn apart (13 steps
into the Re 100 run at L/25), p = 0 was imposed there in the middle of the flow and the run
failed a step later; with the detector off the particles still gathered along the
stagnation lines until the solve failed (t = 0.28 s). The scheme now knows a closed domain
from the scene (periodic axes, walls all round, every cell of the room occupied), flags no
particle in it, keeps the pressure level at the mean of the scene's pressure, keeps the
continuity density to the domain's volume and shifts the particles (Lind et al. 2012, with
the velocity carried to the new position).
"""

import math

import numpy as np
import pytest

import sphkit
from sphkit.api.particles import ParticleSet
from sphkit.engine.assembly import assemble
from sphkit.engine.config import load_config
from sphkit.engine.registry import get_registry
from sphkit.reference.analytic import taylor_green_kinetic_energy
from sphkit.scenes.lattice import lattice
from sphkit.sph.neighbors import NeighborList
from sphkit_plugins.schemes._isph_loops import number_density_loop
from sphkit_plugins.schemes._isph_walls import fills_domain
from sphkit_plugins.schemes.isph_three_step import lattice_number_density


def two_decay_times(Re: float) -> float:
    """Two e-folding times Re / (16 pi^2) of the kinetic energy (U = L = 1), s."""
    return Re / (8.0 * math.pi**2)


def tg_config(examples, n: int, Re: float, end: float, **over):
    base = {"run.progress": False, "scene.dx": 1.0 / n, "run.end_time": end,
            "run.output_interval": end, "run.probe_interval": end / 20,
            "scheme": {"name": "isph_three_step"},
            "materials": [{"name": "fluid", "density": 1.0,
                           "rheology": {"model": "newtonian", "mu": 1.0 / Re}}]}
    return load_config(examples / "taylor_green.toml", overrides={**base, **over})


def energy_error(ds, Re: float) -> float:
    """Largest |E - E_exact| / E_exact over the probe samples after t = 0."""
    t = ds.probe_time.values
    ke = ds.kinetic_energy.values
    exact = taylor_green_kinetic_energy(t, Re)
    return float(np.max(np.abs(ke[1:] - exact[1:]) / exact[1:]))


# -- what the scene tells: a fluid that fills its domain ------------------------------------
DX = 0.1
BOX = np.concatenate([lattice(-0.3, -0.3, 1.3, 0, DX), lattice(-0.3, 1, 1.3, 1.3, DX),
                      lattice(-0.3, 0, 0, 1, DX), lattice(1, 0, 1.3, 1, DX)])
FULL = lattice(0, 0, 1, 1, DX)
CHANNEL = np.concatenate([lattice(0, -0.3, 1, 0, DX), lattice(0, 1, 1, 1.3, DX)])
NONE = np.zeros((0, 2))


@pytest.mark.parametrize("walls, fluid, periodic, closed", [
    (NONE, FULL, ((0.0, 1.0), (0.0, 1.0)), True),           # Taylor-Green
    (NONE, FULL[1:], ((0.0, 1.0), (0.0, 1.0)), False),      # one cell empty
    (NONE, FULL, ((0.0, 1.0), None), False),                # open along y
    (CHANNEL, FULL, ((0.0, 1.0), None), True),              # full periodic channel
    (CHANNEL, lattice(0, 0, 1, 0.5, DX), ((0.0, 1.0), None), False),  # half full
    (BOX, FULL, (None, None), True),                        # walls all round, full
    (BOX, lattice(0, 0, 1, 0.8, DX), (None, None), False),  # a tank with air above
    (BOX[~((BOX[:, 1] > 1) & (np.abs(BOX[:, 0] - 0.5) < 0.2))], FULL, (None, None),
     False),                                                # a hole in the lid
])
def test_fills_domain(walls, fluid, periodic, closed):
    assert fills_domain(walls, fluid, DX, periodic) is closed


def test_fills_domain_wraps_positions_into_the_period():
    """A lattice shifted by whole periods, or by a fraction of dx within dx/4, is the same
    full box."""
    per = ((0.0, 1.0), (0.0, 1.0))
    shifted = FULL + np.array([3.0, -2.0])
    assert fills_domain(NONE, shifted, DX, per)
    rng = np.random.default_rng(1)
    assert fills_domain(NONE, FULL + rng.uniform(-0.2, 0.2, FULL.shape) * DX, DX, per)


def test_closed_domain_flags_no_surface_particle(examples):
    """Taylor-Green with the particles displaced by up to 0.2 dx: the detector alone flags
    interior particles of the closed box (the bug); the scheme flags none, at the start and
    after steps, and the dam break (open above) still gets its surface."""
    over = {"scene.perturbation": 0.2, "scene.seed": 3}
    sim = assemble(tg_config(examples, 25, 100.0, 0.1, **over))
    assert sim.scheme.closed
    sim.scheme.initialise()
    assert sim.scheme.n_surface == 0
    for _ in range(5):
        sim.scheme.step(sim.scheme.time_step())
        assert sim.scheme.n_surface == 0
        assert not sim.particles.free_surface.any()
    off = assemble(tg_config(examples, 25, 100.0, 0.1, **over,
                             **{"scheme.free_surface.closed_domain": "off"}))
    off.scheme.initialise()
    assert not off.scheme.closed
    assert off.scheme.n_surface > 0  # interior particles flagged by the density ratio
    dam = assemble(load_config(examples / "dam_break_isph.toml",
                               overrides={"scene.dx": 0.146 / 8, "run.progress": False}))
    dam.scheme.initialise()
    assert not dam.scheme.closed and dam.scheme.n_surface > 0


def test_detector_is_blind_to_the_periodic_seam():
    """A fluid layer periodic in x with free surfaces above and below: the density-ratio
    detector (eq. 48) on the pair list through the periodic images flags whole rows, the
    same at the seam x = 0 = L as mid-period (the rows within the kernel's reach of either
    surface)."""
    kernel = get_registry().get("kernel", "cubic_spline")
    dx, hdx = 0.02, 1.5
    h = hdx * dx
    pos = lattice(0.0, 0.0, 0.4, 0.2, dx)
    n = len(pos)
    ps = ParticleSet(pos, np.zeros(n, dtype=int), np.zeros(n, dtype=int),
                     np.full(n, 1000 * dx * dx), np.full(n, 1000.0))
    nl = NeighborList(kernel.support * h, 0.1 * h, ((0.0, 0.4), None))
    nl.build(ps)
    sigma, divr = np.empty(n), np.empty(n)
    nfluid = np.empty(n, dtype=np.int64)
    number_density_loop(kernel)(ps.pos, ps.rho, ps.m, ps.kind, nl.start, nl.index, h,
                                nl.px, nl.py, sigma, divr, nfluid)
    surf = sigma * dx * dx < 0.95 * lattice_number_density(kernel, hdx)
    rows = np.rint(ps.pos[:, 1] / dx - 0.5).astype(int)
    flagged_rows = {r for r in range(10) if surf[rows == r].all()}
    for r in range(10):  # every row all flagged or none
        assert surf[rows == r].all() or not surf[rows == r].any(), r
    # the top and bottom rows are surface, the middle of the layer is not
    assert {0, 9} <= flagged_rows and not {4, 5} & flagged_rows
    np.testing.assert_allclose(sigma[rows == 5], sigma[rows == 5][0], rtol=1e-12)


# -- the Taylor-Green vortex -----------------------------------------------------------------
def test_taylor_green_re100_runs_and_decays(examples, tmp_path):
    """Re 100 at dx = L/25 over two decay times with the defaults: the run completes with
    every solve converged, the kinetic energy follows exp(-16 pi^2 t / Re) to 4% at every
    probe (2.7% measured with these probe times, 2.3% when no step is cut short to land on
    one; the error is the scheme's at this resolution, 4.2% at L/50, see
    docs/schemes/isph.md), and the fluid's volume sum m / rho stays the box's, 1 m^2."""
    Re = 100.0
    T = two_decay_times(Re)
    ds = sphkit.run(tg_config(examples, 25, Re, T), output=tmp_path / "tg.nc")
    assert ds.attrs["status"] == "completed"
    assert float(ds.ppe_unconverged.sum()) == 0
    assert float(ds.free_surface_particles.max()) == 0
    err = energy_error(ds, Re)
    print(f"\nTaylor-Green Re 100 L/25: largest energy error {err:.4f}")
    assert err < 0.04
    volume = np.sum(ds.mass.values / ds.rho.values[-1])  # m^2 (per unit depth)
    assert abs(volume - 1.0) < 1e-10


@pytest.mark.slow
def test_taylor_green_convergence_re100(examples, tmp_path):
    """Re 100, L/25, L/50, L/100 over two decay times: every run completes and the energy
    error stays below 6% (measured without probe-time cuts: 2.3%, 4.2%, 4.7%; it does not
    fall under refinement, see docs/schemes/isph.md)."""
    Re = 100.0
    T = two_decay_times(Re)
    errs = {n: energy_error(sphkit.run(tg_config(examples, n, Re, T),
                                       output=tmp_path / f"tg{n}.nc"), Re)
            for n in (25, 50, 100)}
    print("\nTaylor-Green Re 100 energy errors:", errs)
    assert max(errs.values()) < 0.06


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 13 target 1 not reached: the ISPH energy "
                   "error does not fall under refinement (docs/schemes/isph.md)")
def test_taylor_green_target_order(examples, tmp_path):
    """The issue's target: observed order >= 1.5 between L/50 and L/100 and <= 0.5% at
    L/100 (Re 100)."""
    Re = 100.0
    T = two_decay_times(Re)
    errs = {n: energy_error(sphkit.run(tg_config(examples, n, Re, T),
                                       output=tmp_path / f"tg{n}.nc"), Re)
            for n in (50, 100)}
    assert math.log2(errs[50] / errs[100]) >= 1.5 and errs[100] <= 0.005
