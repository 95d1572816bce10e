"""Probes in the config ([[probes]]): the built-in probe plugins against exact solutions, the
post-run ``sphkit probe`` against the in-run samples, and the bad-input errors.

Cases (coarse): a 0.4 m x 0.3 m water tank at rest (wcsph, dx = 0.02 m, h = 1.5 dx, 0.3 s,
hydrostatic initial pressure) and a 1 mm Couette gap of 20 rows started from rest (wcsph,
as examples/couette.toml, to half a viscous time). Tolerances are stated per test.
"""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.api.probes import ProbeContext, Snapshot
from sphkit.cli import main
from sphkit.engine.assembly import assemble, build_scene, plan
from sphkit.engine.config import read_file, validate_config
from sphkit.engine.probe_replay import replay
from sphkit.reference import analytic

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RHO, G = 1000.0, 9.81
W, H, DX = 0.4, 0.3, 0.02
HS = 1.5 * DX  # smoothing length of the tank, m
DEPTH_POINTS = [[0.2, 0.2], [0.2, 0.15], [0.2, 0.1], [0.2, 0.05]]  # m, >= 2h from surface
TANK_PROBES = [
    {"name": "p_depth", "type": "point", "points": DEPTH_POINTS},
    {"name": "f_right", "type": "wall_force", "start": [W, 0.0], "end": [W, 1.2 * H]},
    {"name": "f_left", "type": "wall_force", "start": [0.0, 1.2 * H], "end": [0.0, 0.0]},
    {"name": "fx_left", "type": "wall_force", "start": [0.0, 1.2 * H], "end": [0.0, 0.0],
     "component": "x"},
    {"name": "eta", "type": "elevation", "gauges": [0.05, 0.2, 0.35]},
    {"name": "v_line", "type": "line", "field": "v", "start": [0.2, 0.05], "end": [0.2, 0.25],
     "n": 5},
    # on the right wall's surface and 3.5 dx behind it (beyond the fluid's reach, 2h = 3 dx)
    {"name": "p_wall", "type": "point", "points": [[W, 0.1], [W + 3.5 * DX, 0.1]],
     "include_walls": True},
    {"name": "p_wall_fluid", "type": "point", "points": [[W, 0.1], [W + 3.5 * DX, 0.1]]},
]


def tank_raw(examples, probes=TANK_PROBES, dx=DX):
    raw = read_file(examples / "hydrostatic_tank.toml")
    raw["run"].update(end_time=0.3, output_interval=0.05, probe_interval=0.01, progress=False)
    raw["scene"].update(width=W, depth=H, dx=dx)
    # the tolerances below were measured on the cubic-spline tank (h = 1.5 dx); to 0.3 s it
    # ends before that kernel starts pairing particles (t = 0.4 s, examples/hydrostatic_tank)
    raw["kernel"].update(name="cubic_spline", h_over_dx=1.5)
    raw["probes"] = [dict(p) for p in probes]
    return raw


@pytest.fixture(scope="module")
def tank(tmp_path_factory):
    path = tmp_path_factory.mktemp("probes") / "tank.nc"
    ds = sphkit.run(validate_config(tank_raw(EXAMPLES), source="tank.toml"), output=path)
    return path, ds


def test_point_pressure_at_depth_is_rho_g_d(tank):
    """At t = 0 the particles carry exactly p = rho g (H - y): the Shepard average of a
    linear field over a full, symmetric support (the points are >= 2h from the surface and
    the walls) is that field at the point, up to the spread of V = m / rho (rho from the EOS,
    a relative 1e-4 across the support): bound 1e-3 rho g d. During the run WCSPH's pressure
    oscillates by a few % of rho g H (acoustic waves, c0 = 10 sqrt(2 g H)); their time mean
    over 0.3 s is the hydrostatic value within 0.3 % (measured), bound 1 %."""
    _, ds = tank
    y = ds["p_depth_y"].values
    exact = analytic.hydrostatic_pressure(y, RHO, G, H)
    p = ds["p_depth"].values
    assert ds["p_depth"].attrs["units"] == "Pa"
    np.testing.assert_allclose(p[0], exact, rtol=1e-3)
    np.testing.assert_allclose(p.mean(axis=0), exact, rtol=1e-2)
    assert np.all(np.abs(p - exact) < 0.1 * RHO * G * H)  # no sample is garbage


def test_wall_force_on_a_side_wall_is_rho_g_h2_over_2(tank):
    """F = rho g H^2 / 2 per unit width. The Shepard average truncated at the free surface
    over-estimates p within ~2h of it (the support sees only deeper fluid), an excess of order
    rho g h^2 (2 % of F here, 1.2 % measured at t = 0). The run's mean adds WCSPH's
    oscillation (the point test's 0.3 %), bound 1.5 rho g h^2. The left wall's segment runs
    downwards (fluid on its left) so its normal force is the same positive push, and its x
    component is negative."""
    _, ds = tank
    exact = 0.5 * RHO * G * H**2
    tol = RHO * G * HS**2
    f = ds["f_right"].values
    assert ds["f_right"].attrs["units"] == "N m-1"
    assert abs(f[0] - exact) < tol
    assert abs(f.mean() - exact) < 1.5 * tol
    np.testing.assert_allclose(ds["f_left"].values, f, rtol=1e-9)
    np.testing.assert_allclose(ds["fx_left"].values, -ds["f_left"].values, rtol=1e-12)


def test_wall_force_error_falls_with_h_squared(examples):
    """On the exact hydrostatic field (the assembled initial state, nothing stepped) the
    error of wall_force is the free-surface truncation alone: halving dx divides it by about
    4 (h^2); measured here, not assumed."""
    errors = []
    for dx in (0.02, 0.01):
        raw = tank_raw(examples, [TANK_PROBES[1]], dx=dx)
        sim = assemble(validate_config(raw))
        probe = sim.setup.probes[-1]
        errors.append(abs(probe(sim) - 0.5 * RHO * G * H**2))
    ratio = errors[0] / errors[1]
    print(f"wall_force error: {errors[0]:.4g} N/m (dx 0.02), {errors[1]:.4g} N/m (dx 0.01), "
          f"ratio {ratio:.3g}")
    assert 3.0 < ratio < 5.5


def test_elevation_at_rest_is_the_fill_height_within_dx(tank):
    _, ds = tank
    eta = ds["eta"].values
    assert np.all(np.isfinite(eta))
    assert np.all(np.abs(eta - H) < DX)
    assert np.abs(eta[0] - H).max() < 0.01 * DX  # kernel sum 1/2 at a flat surface


def test_line_probe_is_still_water_and_on_its_points(tank):
    _, ds = tank
    np.testing.assert_allclose(ds["v_line_y"].values, np.linspace(0.05, 0.25, 5))
    assert ds["v_line"].attrs["units"] == "m s-1"
    assert np.abs(ds["v_line"].values).max() < 0.05 * math.sqrt(2 * G * H)


def test_include_walls_averages_the_wall_particles_too(tank):
    """On the wall surface both averages give rho g (H - y) at t = 0 (a vertical wall only
    shifts the fluid-only centroid sideways; the walls carry dummy_particles' extrapolated
    pressure): within 1 %. Behind the wall, out of the fluid's reach, only the average with
    walls has particles to average (the fluid-only one is NaN); its value is whatever the
    boundary leaves on the outer wall layers (203 Pa measured, against 1962 Pa at the
    surface: dummy_particles sets wall pressure from the fluid within a support), so only
    that it exists is asserted."""
    _, ds = tank
    exact = RHO * G * (H - 0.1)
    with_walls = ds["p_wall"].values[0]
    fluid_only = ds["p_wall_fluid"].values[0]
    assert abs(with_walls[0] - exact) < 0.01 * exact
    assert abs(fluid_only[0] - exact) < 0.01 * exact
    assert np.isnan(fluid_only[1])
    assert np.isfinite(with_walls[1])


@pytest.fixture(scope="module")
def couette(tmp_path_factory):
    raw = read_file(EXAMPLES / "couette.toml")
    raw["run"].update(end_time=5e-4, output_interval=1e-4, probe_interval=1e-4,
                      progress=False)
    L = 1e-3
    setup = build_scene(validate_config(raw))
    x0, x1 = setup.periodic[0]
    raw["probes"] = [
        {"name": "u_mid", "type": "line", "start": [0.5 * (x0 + x1), 0.1 * L],
         "end": [0.5 * (x0 + x1), 0.9 * L], "n": 9},
        {"name": "u_seam", "type": "line", "start": [x0, 0.1 * L], "end": [x0, 0.9 * L],
         "n": 9},
    ]
    path = tmp_path_factory.mktemp("couette") / "couette.nc"
    return sphkit.run(validate_config(raw), output=path)


def test_line_velocity_follows_the_couette_start_up(couette):
    """20 rows, t nu / L^2 = 0.1 ... 0.5, points 0.1 L ... 0.9 L: the line's u against the
    Couette series within 0.5 % of u0 (0.07 % measured; the scene's own binned profile is
    validated to 0.65 % L2 at these times in docs/validation/channel_flows.md)."""
    ds = couette
    u0, nu, L = 1e-3, 1e-3, 1e-3
    y = ds["u_mid_y"].values
    for k, t in enumerate(ds["probe_time"].values):
        if t <= 0:
            continue
        exact = analytic.couette_newtonian_transient(y, float(t), u0, nu, L)
        assert np.abs(ds["u_mid"].values[k] - exact).max() < 5e-3 * u0, t


def test_line_on_a_periodic_seam_sees_the_images(couette):
    """A line on the periodic seam x = 0 averages over the particles' images: the flow is
    uniform in x, so it equals the mid-channel line (to round-off of the lattice, 1e-6 u0)."""
    np.testing.assert_allclose(couette["u_seam"].values, couette["u_mid"].values,
                               atol=1e-5 * 1e-3)


def test_kernel_sums_equal_a_naive_all_pairs_sum():
    """The k-d tree + jitted weights of plugins/probes/_sums.py against a plain NumPy sum
    over every particle (and its periodic images along x)."""
    from sphkit.engine.registry import get_registry
    from sphkit.sph.kernel_ops import kernel_ops
    from sphkit_plugins.probes._sums import kernel_sums

    kernel = get_registry().get("kernel", "wendland_c2")
    rng = np.random.default_rng(3)
    n, h, period = 400, 0.07, (0.0, 1.0)
    pos = rng.uniform(0.0, 1.0, (n, 2))
    snap = Snapshot(t=0.0, pos=pos, kind=np.zeros(n, np.int8), mass=rng.uniform(1, 2, n) * 1e-3,
                    rho=rng.uniform(0.9, 1.1, n), fields={"p": rng.normal(size=n)})
    ctx = ProbeContext(((0.0, 1.0), (0.0, 1.0)), (period, None), 0.05, h, kernel, ("p",))
    pts = np.array([[0.01, 0.5], [0.5, 0.5], [0.99, 0.2], [0.5, -0.5]])
    total, avg = kernel_sums(ctx, snap, pts, np.arange(n), snap.fields["p"])
    w = kernel_ops(kernel).w
    vol = snap.mass / snap.rho
    for k, pt in enumerate(pts):
        s = num = 0.0
        for shift in (-1.0, 0.0, 1.0):
            r = np.hypot(pos[:, 0] + shift - pt[0], pos[:, 1] - pt[1])
            wk = np.array([w(float(ri), h) if ri < kernel.support * h else 0.0 for ri in r])
            s += np.sum(vol * wk)
            num += np.sum(vol * wk * snap.fields["p"])
        assert total[k] == pytest.approx(s, rel=1e-12, abs=1e-300)
        if s > 0:
            assert avg[k] == pytest.approx(num / s, rel=1e-10)
        else:
            assert np.isnan(avg[k])


# -- after the run -------------------------------------------------------------------------
def test_replay_equals_the_in_run_samples_at_frame_times(tank):
    """The same probes evaluated on the saved frames equal the in-run samples at the frame
    times exactly (same snapshot in id order, same code; a frame time is a sample time, so
    no interpolation); the run also has the samples between frames."""
    path, ds = tank
    tables = [dict(p) for p in TANK_PROBES]
    out = replay(path, tables)
    frames = ds["time"].values
    np.testing.assert_array_equal(out["probe_time"].values, frames)
    rows = [int(np.argmin(np.abs(ds["probe_time"].values - t))) for t in frames]
    np.testing.assert_allclose(ds["probe_time"].values[rows], frames, rtol=0, atol=1e-12)
    for p in TANK_PROBES:
        np.testing.assert_array_equal(out[p["name"]].values, ds[p["name"]].values[rows])
        assert out[p["name"]].attrs["units"] == ds[p["name"]].attrs["units"]
    assert ds.sizes["probe_time"] == 31 and out.sizes["probe_time"] == 7
    np.testing.assert_array_equal(out["p_depth_y"].values, ds["p_depth_y"].values)


def test_sphkit_probe_prints_csv_and_writes_netcdf(tank, tmp_path):
    path, ds = tank
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["probe", str(path), "--probe", "point", "--name", "p10",
                   "--set", "points=[0.2, 0.1]"])
    assert rc == 0
    lines = buf.getvalue().splitlines()
    assert lines[0] == "time,p10[0]"
    table = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_allclose(table[:, 0], ds["time"].values)
    rows = [int(np.argmin(np.abs(ds["probe_time"].values - t))) for t in ds["time"].values]
    np.testing.assert_allclose(table[:, 1], ds["p_depth"].values[rows, 2], rtol=1e-9)
    probes_file = tmp_path / "probes.toml"
    probes_file.write_text('[[probes]]\nname = "wall"\ntype = "wall_force"\n'
                           f'start = [{W}, 0.0]\nend = [{W}, {1.2 * H}]\n')
    out = tmp_path / "wall.nc"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["probe", str(path), "--probes", str(probes_file), "-o", str(out)]) == 0
    with xr.open_dataset(out) as got:
        np.testing.assert_array_equal(got["wall"].values, ds["f_right"].values[rows])
        assert got["wall"].attrs["units"] == "N m-1"


def test_sphkit_probe_refuses_a_file_without_the_field_or_not_a_run(tank, tmp_path, capsys):
    path, _ = tank
    with xr.open_dataset(path) as ds:
        ds.drop_vars(["p"]).to_netcdf(tmp_path / "no_p.nc")
        xr.Dataset({"p_depth": ds["p_depth"].load()},
                   attrs={"config": ds.attrs["config"]}).to_netcdf(tmp_path / "probes_only.nc")
    args = ["--probe", "point", "--set", "points=[0.2, 0.1]"]
    assert main(["probe", str(tmp_path / "no_p.nc"), *args]) == 2
    err = capsys.readouterr().err
    assert "sphkit: error: probes.point.field = 'p': not a particle field of the frames " \
           "saved in" in err and "valid: rho, u, v, mu" in err
    assert main(["probe", str(tmp_path / "probes_only.nc"), *args]) == 2
    assert "is not an sphkit run file" in capsys.readouterr().err


# -- bad input -----------------------------------------------------------------------------
def _refused(examples, probes, *where):
    """The ConfigError of a tank config with these probes, raised by load or by plan (the
    scene geometry only, nothing allocated or stepped)."""
    with pytest.raises(ConfigError) as info:
        plan(validate_config(tank_raw(examples, probes)))
    msg = str(info.value)
    for part in where:
        assert part in msg, msg
    return msg


def test_a_point_outside_the_domain_is_refused_before_anything_runs(examples):
    _refused(examples, [{"name": "far", "type": "point", "points": [[0.2, 0.1], [3.0, 0.1]]}],
             "probes.far.points[1] = [3.0, 0.1]: outside the scene's domain [-0.08, 0.48]")
    _refused(examples, [{"name": "g", "type": "elevation", "gauges": [-1.0]}],
             "probes.g.gauges[0]", "outside")
    _refused(examples, [{"name": "w", "type": "wall_force", "start": [0.4, 0.0],
                         "end": [0.4, 9.0]}], "probes.w.end = [0.4, 9.0]: outside")


def test_an_unknown_field_lists_the_valid_ones(examples):
    _refused(examples, [{"name": "q", "type": "point", "field": "pressure",
                         "points": [0.2, 0.1]}],
             "probes.q.field = 'pressure': unknown particle field; valid: p (Pa, pressure)",
             "shear_rate", "probe plugin 'point'")
    # shear_rate is a field only of runs whose rheology needs it (the tank is Newtonian)
    _refused(examples, [{"name": "q", "type": "point", "field": "shear_rate",
                         "points": [0.2, 0.1]}],
             "probes.q.field = 'shear_rate': not a particle field of this run; valid: p, rho, "
             "u, v, mu")


def test_a_line_needs_two_points(examples):
    _refused(examples, [{"name": "l", "type": "line", "start": [0.1, 0.1], "end": [0.3, 0.1],
                         "n": 1}], "probes.l.n = 1", "greater than or equal to 2")


def test_probe_names_are_unique_and_do_not_clash(examples):
    pt = {"type": "point", "points": [0.2, 0.1]}
    _refused(examples, [{"name": "a", **pt}, {"name": "a", **pt}],
             "probes.a.name = 'a': repeated (probes 0 and 1)")
    _refused(examples, [{"name": "pressure", **pt}],
             "probes.pressure.name = 'pressure': the scene already records a probe of that "
             "name (scene probes: kinetic_energy, max_speed, pressure)")
    _refused(examples, [{"name": "p", **pt}], "probes.p.name = 'p': taken by a variable")
    _refused(examples, [{"name": "2x", **pt}], "probes.2x.name = '2x'")


def test_unknown_probe_type_or_option(examples):
    _refused(examples, [{"name": "a", "type": "pointt", "points": [0.2, 0.1]}],
             "probes.a.type = 'pointt': unknown probe plugin 'pointt'. Did you mean 'point'?",
             "elevation, line, point, wall_force")
    _refused(examples, [{"name": "a", "points": [0.2, 0.1]}],
             "probes.a needs type = <probe plugin>")
    _refused(examples, [{"name": "a", "type": "point", "point": [0.2, 0.1]}],
             "unknown key 'probes.a.point' (probe plugin 'point'). Did you mean 'points'?")


def test_the_cli_refuses_bad_probes_with_exit_2(examples, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    text = (examples / "hydrostatic_tank.toml").read_text()
    cfg.write_text(text + '\n[[probes]]\nname = "far"\ntype = "point"\npoints = [[9.0, 0.1]]\n')
    assert main(["run", str(cfg), "-o", str(tmp_path / "bad.nc"), "--no-progress"]) == 2
    assert "sphkit: error: probes.far.points[0] = [9.0, 0.1]: outside" in capsys.readouterr().err
    assert not (tmp_path / "bad.nc").exists()


# -- config and studies --------------------------------------------------------------------
def test_probes_round_trip_through_the_resolved_config_and_overrides(examples):
    cfg = validate_config(tank_raw(examples))
    again = validate_config(cfg.to_dict())
    assert again.to_dict() == cfg.to_dict()
    assert [p.variable for p in again.probes] == [p["name"] for p in TANK_PROBES]
    moved = cfg.with_overrides({"probes.eta.gauges": [0.1]})
    assert moved.probes[4].options.gauges == [0.1]
    plain = validate_config(read_file(examples / "dam_break.toml"))
    assert "probes" not in plain.to_dict()  # configs without probes keep their old form


def test_a_config_probe_is_a_study_probe_and_reference(examples, tmp_path):
    """load_study resolves each case's probes from its scene and its [[probes]]: a config
    probe can be the probe of an exact reference (hydrostatic_pressure, a vector over (x, y)
    points) and of a case reference, and a typo in its name is refused with the list."""
    from sphkit.study.spec import load_study

    base = tmp_path / "tank.toml"
    base.write_text((examples / "hydrostatic_tank.toml").read_text()
                    + '\n[[probes]]\nname = "p_wall"\ntype = "point"\n'
                      'points = [[0.99, 0.1], [0.99, 0.3]]\n'
                      '\n[[probes]]\nname = "f_wall"\ntype = "wall_force"\n'
                      'start = [1.0, 0.0]\nend = [1.0, 0.6]\n')
    study = tmp_path / "study.toml"
    study.write_text(f'base = "{base.name}"\nnames = ["a", "b"]\n[vary]\n'
                     '"scheme.artificial_viscosity" = [0.02, 0.05]\n'
                     '[[reference]]\nexact = "hydrostatic_pressure"\nprobe = "p_wall"\n'
                     '[[reference]]\ncase = "b"\nprobe = "f_wall"\n')
    spec = load_study(study)
    assert {"p_wall", "f_wall", "pressure"} <= set(spec.cases[0].probes)
    assert spec.cases[0].probes["p_wall"].point_ndim == 2
    assert {r.probe for r in spec.references} == {"p_wall", "f_wall"}
    study.write_text(study.read_text().replace('probe = "f_wall"', 'probe = "f_wal"'))
    with pytest.raises(ConfigError, match="f_wal.*Did you mean 'f_wall'"):
        load_study(study)


def test_a_probe_plugin_without_sample_is_refused_at_registration():
    from sphkit.api.errors import PluginError
    from sphkit.api.probes import ProbePlugin
    from sphkit.engine.registry import Registry

    class Silent(ProbePlugin):
        name = "silent"

    with pytest.raises(PluginError, match="probe plugin 'silent': sample"):
        Registry().add(Silent)


def test_a_config_probe_is_scored_against_an_exact_solution_and_a_case(examples, tmp_path):
    """sphkit compare scores config probes as it scores scene probes: the example tank's
    wall_pressure (a point probe on the wall surface, walls included) against rho g (H - y),
    and its right_wall_force against case b. Coarse (dx 0.05 m, 0.05 s): eL2 0.013 measured
    for the pressure (the wall particles' extrapolated pressure at h = 0.075 m), bound 0.03;
    case b against itself is exactly 0."""
    from sphkit.study.merge import open_metrics

    base = tmp_path / "tank.toml"
    base.write_text((examples / "hydrostatic_tank.toml").read_text())
    study = tmp_path / "study.toml"
    study.write_text('base = "tank.toml"\nnames = ["a", "b"]\n[overrides]\n'
                     '"run.end_time" = 0.05\n"run.output_interval" = 0.025\n'
                     '"scene.dx" = 0.05\n[vary]\n"scheme.artificial_viscosity" = [0.02, 0.05]\n'
                     '[[reference]]\nexact = "hydrostatic_pressure"\nprobe = "wall_pressure"\n'
                     'label = "p"\n[[reference]]\ncase = "b"\nprobe = "right_wall_force"\n'
                     'label = "F"\n')
    sphkit.compare(study, output=tmp_path / "study.nc", processes=0, progress=False,
                   plots=False)
    m = open_metrics(tmp_path / "study.nc")
    el2 = m["eL2"].sel(reference="p").values
    assert np.all(el2 < 0.03), el2
    assert m["eL2"].sel(reference="F", case="b").item() == 0.0
    assert 0.0 < m["eL2"].sel(reference="F", case="a").item() < 0.05


def _builtin_probe_checks():
    from sphkit.engine.registry import distribution_registry
    from sphkit.testing import probe_checks

    reg = distribution_registry("sphkit")
    return [c for name in reg.names("probe") for c in probe_checks(reg.get("probe", name))]


@pytest.mark.parametrize("check", _builtin_probe_checks())
def test_every_builtin_probe_passes_the_probe_kit(check):
    check()


def test_the_probe_kit_catches_an_undeclared_read_and_a_write():
    from sphkit.testing import probe_checks
    from sphkit_plugins.probes.point import PointProbe

    class Sneaky(PointProbe):
        def sample(self, snap):
            return np.full(len(self.points), float(snap.fields["u"][0]))  # reads only p

    class Scribbler(PointProbe):
        def sample(self, snap):
            snap.rho[:] = 1000.0
            return super().sample(snap)

    checks = {c.id: c.values[0] for c in probe_checks(Sneaky) + probe_checks(Scribbler,
                                                                            label="scribbler")}
    with pytest.raises(AssertionError, match="does not declare"):
        checks["point-reads_declared"]()
    with pytest.raises(AssertionError, match="writes to the snapshot"):
        checks["scribbler-snapshot_untouched"]()


def test_a_name_clashing_with_a_body_probe_is_refused_at_assembly(examples):
    """The body stage adds probes (``<body>_displacement_x`` ...) when it is assembled, after
    the scene's: a [[probes]] name among them is refused before the output is created."""
    raw = read_file(examples / "heinrich.toml")
    raw["scene"]["dx"] = 0.04
    raw["probes"] = [{"name": "prism_force_x", "type": "point", "points": [1.0, 0.5]}]
    with pytest.raises(ConfigError, match="probes.prism_force_x.name = 'prism_force_x': the "
                       "run already records a probe of that name"):
        assemble(validate_config(raw))
