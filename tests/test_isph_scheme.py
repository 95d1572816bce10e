"""isph_three_step as a plugin: options and their errors, boundaries, the plan, the PPE
solvers (agreement on one dam-break step, non-convergence), and the diagnostics it writes."""

import math
import time
import warnings

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import sphkit
from sphkit.api.errors import ConfigError, SolverError
from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble, plan
from sphkit.engine.config import load_config
from sphkit_plugins.schemes.isph_three_step import PPEOptions, lattice_number_density

L = 0.146


def dam_break_config(examples, **over):
    base = {"run.progress": False, "scene.dx": L / 16, "run.end_time": 0.02,
            "run.output_interval": 0.01}
    return load_config(examples / "dam_break_isph.toml", overrides={**base, **over})


def test_registered_with_its_options_documented():
    from sphkit.engine.registry import get_registry

    cls = get_registry().get("scheme", "isph_three_step")
    for name, field in cls.Options.model_fields.items():
        assert field.description, name
    assert cls.Options().ppe.solver == "bicgstab"


def test_lattice_number_density_of_the_cubic_spline():
    from sphkit.engine.registry import get_registry

    c = lattice_number_density(get_registry().get("kernel", "cubic_spline"), 1.5)
    assert abs(c - 1.00344) < 1e-5


@pytest.mark.parametrize("key, value, words", [
    ("scheme.alpha", 1.5, "scheme.alpha"),
    ("scheme.ppe.solver", "sor", "scheme.ppe.solver"),
    ("scheme.free_surface.density_ratio", 1.2, "density_ratio"),
    ("scheme.densty", "summation", "unknown key"),
])
def test_bad_options_name_the_field(examples, key, value, words):
    with pytest.raises(ConfigError, match=words):
        dam_break_config(examples, **{key: value})


def test_dynamic_boundary_is_refused_with_the_reason(examples):
    cfg = dam_break_config(examples, **{"boundary": {"name": "dynamic"}})
    with pytest.raises(ConfigError, match="equation of state") as err:
        assemble(cfg)
    assert "dummy_particles" in str(err.value)


def test_summation_density_needs_the_papers_walls(examples):
    cfg = dam_break_config(examples, **{"scheme.density": "summation"})
    with pytest.raises(ConfigError, match="wall_pressure = 'ppe'"):
        assemble(cfg)
    assemble(dam_break_config(examples, **{"scheme.density": "summation",
                                           "scheme.wall_pressure": "ppe"}))


def test_cg_is_refused_for_a_non_symmetric_matrix(examples):
    with pytest.raises(ConfigError, match="symmetric"):
        assemble(dam_break_config(examples, **{"scheme.ppe.solver": "cg"}))


def test_amg_without_pyamg_is_a_clear_error(examples):
    """pyamg is optional: without it, preconditioner = 'amg' is refused at assembly."""
    try:
        import pyamg  # noqa: F401
    except ImportError:
        with pytest.raises(ConfigError, match="pyamg"):
            assemble(dam_break_config(examples, **{"scheme.ppe.preconditioner": "amg"}))
    else:
        assemble(dam_break_config(examples, **{"scheme.ppe.preconditioner": "amg"}))


def test_plan_lists_only_the_needed_stages(examples):
    newtonian = plan(dam_break_config(examples))
    names = [s.name for s in newtonian.stages]
    assert "strain rate and viscosity" not in names  # Newtonian: no strain-rate stage
    assert "pressure Poisson equation" in names
    inviscid = plan(dam_break_config(examples, **{
        "materials.water.rheology": {"model": "newtonian", "mu": 0.0},
        "scheme.artificial_viscosity": 0.0}))
    assert "viscous step" not in [s.name for s in inviscid.stages]
    assert "mu" not in inviscid.fields


def test_edge_and_dummy_walls_of_the_tank(examples):
    """The paper's walls: one row of edge particles facing the fluid, the rest dummies that
    each take the nearest edge; normals point into the walls."""
    cfg = dam_break_config(examples, **{"scheme.wall_pressure": "ppe"})
    sim = assemble(cfg)
    ps = sim.particles
    walls = ps.indices(1)
    edge = ps.is_edge[walls]
    dx = sim.dx
    x, y = ps.pos[walls, 0], ps.pos[walls, 1]
    # bottom wall: edge row at y = -dx/2 exactly
    bottom = (x > dx) & (x < 0.584 - dx)
    assert np.all(edge[bottom] == np.isclose(y[bottom], -0.5 * dx))
    # outer faces are dummies
    assert not edge[np.isclose(x, -2.5 * dx)].any()
    rows = sim.scheme._rows_of_ids(ps.edge_id[walls])
    assert np.all(ps.is_edge[rows])
    n = ps.wall_normal[walls]
    np.testing.assert_allclose(n[bottom & edge], np.tile([0.0, -1.0], ((bottom & edge).sum(), 1)))


def one_step_system(examples, steps=12, dx_fraction=24):
    cfg = dam_break_config(examples, **{"scene.dx": L / dx_fraction})
    sim = assemble(cfg)
    sc = sim.scheme
    sc.initialise()
    for _ in range(steps + 1):
        sc.step(sc.time_step())
    return sc.ppe, sc.ppe_guess


def test_three_solvers_agree_on_one_dam_break_step(examples):
    """bicgstab (aggregation-multigrid and Jacobi preconditioned), sparse LU and the paper's
    Jacobi iteration (39) on the same assembled system: each meets its tolerance on the true
    residual, and the pressures agree to the accuracy that tolerance implies (relative
    residual 1e-8 times a condition-number allowance of 1e3); their costs are printed."""
    ppe, x0 = one_step_system(examples)
    results = {}
    for label, solver, pre in [("bicgstab+aggregation", "bicgstab", "aggregation"),
                               ("bicgstab+jacobi", "bicgstab", "jacobi"),
                               ("direct", "direct", "none"), ("jacobi", "jacobi", "none")]:
        x = x0.copy()
        t0 = time.perf_counter()
        res = ppe.solve(x, PPEOptions(solver=solver, preconditioner=pre, tolerance=1e-8,
                                      max_iterations=200000))
        results[label] = (x, res, time.perf_counter() - t0)
        assert res.converged, (label, res)
        assert res.residual <= 1e-8 * (1 + 1e-6) or solver == "direct"
    # the multigrid cycle takes a fraction of the Jacobi-preconditioned iterations
    assert (results["bicgstab+aggregation"][1].iterations
            <= 0.25 * results["bicgstab+jacobi"][1].iterations)
    ref = results["direct"][0]
    print(f"\nPPE of {len(ref)} unknowns, nnz {ppe.matrix.nnz}:")
    for solver, (x, res, wall) in results.items():
        err = np.linalg.norm(x - ref) / np.linalg.norm(ref)
        print(f"  {solver:20s} iterations {res.iterations:6d}  residual {res.residual:.2e}  "
              f"|p - p_direct| / |p_direct| {err:.2e}  {1e3 * wall:8.2f} ms")
        assert err <= 1e3 * 1e-8


def test_compiled_bicgstab_matches_scipys_on_one_dam_break_step(examples):
    """sphkit's compiled BiCGSTAB (the default) and scipy's, with the same preconditioner
    (the multigrid cycle, then the inverse diagonal) from the same warm start, meet the
    tolerance on the true residual and agree with the LU solution to within what that
    tolerance allows (1e-8 residual, condition allowance 1e3); their iteration counts agree
    within 20% (the same algorithm; rounding differs)."""
    ppe, x0 = one_step_system(examples)
    ref = spla.spsolve(ppe.matrix.tocsc(), ppe.rhs)
    for pre in ("aggregation", "jacobi"):
        _compiled_matches_scipy(ppe, x0, ref, pre)
    with pytest.raises(ValueError, match="backend 'cupy'"):
        ppe.solve(x0.copy(), PPEOptions(), backend="cupy")


def _compiled_matches_scipy(ppe, x0, ref, preconditioner):
    opts = PPEOptions(solver="bicgstab", preconditioner=preconditioner, tolerance=1e-8,
                      max_iterations=5000)
    out = {}
    for backend in ("numba", "scipy"):
        x = x0.copy()
        res = ppe.solve(x, opts, backend=backend)
        out[backend] = res
        assert res.converged and res.residual <= 1e-8 * (1 + 1e-6), (backend, res)
        assert np.linalg.norm(x - ref) / np.linalg.norm(ref) <= 1e3 * 1e-8
    n, s = out["numba"].iterations, out["scipy"].iterations
    print(f"\n{preconditioner}: iterations compiled {n}, scipy {s}")
    assert abs(n - s) <= 0.2 * s + 2


def test_unconverged_solve_is_reported_then_stops_past_the_bound(examples, tmp_path):
    ppe, x0 = one_step_system(examples, steps=3)
    x = x0.copy()
    res = ppe.solve(x, PPEOptions(solver="jacobi", tolerance=1e-12, max_iterations=3))
    assert not res.converged and res.iterations == 3 and res.residual > 1e-12
    # in a run: below the failure bound a warning and a diagnostic; above it a SolverError
    cfg = dam_break_config(examples, **{"scheme.ppe": {"solver": "jacobi", "tolerance": 1e-12,
                                                       "max_iterations": 5,
                                                       "fail_residual": 10.0},
                                        "run.end_time": 0.01})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = sphkit.run(cfg, output=tmp_path / "warn.nc")
    assert any("PPE not converged" in str(w.message) for w in caught)
    assert float(ds.ppe_unconverged.max()) >= 1
    cfg = cfg.with_overrides({"scheme.ppe.fail_residual": 1e-6})
    with pytest.raises(SolverError, match="relative residual .* after 5 iterations of jacobi"):
        sphkit.run(cfg, output=tmp_path / "fail.nc")


def test_diagnostics_written_per_frame(examples, tmp_path):
    ds = sphkit.run(dam_break_config(examples), output=tmp_path / "d.nc")
    for name in ("ppe_iterations", "ppe_iterations_mean", "ppe_iterations_max",
                 "ppe_residual", "ppe_residual_max", "ppe_unconverged",
                 "free_surface_particles", "density_error", "dt"):
        assert name in ds, name
    assert np.all(ds.ppe_residual.values[1:] <= 1e-4 * (1 + 1e-6))
    assert np.all(ds.free_surface_particles.values > 0)
    assert np.all(ds.density_error.values < 0.02)


def test_diagnostics_written_per_step(examples, tmp_path):
    """Every step's dt, PPE iterations and residual and surface count are on the ``step``
    dimension: as many as the run took, their dt summing to the simulated time, each
    residual within the tolerance, and the per-frame maximum equal to the steps' maximum."""
    ds = sphkit.run(dam_break_config(examples), output=tmp_path / "s.nc")
    n = int(ds.attrs["steps"])
    assert ds.sizes["step"] == n
    assert float(ds.step_dt.sum()) == pytest.approx(float(ds.time[-1]), rel=1e-9)
    assert np.all(np.diff(ds.step_time.values) > 0)
    np.testing.assert_allclose(np.cumsum(ds.step_dt.values), ds.step_time.values, rtol=1e-9)
    assert np.all(ds.step_ppe_residual.values <= 1e-4 * (1 + 1e-6))
    assert np.all(ds.step_ppe_iterations.values >= 1)
    assert np.all(ds.step_free_surface_particles.values > 0)
    assert float(ds.ppe_iterations_max[1:].max()) == float(ds.step_ppe_iterations.max())


def test_time_step_follows_eq_45(examples):
    """dt = alpha h / u_max when the speed limits; alpha scales it linearly."""
    sims = []
    for alpha in (0.1, 0.2):
        sim = assemble(dam_break_config(examples, **{"scheme.alpha": alpha}))
        sim.scheme.initialise()
        sim.particles.vel[sim.particles.indices(FLUID)] = [2.0, 0.0]
        sims.append(sim.scheme.time_step())
        assert sims[-1] == pytest.approx(alpha * sim.h / 2.0)
    assert sims[1] == pytest.approx(2 * sims[0])


@pytest.mark.parametrize("method", ["density", "divergence", "both"])
def test_free_surface_detection_flags_the_top_row_of_a_tank(examples, method):
    """On the lattice of a tank at rest each criterion flags the top fluid row and nothing
    else: the summation density there is 0.73 of full support and div r = 1.23 (second row
    0.97 and 1.80, against the example's thresholds 0.9 and 1.5). Only the two top-row
    particles touching the side walls, whose support the walls half fill, escape the
    divergence criterion (div r = 1.51)."""
    cfg = load_config(examples / "hydrostatic_tank_carreau.toml", overrides={
        "run.progress": False, "scheme.free_surface.method": method})
    sim = assemble(cfg)
    sim.scheme.initialise()
    ps = sim.particles
    fluid = ps.indices(FLUID)
    x, y = ps.pos[fluid, 0], ps.pos[fluid, 1]
    top = y > y.max() - 0.5 * sim.dx
    flagged = ps.free_surface[fluid]
    assert not flagged[~top].any()
    corner = top & ((x < sim.dx) | (x > 2.0 - sim.dx))
    if method == "divergence":
        assert flagged[top & ~corner].all() and not flagged[corner].any()
    else:
        assert flagged[top].all()
    assert sim.scheme.n_surface == flagged.sum()


def test_thin_neighbour_skin_keeps_one_build_per_step(examples):
    """isph_three_step's own skin (0.05 of the support, wcsph's is 0.1): the list built at
    x* still serves the next step's loops at x_t (x_{t+1} is within dt^2 |a| / 2 of x*), so a
    dam break rebuilds about once per step (measured: 43 builds in the first 40 steps at
    L/16, while the foot accelerates at ~25 g; 219 in 219 steps at L/40), not twice;
    run.neighbor_skin overrides the scheme's."""
    sim = assemble(dam_break_config(examples))
    assert sim.neighbors.skin == pytest.approx(0.05 * sim.neighbors.cutoff)
    sc = sim.scheme
    sc.initialise()
    builds = sim.neighbors.builds
    steps = 40
    for _ in range(steps):
        sc.step(sc.time_step())
    assert sim.neighbors.builds - builds <= 1.1 * steps
    wide = assemble(dam_break_config(examples, **{"run.neighbor_skin": 0.1}))
    assert wide.neighbors.skin == pytest.approx(0.1 * wide.neighbors.cutoff)
    wc = assemble(load_config(examples / "dam_break.toml",
                              overrides={"run.progress": False, "scene.dx": L / 16}))
    assert wc.neighbors.skin == pytest.approx(0.1 * wc.neighbors.cutoff)


def test_first_step_is_bounded_by_the_initial_pressure_acceleration(examples):
    """The first step's sqrt(h / a) bound (eq. 45) uses the acceleration of the scene's
    initial (hydrostatic) pressure: at the column's foot it is far above |g| (24 g at L/16),
    and a first step sized by |g| alone (5x longer) left a 2.4% density error after it."""
    sim = assemble(dam_break_config(examples))
    sc = sim.scheme
    sc.initialise()
    h, g = sim.h, 9.81
    assert sc._amax > 10 * g
    dt = sc.time_step()
    assert dt == pytest.approx(sc.options.alpha * math.sqrt(h / sc._amax), rel=1e-12)
    sc.step(dt)
    assert sc.density_error() < 0.005



def test_ppe_guess_reproduces_the_last_solve(examples):
    """``ppe_guess`` with the assembled system (``ppe``) is the step's solve again: the same
    iterations, the same residual, the same pressure on the fluid unknowns."""
    sim = assemble(dam_break_config(examples))
    sc = sim.scheme
    sc.initialise()
    for _ in range(6):
        sc.step(sc.time_step())
    x = sc.ppe_guess.copy()
    res = sc.ppe.solve(x)
    assert (res.iterations, res.residual) == (sc.last.iterations, sc.last.residual)
    ps = sim.particles
    solved = np.flatnonzero(~ps.p_fixed)  # the unknowns' owners, in the unknowns' order
    np.testing.assert_array_equal(x, ps.p[solved])


def test_multigrid_hierarchy_is_reused_between_rebuilds(examples):
    """ppe.multigrid_rebuild_every = 4: the hierarchy is built on one solve in four (or
    sooner), every solve meets the tolerance, and the mean iteration count is within half
    an iteration of building it for every solve (measured: equal on the 12k dam break)."""
    stats = {}
    for every in (1, 4):
        sim = assemble(dam_break_config(examples, **{"scene.dx": L / 24,
                                                     "scheme.ppe.multigrid_rebuild_every":
                                                     every}))
        sc = sim.scheme
        sc.initialise()
        its = []
        for _ in range(40):
            sc.step(sc.time_step())
            assert sc.last.converged and sc.last.residual <= 1e-4 * (1 + 1e-6)
            its.append(sc.last.iterations)
        stats[every] = (np.mean(its), sc.ppe.builds, sc.ppe.reuses)
    print(f"\n(mean iterations, builds, reuses): every solve {stats[1]}, every 4th {stats[4]}")
    assert stats[1][1:] == (40, 0)
    assert 10 <= stats[4][1] <= 20 and stats[4][1] + stats[4][2] == 40
    assert stats[4][0] <= stats[1][0] + 0.5
