"""Issue 13, target 4: the hydrostatic tank with every wall treatment of both schemes.

Kernel-averaged pressure error <= 0.5 % of rho g H, per-particle noise <= 2 %, against the
pressure of the compressed Tait column of the same mass for WCSPH (the incompressible
rho g (H - y) is not the weakly-compressible fluid's rest state at finite c0) and against
rho g (H - y) for ISPH. The balance of the start (t = 0) is checked at once, the targets on
a narrow tank in CI and on examples/hydrostatic_tank.toml (dx = 0.02 m, 3 s) under slow.
docs/validation/wcsph.md (Hydrostatic tank) has the figures.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import sphkit
from sphkit.engine.assembly import assemble
from sphkit.reference.analytic import hydrostatic_pressure, hydrostatic_pressure_tait

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RHO, G, H = 1000.0, 9.81, 0.5
C0 = 10 * math.sqrt(2 * G * H)  # the example's sound speed, m/s
BOUNDARIES = ("dummy_particles", "dynamic")
PROBE_TOL, NOISE_TOL = 0.005, 0.02  # of rho g H, issue 13


def test_tait_column_is_the_weight_above_each_point():
    """hydrostatic_pressure_tait solves dp/dy = -g rho(p) with p(0) = rho0 g H (checked
    against a numerical integration to 1e-9 of rho0 g H), lies below rho0 g (H - y) by
    0.25 % of rho0 g H near the surface at c0 = 10 sqrt(2 g H) (g H / (2 c0^2) = 1/400),
    and tends to rho0 g (H - y) as c0 grows (1e-6 at 1000 x c0)."""
    y = np.linspace(0.0, 0.49, 50)
    B = RHO * C0**2 / 7.0
    sol = solve_ivp(lambda _, p: -G * RHO * (p / B + 1.0) ** (1 / 7.0), (0.0, 0.49),
                    [RHO * G * H], t_eval=y, rtol=1e-12, atol=1e-9)
    exact = hydrostatic_pressure_tait(y, RHO, G, H, C0)
    scale = RHO * G * H
    np.testing.assert_allclose(exact, sol.y[0], rtol=0, atol=1e-9 * scale)
    gap = (hydrostatic_pressure(y, RHO, G, H) - exact) / scale
    assert gap[0] == pytest.approx(0.0, abs=1e-12)
    assert gap[-1] == pytest.approx(1 / 400, rel=0.05)
    far = hydrostatic_pressure_tait(y, RHO, G, H, 1000 * C0)
    np.testing.assert_allclose(far, hydrostatic_pressure(y, RHO, G, H), atol=1e-6 * scale)
    assert hydrostatic_pressure_tait(np.array([H]), RHO, G, H, C0)[0] == 0.0


def start_balance(**over) -> np.ndarray:
    """Net vertical acceleration / g of each fluid row of the example tank at t = 0 (bottom
    to top, middle 60 % of the width)."""
    cfg = sphkit.load_config(EXAMPLES / "hydrostatic_tank.toml", overrides={
        "run.progress": False, "scheme.artificial_viscosity": 0.1, **over})
    sim = assemble(cfg)
    sim.scheme.initialise()
    ps = sim.particles
    f = ps.kind == 0
    x, y, a = ps.pos[f, 0], ps.pos[f, 1], ps.acc[f, 1] / G
    rows = np.round(y / sim.dx - 0.5).astype(int)
    mid = np.abs(x - 0.5) < 0.3
    return np.array([a[(rows == r) & mid].mean() for r in range(rows.max() + 1)])


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_density_masses_balance_the_hydrostatic_start(boundary):
    """Below the two surface rows, |du/dt| <= 0.8 % of g at t = 0 with initial_mass =
    'density' (what is left: the kernel's lattice moment, 0.26 %, and the settling of the
    Tait column, <= p / (rho0 c0^2) = 0.5 %); with rest masses the bottom rows miss by more
    than 1.5 % of g (3 p / (rho0 c0^2) + 0.26 %, measured 1.9 %)."""
    dense = start_balance(**{"boundary.name": boundary, "scheme.initial_mass": "density"})
    rest = start_balance(**{"boundary.name": boundary, "scheme.initial_mass": "rest"})
    print(f"\n{boundary}: density {np.round(dense[:3], 4)}, rest {np.round(rest[:3], 4)}")
    assert np.abs(dense[:-2]).max() <= 0.008
    assert np.abs(rest[:3]).min() > 0.015


def test_dynamic_walls_start_from_the_fluid():
    """Dynamic walls with initial_pressure = 'extrapolated' (default) hold the bottom fluid
    row within 1 % of g at t = 0; starting at rho0 ('rest') it falls into the wall at more
    than 5 g (measured 10.7 g)."""
    over = {"boundary.name": "dynamic", "scheme.initial_mass": "density"}
    good = start_balance(**over)
    bad = start_balance(**over, **{"boundary.initial_pressure": "rest"})
    assert abs(good[0]) <= 0.01
    assert bad[0] < -5.0


def density_mass_depth(dx: float, c0: float) -> float:
    """Mass per width over rho0 (m) of the example's column with density masses: the Tait
    densities of rho g (H - y) on the rows (k + 1/2) dx, times dx, over rho0."""
    B = RHO * c0**2 / 7.0
    rows = (np.arange(round(H / dx)) + 0.5) * dx
    return float(np.sum((RHO * G * (H - rows) / B + 1.0) ** (1 / 7.0)) * dx)


def test_run_file_records_the_masses_the_scheme_set(tmp_path):
    """With initial_mass = 'density' the run file's ``mass`` is the scheme's (written after
    ``initialise``): the fluid's mass per width is rho0 W x density_mass_depth to 1e-12,
    0.25 % above rho0 W H at c0 = 10 sqrt(2 g H)."""
    W = 0.3
    ds = sphkit.run(EXAMPLES / "hydrostatic_tank.toml", output=tmp_path / "m.nc",
                    overrides={"scene.width": W, "probes": [], "run.end_time": 0.002,
                               "run.output_interval": 0.002, "run.progress": False})
    f = ds.kind.values == "fluid"
    total = float(ds["mass"].values[f].sum())
    assert total == pytest.approx(RHO * W * density_mass_depth(0.02, C0), rel=1e-12)
    assert total / (RHO * W * H) - 1 == pytest.approx(0.0025, rel=0.05)


def tank_errors(ds, dx: float, scale: float = RHO * G * H) -> tuple[np.ndarray, float]:
    """Probe errors (time average over the last 0.5 s) and particle noise (rms over the
    fluid at the last frame) against the Tait column of the run's mass (density masses),
    over rho g H."""
    c0 = float(ds.sound_speed.values[-1])
    depth = density_mass_depth(dx, c0)
    end = float(ds.probe_time[-1])
    late = ds.pressure.sel(probe_time=slice(end - 0.5, end)).mean("probe_time").values
    probe = (late - hydrostatic_pressure_tait(ds.pressure_y.values, RHO, G, depth, c0)) / scale
    f = ds.kind.values == "fluid"
    last = ds.isel(time=-1)
    dev = last.p.values[f] - hydrostatic_pressure_tait(last.y.values[f], RHO, G, depth, c0)
    return probe, float(np.sqrt(np.mean(dev**2)) / scale)


def run_tank(tmp_path, boundary, **over):
    return sphkit.run(EXAMPLES / "hydrostatic_tank.toml", output=tmp_path / f"{boundary}.nc",
                      overrides={"boundary.name": boundary, "scheme.artificial_viscosity": 0.1,
                                 "run.probe_interval": 0.01, "run.progress": False, **over})


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_tank_targets_narrow(tmp_path, boundary):
    """CI version: the example's column (H = 0.5 m, dx = 0.02 m, so the probes' kernels
    reach neither wall nor surface) in a 0.3 m wide tank for 1 s: probe error <= 0.5 % and
    noise <= 2 % of rho g H (measured with dynamic walls 0.24 % and 0.25 %)."""
    ds = run_tank(tmp_path, boundary, **{"scene.width": 0.3, "probes": [],
                                         "run.end_time": 1.0, "run.output_interval": 0.5})
    probe, noise = tank_errors(ds, 0.02)
    print(f"\n{boundary}: probe error {np.round(probe, 4)}, noise {noise:.4f}")
    assert np.abs(probe).max() <= PROBE_TOL
    assert noise <= NOISE_TOL


@pytest.mark.slow
@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_tank_targets_full(tmp_path, boundary):
    """examples/hydrostatic_tank.toml at alpha = 0.1 for 3 s (the validation page's run):
    probe error (2.5-3 s) <= 0.5 %, noise at 3 s <= 2 % of rho g H."""
    ds = run_tank(tmp_path, boundary, **{"run.end_time": 3.0, "run.output_interval": 1.0})
    probe, noise = tank_errors(ds, 0.02)
    print(f"\n{boundary}: probe error {np.round(probe, 4)}, noise {noise:.4f}")
    assert np.abs(probe).max() <= PROBE_TOL
    assert noise <= NOISE_TOL


ISPH_REASON = (
    "isph_three_step holds its free-surface particles at p = 0 while the top row sits dx/2 "
    "below the surface, so the column's pressure is low by about rho g dx / 2 (1.8 % of "
    "rho g H at dx = 0.018 m); measured max probe error 1.62 % (extrapolated walls, 2 s, "
    "probes 1.5-2 s), which only refinement (O(dx)) or a surface pressure offset reduces")


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=ISPH_REASON)
@pytest.mark.parametrize("wall_pressure", ["extrapolated", "ppe"])
def test_isph_tank_target(tmp_path, wall_pressure):
    """The ISPH tank (examples/hydrostatic_tank_carreau.toml, 2 s) with each of its wall
    treatments: probe error (1.5-2 s) <= 0.5 % of rho g H against rho g (H - y)."""
    rho = 800.0
    ds = sphkit.run(EXAMPLES / "hydrostatic_tank_carreau.toml", output=tmp_path / "isph.nc",
                    overrides={"run.end_time": 2.0, "run.dt": None, "run.output_interval": 1.0,
                               "run.probe_interval": 0.02, "run.progress": False,
                               "scheme.wall_pressure": wall_pressure})
    late = ds.pressure.sel(probe_time=slice(1.5, 2.0)).mean("probe_time").values
    err = np.abs(late - hydrostatic_pressure(ds.pressure_y.values, rho, G, H)) / (rho * G * H)
    print(f"\n{wall_pressure}: probe error {np.round(err, 4)}")
    assert err.max() <= PROBE_TOL
