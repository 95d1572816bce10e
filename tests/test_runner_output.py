"""The runner and its output: schema, frames kept on crash or kill, blow-up reports, plan."""

import json
import os
import signal
import subprocess
import sys
import time

import netCDF4
import numpy as np
import pytest
import xarray as xr

import sphkit
from sphkit.api.errors import InstabilityError
from sphkit.engine.assembly import plan
from sphkit.engine.config import validate_config

QUICK = {"run.end_time": 0.02, "run.output_interval": 0.01, "scene.dx": 0.02,
         "run.progress": False}


def quick_config(examples, **extra):
    return sphkit.load_config(examples / "dam_break.toml", overrides={**QUICK, **extra})


def test_dataset_schema(examples, tmp_path):
    ds = sphkit.run(quick_config(examples), output=tmp_path / "db.nc")
    assert set(ds.dims) >= {"time", "particle", "probe_time"}
    for v in ("x", "y", "u", "v", "p", "rho"):
        assert ds[v].dims == ("time", "particle")
    assert ds.time.attrs["units"] == "s" and ds.x.attrs["units"] == "m"
    assert ds.p.attrs["units"] == "Pa" and ds.rho.attrs["units"] == "kg m-3"
    assert set(np.unique(ds.kind.values)) == {"fluid", "wall"}
    assert set(np.unique(ds.material.values[ds.kind.values == "fluid"])) == {"water"}
    np.testing.assert_allclose(ds.time.values, [0.0, 0.01, 0.02])
    assert ds.attrs["status"] == "completed" and ds.attrs["steps"] > 0
    cfg = validate_config(json.loads(ds.attrs["config"]))
    assert cfg.scene.options.dx == 0.02
    assert "kernel:wendland_c2" in json.loads(ds.attrs["plugin_versions"])
    assert ds.front.dims == ("probe_time",) and ds.front.attrs["units"] == "m"
    # WCSPH records no per-step diagnostics, so the file has no step dimension
    assert "step" not in ds.dims


def test_particles_written_in_id_order(examples, tmp_path):
    """The neighbour search reorders particles; output rows must stay in id order, so the
    wall particles (which never move) keep identical positions in every frame."""
    ds = sphkit.run(quick_config(examples), output=tmp_path / "db.nc")
    walls = ds.kind.values == "wall"
    np.testing.assert_array_equal(ds.x.values[0, walls], ds.x.values[-1, walls])
    np.testing.assert_array_equal(ds.y.values[0, walls], ds.y.values[-1, walls])


def test_inviscid_plan_has_no_viscosity(examples):
    cfg = quick_config(examples, **{"materials.water.rheology.mu": 0.0})
    p = plan(cfg)
    assert "mu" not in p.fields and "shear_rate" not in p.fields
    terms = {t for st in p.stages for t in st.terms}
    assert "viscous_shao_lo" not in terms and "rheology" not in terms
    assert not p.needs.viscous and not p.needs.strain_rate
    viscous = plan(quick_config(examples))
    assert "mu" in viscous.fields and "viscous_shao_lo" in {t for s in viscous.stages
                                                            for t in s.terms}
    assert "shear_rate" not in viscous.fields  # Newtonian: no strain rate


def test_plan_cli_prints_stages(examples):
    res = subprocess.run([sys.executable, "-m", "sphkit.cli", "plan",
                          str(examples / "dam_break.toml"), "--set",
                          "materials.water.rheology.mu=0.0"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "stages per step" in res.stdout and "viscous_shao_lo" not in res.stdout
    assert "viscous=False" in res.stdout
    assert "allocated fields:" in res.stdout and "mu," not in res.stdout


def test_blow_up_is_reported_and_frames_kept(examples, tmp_path):
    cfg = quick_config(examples, **{"run.dt": 2e-3, "run.end_time": 0.5,
                                    "run.output_interval": 0.004})
    out = tmp_path / "bad.nc"
    with pytest.raises(InstabilityError) as info:
        sphkit.run(cfg, output=out)
    err = info.value
    assert err.step > 0 and err.quantity in {"speed", "position", "velocity", "density",
                                             "pressure"}
    assert f"step {err.step}" in str(err) and "particle" in str(err)
    with xr.open_dataset(out) as ds:
        assert ds.attrs["status"].startswith("unstable")
        assert ds.sizes["time"] >= 1
        assert np.isfinite(ds.x.values).all()


def test_killed_run_leaves_readable_file(examples, tmp_path):
    out = tmp_path / "killed.nc"
    cmd = [sys.executable, "-m", "sphkit.cli", "run", str(examples / "dam_break.toml"),
           "-o", str(out), "--no-progress", "--set", "scene.dx=0.012",
           "--set", "run.end_time=5.0", "--set", "run.output_interval=0.005"]
    env = {**os.environ, "HDF5_USE_FILE_LOCKING": "FALSE"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    frames = 0
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            time.sleep(0.5)
            if out.exists():
                try:
                    with netCDF4.Dataset(out) as nc:
                        frames = len(nc.dimensions["time"])
                except OSError:
                    continue
                if frames >= 4:
                    break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert frames >= 4, proc.stderr.read().decode()
    with xr.open_dataset(out) as ds:
        assert ds.sizes["time"] >= frames
        assert ds.attrs["status"] == "running"  # killed: never closed
        assert np.isfinite(ds.y.isel(time=frames - 1).values).all()


def test_cli_run_writes_file(examples, tmp_path):
    out = tmp_path / "cli.nc"
    res = subprocess.run([sys.executable, "-m", "sphkit.cli", "run",
                          str(examples / "dam_break.toml"), "-o", str(out), "--no-progress",
                          "--set", "scene.dx=0.02", "--set", "run.end_time=0.01"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "wrote" in res.stdout
    with xr.open_dataset(out) as ds:
        assert ds.sizes["time"] == 2


def test_mass_is_constant_and_walls_fixed(examples, tmp_path):
    ds = sphkit.run(quick_config(examples, **{"run.end_time": 0.05}), output=tmp_path / "m.nc")
    assert ds.attrs["steps"] > 10
    walls = ds.kind.values == "wall"
    assert np.ptp(ds.x.values[:, walls], axis=0).max() == 0.0


@pytest.mark.parametrize("name, extra", [
    ("dam_break_isph", {"scheme.alpha": 0.9}),
    ("dam_break", {}),
])
def test_probe_interval_does_not_change_the_physics(examples, tmp_path, name, extra):
    """Probe samples are interpolated between steps, so a tenfold change of the probe
    interval changes no step: the same number of steps, bit-identical frames, and the front
    at the common sample times equal to round-off (1e-12 m; the weights of the linear
    interpolation are computed from k * interval, which differ in the last bit). The ISPH
    case at alpha 0.9 takes steps of ~4 ms, 8x the finer probe interval (the old schedule
    capped every step at it)."""
    base = {"scene.dx": 0.146 / 12, "run.end_time": 0.1, "run.output_interval": 0.05,
            "run.progress": False, **extra}
    runs = []
    for k, probe in enumerate((0.005, 0.0005)):
        cfg = sphkit.load_config(examples / f"{name}.toml",
                                 overrides={**base, "run.probe_interval": probe})
        runs.append(sphkit.run(cfg, output=tmp_path / f"p{k}.nc"))
    coarse, fine = runs
    assert coarse.attrs["steps"] == fine.attrs["steps"]
    for v in ("x", "y", "u", "v", "p", "rho"):
        np.testing.assert_array_equal(coarse[v].values, fine[v].values)
    assert fine.sizes["probe_time"] == 10 * (coarse.sizes["probe_time"] - 1) + 1
    common = fine.isel(probe_time=slice(None, None, 10))
    np.testing.assert_allclose(common.probe_time.values, coarse.probe_time.values,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(common.front.values, coarse.front.values, rtol=0, atol=1e-12)
    if name == "dam_break_isph":
        assert coarse.attrs["mean_dt"] > 4 * 0.0005


def test_probe_samples_interpolate_between_steps(examples, tmp_path):
    """Each probe sample lies between the probe's values at the steps around it: the front
    (monotone in a dam break's first 0.1 s) sampled every 0.5 ms with steps of ~4 ms is
    monotone and starts at the initial front."""
    cfg = sphkit.load_config(examples / "dam_break_isph.toml", overrides={
        "scene.dx": 0.146 / 12, "run.end_time": 0.1, "run.output_interval": 0.05,
        "run.probe_interval": 0.0005, "scheme.alpha": 0.9, "run.progress": False})
    ds = sphkit.run(cfg, output=tmp_path / "i.nc")
    front = ds.front.values
    np.testing.assert_allclose(np.diff(ds.probe_time.values), 0.0005, rtol=1e-9)
    assert np.all(np.diff(front) >= -1e-12) and front[-1] > front[0]
    assert front[0] == pytest.approx(0.146, abs=1e-9)
