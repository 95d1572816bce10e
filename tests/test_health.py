"""Health checks (sphkit/engine/health.py): the runs of issue 14's table that completed with
garbage are flagged, their clean neighbours are not, error bounds stop a run like a blow-up,
the config is validated, and the energy budget is what its formula says."""

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

import sphkit
from sphkit.api.errors import ConfigError, InstabilityError
from sphkit.engine.assembly import assemble
from sphkit.engine.health import HealthError, HealthMonitor, HealthWarning, resolve_settings
from sphkit.engine.runner import open_run

L12 = 0.146 / 12  # m: the dam break's column width over 12
QUIET = {"run.progress": False}


def run(examples, name, out, **over):
    """Run an example with overrides; health warnings are returned in the dataset's status."""
    cfg = sphkit.load_config(examples / f"{name}.toml", overrides={**QUIET, **over})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HealthWarning)
        return sphkit.run(cfg, output=out)


def flagged(ds, var):
    return f"{var} above" in ds.attrs["status"]


def bound_of(ds, check):
    return json.loads(ds.attrs["health_settings"])[check][1]


# -- issue 14's table, a test per row, each against the same case at its default setting --
def test_wcsph_dam_break_l12_cfl_077_is_flagged(examples, tmp_path):
    """Row 1: WCSPH dam break L/12 at cfl 0.77. Measured (0.1 s): density error 41 %,
    energy created 58 % of the initial energy; at cfl 0.25 2.9 % and none."""
    over = {"scene.dx": L12, "run.end_time": 0.1, "run.output_interval": 0.02}
    clean = run(examples, "dam_break", tmp_path / "clean.nc", **over)
    assert clean.attrs["status"] == "completed"
    bad = run(examples, "dam_break", tmp_path / "bad.nc", **over, **{"scheme.cfl": 0.77})
    assert bad.attrs["status"].startswith("completed with health warnings")
    assert flagged(bad, "health_density_error") and flagged(bad, "health_energy")
    assert bad.health_density_error.max() > 2 * bound_of(bad, "density_error")
    assert bad.health_energy.max() > 0.1  # energy created: more than 10 % of E_0
    assert clean.health_energy.max() <= 1e-9  # the clean run only dissipates


def test_wcsph_taylor_green_cfl_067_is_flagged(examples, tmp_path):
    """Row 2: WCSPH Taylor-Green at cfl 0.67, dx = 0.04 m, to 0.6 s: it completes with a
    density error of 92 % and a kinetic energy 7.9x its initial value (energy created 280x
    E_0, most of it elastic), flagged from t = 0.3 s; at cfl 0.25 the kinetic energy decays
    and nothing is flagged."""
    over = {"scene.dx": 0.04, "run.end_time": 0.6, "run.output_interval": 0.1,
            # the example as measured for docs/health.md, before its convergence corrections
            # (with them the cfl 0.67 run ends in a speed blow-up instead)
            "scheme.gradient_correction": False, "scheme.viscous_normalisation": False,
            "scheme.shifting_velocity": False}
    clean = run(examples, "taylor_green", tmp_path / "clean.nc", **over)
    assert clean.attrs["status"] == "completed"
    assert np.all(np.diff(clean.energy_kinetic.values) < 0)
    bad = run(examples, "taylor_green", tmp_path / "bad.nc", **over, **{"scheme.cfl": 0.67})
    assert bad.attrs["status"].startswith("completed with health warnings")
    assert flagged(bad, "health_density_error") and flagged(bad, "health_energy")
    ke = bad.energy_kinetic.values
    assert ke.max() > 4 * ke[0]  # no driving: the kinetic energy was created
    assert bad.health_density_error.max() > 0.5


def test_isph_dam_break_l12_alpha_0999_is_flagged(examples, tmp_path):
    """Row 3: ISPH dam break L/12 at alpha 0.999. Measured (0.2 s): density error up to
    30 % (issue 14: 28 %), over the 5 % bound from t = 0.06 s; 1.9 % at the default 0.25."""
    over = {"scene.dx": L12, "run.end_time": 0.2, "run.output_interval": 0.02}
    clean = run(examples, "dam_break_isph", tmp_path / "clean.nc", **over)
    assert clean.attrs["status"] == "completed"
    assert clean.health_density_error.max() < bound_of(clean, "density_error")
    bad = run(examples, "dam_break_isph", tmp_path / "bad.nc", **over,
              **{"scheme.alpha": 0.999})
    assert flagged(bad, "health_density_error")
    assert bad.health_density_error.max() > 0.1


def test_wcsph_dam_break_l24_cfl1_c20_is_flagged_in_every_frame(examples, tmp_path):
    """Row 4: WCSPH dam break L/24, cfl 1, c0 = 20 m/s: every frame after the start over the
    density bound (5 Mach^2 = 7.2 %); measured 18-51 % to 0.1 s."""
    bad = run(examples, "dam_break", tmp_path / "bad.nc",
              **{"run.end_time": 0.1, "run.output_interval": 0.02, "scheme.cfl": 1.0,
                 "scheme.sound_speed": 20.0})
    err = bad.health_density_error.values
    assert np.all(err[1:] > bound_of(bad, "density_error"))
    assert "in 5 frame(s)" in bad.attrs["status"]


# -- modes, bounds, output --------------------------------------------------------------------
def test_error_bound_stops_the_run_with_frames_kept(examples, tmp_path):
    out = tmp_path / "err.nc"
    cfg = sphkit.load_config(examples / "dam_break.toml", overrides={
        **QUIET, "scene.dx": L12, "run.end_time": 0.1, "run.output_interval": 0.02,
        "scheme.cfl": 0.77, "run.health.density_error": {"mode": "error", "bound": 0.08}})
    with pytest.raises(HealthError) as info:
        sphkit.run(cfg, output=out)
    err = info.value
    assert isinstance(err, InstabilityError)
    assert err.check == "density_error" and err.value > err.bound == 0.08
    msg = str(err)
    assert "\n" not in msg
    for part in ("density_error", f"step {err.step}", "t = ", f"{err.value:.4g}", "0.08"):
        assert part in msg
    ds = open_run(out)
    assert ds.attrs["status"].startswith("unstable: health check density_error")
    # the frame that failed is written, and every frame before it
    assert ds.sizes["time"] >= 2 and ds.time.values[-1] == pytest.approx(err.time)
    assert ds.health_density_error.values[-1] == pytest.approx(err.value)


def test_cli_exits_non_zero_on_an_error_bound(examples, tmp_path):
    out = tmp_path / "cli.nc"
    res = subprocess.run(
        [sys.executable, "-m", "sphkit.cli", "run", str(examples / "dam_break.toml"), "-o",
         str(out), "--no-progress", "--set", f"scene.dx={L12}", "--set", "run.end_time=0.04",
         "--set", "scheme.cfl=0.77", "--set", "run.health.density_error=\"error\""],
        capture_output=True, text=True, env={**os.environ, "HDF5_USE_FILE_LOCKING": "FALSE"})
    assert res.returncode != 0
    assert "health check density_error failed" in res.stderr


def test_warning_names_check_time_and_size_and_off_skips(examples, tmp_path):
    cfg = sphkit.load_config(examples / "dam_break.toml", overrides={
        **QUIET, "scene.dx": L12, "run.end_time": 0.04, "run.output_interval": 0.02,
        "scheme.cfl": 0.77, "run.health.energy": "off", "run.health.volume": 1e-6})
    with pytest.warns(HealthWarning, match="health_density_error above 0.05 from t = 0.02"):
        ds = sphkit.run(cfg, output=tmp_path / "w.nc")
    status = ds.attrs["status"]
    assert "x the bound" in status and "health_volume above 1e-06" in status
    assert "health_energy" not in ds and "energy_kinetic" not in ds  # off: not measured
    for v in ("health_density_error", "health_volume", "health_mass"):
        assert ds[v].dims == ("time",) and ds[v].attrs["units"] == "1"
        assert ds[v].attrs["long_name"] and ds[v].attrs["health_check"]
    assert json.loads(ds.attrs["health_settings"])["energy"][0] == "off"


def test_settings_resolve_defaults_scheme_then_config(examples):
    sim = assemble(sphkit.load_config(examples / "dam_break.toml", overrides={
        "scheme.sound_speed": 20.0, "run.health.volume": {"mode": "error"},
        "run.health.mass": 1e-3}))
    s = resolve_settings(sim.scheme, sim.config.run.health)
    mach = sim.setup.velocity_scale / 20.0
    assert s["density_error"].mode == "warn"
    assert s["density_error"].bound == pytest.approx(5 * mach**2)  # wcsph: 5 Mach^2
    assert (s["volume"].mode, s["volume"].bound) == ("error", 0.05)
    assert (s["mass"].mode, s["mass"].bound) == ("warn", 1e-3)
    isph = assemble(sphkit.load_config(examples / "dam_break_isph.toml",
                                       overrides={"scheme.ppe.tolerance": 1e-6}))
    si = resolve_settings(isph.scheme, None)
    assert si["density_error"].bound == 0.05 and si["ppe_residual"].bound == pytest.approx(1e-5)


@pytest.mark.parametrize("value, words", [
    ({"mode": "loud"}, ["run.health.density_error.mode", "'loud'", "'off', 'warn' or 'error'"]),
    ({"bound": -1.0}, ["run.health.density_error.bound", "-1.0", "greater than 0"]),
    ("maybe", ["run.health.density_error.mode", "'maybe'"]),
    ({"mode": "warn", "bund": 0.1}, ["'bund'", "Did you mean 'bound'?", "Valid keys: mode, bound"]),
])
def test_bad_health_config_is_a_clear_error(examples, value, words):
    with pytest.raises(ConfigError) as info:
        sphkit.load_config(examples / "dam_break.toml",
                           overrides={"run.health.density_error": value})
    for w in words:
        assert w in str(info.value), str(info.value)


def test_unknown_check_is_a_clear_error(examples):
    with pytest.raises(ConfigError) as info:
        sphkit.load_config(examples / "dam_break.toml",
                           overrides={"run.health.density_eror": "off"})
    msg = str(info.value)
    assert msg.startswith("run.health = ") and "unknown key 'density_eror'" in msg
    assert "Did you mean 'density_error'?" in msg


# -- the energy budget ------------------------------------------------------------------------
def test_energy_parts_match_their_formulas(examples, tmp_path):
    """Kinetic energy from the written velocities and masses, potential from the heights, to
    round-off; the Tait elastic energy against a quadrature of p / rho^2."""
    ds = run(examples, "dam_break", tmp_path / "e.nc",
             **{"scene.dx": L12, "run.end_time": 0.04, "run.output_interval": 0.02})
    fluid = ds.kind.values == "fluid"
    m = ds.mass.values[fluid]
    for k in range(ds.sizes["time"]):
        u, v = ds.u.values[k, fluid], ds.v.values[k, fluid]
        assert ds.energy_kinetic.values[k] == pytest.approx(0.5 * np.sum(m * (u * u + v * v)),
                                                            rel=1e-12, abs=1e-12)
        y = ds.y.values[k, fluid]
        pe = 9.81 * np.sum(m * (y - ds.y.values[0, fluid].min()))
        assert ds.energy_potential.values[k] == pytest.approx(pe, rel=1e-10)
    sim = assemble(sphkit.load_config(examples / "dam_break.toml",
                                      overrides={"scene.dx": L12}))
    sch = sim.scheme
    ps = sim.particles
    fluid = ps.indices(0)
    rng = np.random.default_rng(1)
    ps.rho[fluid] = 1000.0 * (1 + rng.uniform(-0.02, 0.05, len(fluid)))
    B, g = float(sch.B[0]), sch.options.gamma

    def e(rho):  # J/kg: int_rho0^rho p(s) / s^2 ds, Tait without background pressure
        return quad(lambda s: B * ((s / 1000.0) ** g - 1) / s**2, 1000.0, rho)[0]

    ref = sum(ps.m[i] * e(ps.rho[i]) for i in fluid[:200])
    keep = fluid[200:]
    ps.rho[keep] = 1000.0
    assert sch.elastic_energy() == pytest.approx(ref, rel=1e-9)


def test_poiseuille_driving_work_is_accounted(examples, tmp_path):
    """A body force along the periodic axis feeds the flow: the work W it does is counted,
    so E - E_0 - W (the dissipation, negative) passes; without W it would be flagged."""
    ds = run(examples, "poiseuille", tmp_path / "p.nc",
             **{"run.end_time": 2e-3, "run.output_interval": 5e-4})
    assert ds.attrs["status"] == "completed"
    work = ds.energy_work.values
    assert work[-1] > 0 and np.all(np.diff(work) > 0)
    ke = ds.energy_kinetic.values
    assert ke[-1] > 0  # the flow has gained energy
    assert np.all(ds.health_energy.values <= 1e-9)
    assert np.all(ke - ke[0] <= work + 1e-15)  # the budget: gained <= work done


def test_couette_moving_wall_skips_energy(examples, tmp_path):
    sim = assemble(sphkit.load_config(examples / "couette.toml"))
    sim.scheme.initialise()
    mon = HealthMonitor(sim, sim.config.run.health)
    assert not mon.energy_on and "moving walls" in " ".join(mon.notes)


def test_lid_driven_cavity_skips_energy(examples):
    """The lid's particles stay in place (vel = 0) but show the fluid U through
    wall_velocity: the lid does work the budget does not account, so energy is not checked
    (it flagged 'energy created' 5.9x its bound on the Re 1000 cavity before)."""
    sim = assemble(sphkit.load_config(examples / "lid_driven_cavity.toml",
                                      overrides={"scene.dx": 0.05}))
    sim.scheme.initialise()
    mon = HealthMonitor(sim, sim.config.run.health)
    assert not mon.energy_on and "wall_velocity" in " ".join(mon.notes)


@pytest.mark.slow
def test_isph_closed_domain_checks_free_surface(examples, tmp_path):
    """Taylor-Green with isph_three_step: no free surface at the start, so the free-surface
    share is checked, and in a sound run it stays 0. Slow: the periodic ISPH loops compile
    for this test alone (~2 min)."""
    ds = run(examples, "taylor_green", tmp_path / "tg.nc",
             **{"scheme": {"name": "isph_three_step"}, "scene.dx": 0.04, "run.end_time": 0.1,
                "run.output_interval": 0.05})
    assert "health_free_surface" in ds and np.all(ds.health_free_surface.values == 0.0)
    assert np.all(ds.health_ppe_residual.values[1:] < 1e-3)


def test_isph_output_has_the_ppe_residual_with_its_attributes(examples, tmp_path):
    ds = run(examples, "dam_break_isph", tmp_path / "r.nc",
             **{"scene.dx": L12, "run.end_time": 0.04, "run.output_interval": 0.02})
    res = ds.health_ppe_residual
    assert res.attrs["health_check"] == "ppe_residual" and res.attrs["units"] == "1"
    assert "residual" in res.attrs["long_name"]
    # the frame's largest residual is at most the solver's failure bound and at least 0
    assert np.all((res.values[1:] > 0) & (res.values[1:] <= 1e-2))
    np.testing.assert_array_equal(res.values[1:], ds.ppe_residual_max.values[1:])


def test_free_surface_share_is_checked_only_where_none_was_at_the_start(examples):
    """The free-surface check on an ISPH tank: with the tank's real surface it is skipped;
    with no particle flagged at the start it is on, and a void of k flagged particles reads
    k / n_fluid and is flagged above the bound."""
    sim = assemble(sphkit.load_config(examples / "dam_break_isph.toml",
                                      overrides={"scene.dx": L12}))
    sim.scheme.initialise()
    ps = sim.particles
    fluid = ps.indices(0)
    assert ps.free_surface[fluid].any()
    assert not HealthMonitor(sim, None).surface_on
    ps.free_surface[:] = False
    mon = HealthMonitor(sim, None)
    assert mon.surface_on
    ps.free_surface[fluid[:7]] = True
    values = mon.measure({})
    assert values["health_free_surface"] == pytest.approx(7 / len(fluid), rel=1e-12)
    mon.judge(values)
    assert ("health_free_surface" in mon.findings) == (7 / len(fluid) > 0.01)


# -- NaN blow-ups (issue 17 item 2) -----------------------------------------------------------
def test_nan_plugin_option_is_refused_before_the_run(examples):
    """A NaN background pressure, one of issue 17's NaN routes, no longer reaches the run:
    every plugin's Options refuse inf and NaN."""
    with pytest.raises(ConfigError, match="scheme.background_pressure = nan"):
        sphkit.load_config(examples / "dam_break.toml",
                           overrides={"scheme.background_pressure": float("nan")})


def test_nan_gravity_is_refused_before_the_run(examples):
    """NaN gravity, another of issue 17's NaN routes, is refused by the config: no number
    of the core tables may be inf or NaN."""
    with pytest.raises(ConfigError, match=r"gravity.0 = nan: Input should be a finite number"):
        sphkit.load_config(examples / "dam_break.toml",
                           overrides={"gravity": [float("nan"), -9.81]})


@pytest.mark.parametrize("over, quantity", [
    # inviscid: with water's mu, nu = mu / rho = 1e297 m^2/s is refused before the run
    # (tests/test_limits.py)
    ({"materials.water.density": 1e-300, "materials.water.rheology.mu": 0.0}, None),
])
def test_nan_routes_stop_with_step_particle_quantity(examples, tmp_path, over, quantity):
    cfg = sphkit.load_config(examples / "dam_break.toml", overrides={
        **QUIET, "scene.dx": 0.02, "run.end_time": 0.01, **over})
    out = tmp_path / "nan.nc"
    with pytest.raises(InstabilityError) as info:
        sphkit.run(cfg, output=out)
    err = info.value
    assert err.particle is not None and err.quantity in {"position", "velocity", "density",
                                                         "pressure"}
    msg = str(err)
    assert f"step {err.step}" in msg and f"particle {err.particle}" in msg
    assert "not finite" in msg
    ds = open_run(out)
    assert ds.attrs["status"].startswith("unstable")


def test_first_bad_survives_fastmath():
    """The compiled finiteness test itself: a NaN or inf in any checked field is found."""
    from sphkit.engine.runner import _bits, _first_bad

    n = 5
    for field in range(4):
        for bad in (np.nan, np.inf, -np.inf):
            arrs = [np.zeros((n, 2)), np.zeros((n, 2)), np.ones(n), np.zeros(n)]
            a = arrs[field]
            a.reshape(-1)[a.size - 1] = bad
            code, row = _first_bad(*arrs, *(_bits(x) for x in arrs), np.zeros(n, np.int8),
                                   1e6, -1.0, 1.0, -1.0, 1.0)
            assert (code, row) == (1, n - 1), (field, bad)
    arrs = [np.zeros((n, 2)), np.zeros((n, 2)), np.ones(n), np.zeros(n)]
    assert _first_bad(*arrs, *(_bits(x) for x in arrs), np.zeros(n, np.int8), 1e6, -1.0,
                      1.0, -1.0, 1.0) == (0, -1)


# -- particle disorder ------------------------------------------------------------------------
def test_paired_counts_fluid_pairs_closer_than_the_bound_periodic_images_too():
    """On a square lattice of spacing dx no fluid particle has a neighbour closer than
    dx / 2; one particle moved to 0.4 dx of its neighbour pairs both; a pair split by a
    periodic boundary counts through the shortest image; wall rows never count."""
    from sphkit.engine.health import _paired

    dx, n = 0.1, 6
    g = (np.arange(n) + 0.5) * dx
    pos = np.array([(x, y) for y in g for x in g], dtype=float)
    kind = np.zeros(len(pos), dtype=np.int8)

    def all_pairs(m):
        index = np.array([b for a in range(m) for b in range(m)], dtype=np.int64)
        return np.arange(0, m * m + 1, m, dtype=np.int64), index

    start, index = all_pairs(len(pos))
    r2 = (0.5 * dx) ** 2
    assert _paired(pos, kind, start, index, 0.0, 0.0, r2) == 0
    moved = pos.copy()
    moved[1, 0] = moved[0, 0] + 0.4 * dx  # row 0: particles 0 and 1 now 0.4 dx apart
    assert _paired(moved, kind, start, index, 0.0, 0.0, r2) == 2
    walls = kind.copy()
    walls[1] = 1
    assert _paired(moved, walls, start, index, 0.0, 0.0, r2) == 0
    seam = pos.copy()
    seam[0, 0], seam[n - 1, 0] = 0.01, n * dx - 0.02  # 0.3 dx apart through x = 0
    assert _paired(seam, kind, start, index, n * dx, 0.0, r2) == 2
    assert _paired(seam, kind, start, index, 0.0, 0.0, r2) == 0


def test_wcsph_taylor_green_without_shifting_is_flagged_by_disorder(examples, tmp_path):
    """Without particle shifting WCSPH Taylor-Green clumps along the stagnation lines and
    its energy decays several times too fast, while its density error stays about 5 %: only
    the disorder check flags it. Measured (dx = 0.04 m): 11.5 % of the fluid paired at
    t = 0.2 s against 0 % with the example's shifting (A = 10)."""
    over = {"scene.dx": 0.04, "run.end_time": 0.3, "run.output_interval": 0.1,
            # the example's setup before the gradient correction, viscous normalisation and
            # shifting velocity of docs/schemes/wcsph.md (measured so; with them on, a run
            # without shifting blows up at t = 0.23 s instead)
            "scheme.gradient_correction": False, "scheme.viscous_normalisation": False,
            "scheme.shifting_velocity": False}
    clean = run(examples, "taylor_green", tmp_path / "clean.nc", **over)
    assert not flagged(clean, "health_disorder")
    assert float(clean.health_disorder.max()) < 0.2 * bound_of(clean, "disorder")
    bad = run(examples, "taylor_green", tmp_path / "bad.nc", **over, **{"scheme.shifting": 0.0})
    assert flagged(bad, "health_disorder")
    assert float(bad.health_disorder.max()) > 1.5 * bound_of(bad, "disorder")


def test_disorder_is_off_for_isph_by_default(examples):
    sim = assemble(sphkit.load_config(examples / "dam_break_isph.toml"))
    assert resolve_settings(sim.scheme, None)["disorder"].mode == "off"
    wc = assemble(sphkit.load_config(examples / "dam_break.toml"))
    s = resolve_settings(wc.scheme, None)["disorder"]
    assert (s.mode, s.bound) == ("warn", 0.05)
