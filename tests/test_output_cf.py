"""The run file as a netCDF citizen: CF metadata with UDUNITS units on every numeric
variable (both schemes, with scene probes, config probes and a body), compression and the
float32 option of the particle fields."""

import re

import netCDF4
import numpy as np
import pytest
import xarray as xr

import sphkit
from sphkit.engine.output import CONVENTIONS, FEATURE_TYPE, particle_encoding

#: unit symbols the run files use, each with an optional integer power (UDUNITS product
#: syntax, e.g. "kg m-3", "m2 s-2"); "1" is a dimensionless quantity
SYMBOLS = {"m", "s", "kg", "Pa", "N", "J", "W", "rad"}
_TERM = re.compile(r"^([A-Za-z]+)(-?[1-9][0-9]*)?$")


def parses(units: str) -> bool:
    """Whether ``units`` is "1" or a product of :data:`SYMBOLS` with integer powers."""
    if units == "1":
        return True
    terms = units.split()
    return bool(terms) and all((m := _TERM.match(t)) and m.group(1) in SYMBOLS for t in terms)


def test_the_unit_parser_refuses_what_udunits_refuses():
    for good in ("m", "m s-1", "Pa", "kg m-3", "Pa s", "s-1", "J m-1", "m2 s-2", "1"):
        assert parses(good), good
    for bad in ("", "m/s ", "s since start of run", "meters", "kg/m3", "m^2", "-", "m s-0"):
        assert not parses(bad), bad


@pytest.fixture(scope="module")
def run_files(tmp_path_factory):
    """Two steps of a body scene with probes for each scheme (heinrich at dx 0.05 m: scene
    probes and the prism), and a tank with the config's [[probes]] tables."""
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples"
    tmp = tmp_path_factory.mktemp("cf")
    files = {}
    isph = {"scheme": {"name": "isph_three_step", "artificial_viscosity": 0.05}}
    for scheme, over in (("wcsph", {}), ("isph_three_step", isph)):
        out = tmp / f"heinrich_{scheme}.nc"
        sphkit.run(examples / "heinrich.toml", output=out, progress=False, overrides={
            "scene.dx": 0.05, "scene.length": 3.0, "run.max_steps": 2, "run.end_time": 1.0,
            "run.output_interval": 1e-4, **over})
        files[scheme] = out
    out = tmp / "tank.nc"
    sphkit.run(examples / "hydrostatic_tank.toml", output=out, progress=False, overrides={
        "scene.dx": 0.05, "run.max_steps": 2, "run.end_time": 1.0,
        "run.output_interval": 1e-4})
    files["probes"] = out
    return files


@pytest.mark.parametrize("which", ["wcsph", "isph_three_step", "probes"])
def test_every_numeric_variable_has_units_that_parse(run_files, which):
    with netCDF4.Dataset(run_files[which]) as nc:
        assert nc.Conventions == CONVENTIONS == "CF-1.11"
        assert nc.featureType == FEATURE_TYPE == "trajectory"
        assert nc["particle"].cf_role == "trajectory_id"
        names = list(nc.variables)
        assert {"time", "x", "u", "p", "rho", "probe_time"} <= set(names)
        if which != "probes":  # the body's series and the scene's gauges
            assert {"prism_force_x", "prism_velocity_y", "surface"} <= set(names)
        missing = []
        for name in names:
            var = nc[name]
            if var.dtype is str:  # kind, material: names, not quantities
                continue
            units = getattr(var, "units", None)
            if units is None or not parses(units):
                missing.append((name, units))
            assert getattr(var, "long_name", ""), f"{name} has no long_name"
        assert missing == []


def test_isph_files_carry_step_and_solver_diagnostics_with_units(run_files):
    with netCDF4.Dataset(run_files["isph_three_step"]) as nc:
        assert nc["dt"].units == "s" and nc["step_dt"].units == "s"
        assert nc["ppe_iterations"].units == "1" and nc["step_time"].units == "s"
    with netCDF4.Dataset(run_files["wcsph"]) as nc:
        assert nc["sound_speed"].units == "m s-1" and nc["density_error"].units == "1"


def test_time_opens_in_xarray_as_seconds_not_dates(run_files):
    """The time variables are plain seconds ("s", no standard_name "time"): xarray keeps
    them as float64, so ``sel(time=...)`` takes seconds."""
    with netCDF4.Dataset(run_files["wcsph"]) as nc:
        assert nc["time"].units == "s" and "standard_name" not in nc["time"].ncattrs()
        assert re.match(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$", nc.time_coverage_start)
    with xr.open_dataset(run_files["wcsph"]) as ds:
        assert ds.time.dtype == np.float64 and ds.probe_time.dtype == np.float64
        assert ds.time.values[0] == 0.0


def test_particle_fields_are_compressed_with_shuffle_by_default(run_files):
    with netCDF4.Dataset(run_files["wcsph"]) as nc:
        for name in ("x", "y", "u", "v", "p", "rho"):
            f = nc[name].filters()
            assert f["zlib"] and f["shuffle"] and f["complevel"] == 1, (name, f)
            assert nc[name].chunking() == [1, len(nc.dimensions["particle"])]
            assert nc[name].dtype == np.float64
        assert not nc["time"].filters()["zlib"]


def test_float32_fields_and_no_compression(examples, tmp_path):
    out = tmp_path / "f32.nc"
    ds = sphkit.run(examples / "hydrostatic_tank.toml", output=out, progress=False, overrides={
        "scene.dx": 0.05, "run.max_steps": 2, "run.end_time": 1.0,
        "run.output_interval": 1e-4, "run.output_precision": "float32",
        "run.output_compression": 0})
    with netCDF4.Dataset(out) as nc:
        for name in ("x", "y", "u", "v", "p", "rho"):
            assert nc[name].dtype == np.float32, name
            assert not nc[name].filters()["zlib"]
        for name in ("time", "probe_time", "mass", "kinetic_energy", "health_density_error"):
            assert nc[name].dtype == np.float64, name
    # the float32 frame holds the float64 state to float32's precision (2^-24 relative)
    ref = sphkit.run(examples / "hydrostatic_tank.toml", output=tmp_path / "f64.nc",
                     progress=False, overrides={"scene.dx": 0.05, "run.max_steps": 2,
                                                "run.end_time": 1.0,
                                                "run.output_interval": 1e-4})
    for name in ("x", "p", "rho"):
        np.testing.assert_allclose(ds[name].values, ref[name].values, rtol=2**-23, atol=1e-12)


@pytest.mark.parametrize(("field", "value", "allowed"), [
    ("output_precision", "float16", "'float64' or 'float32'"),
    ("output_compression", 10, "less than or equal to 9"),
])
def test_bad_encoding_options_are_config_errors(examples, field, value, allowed):
    with pytest.raises(sphkit.ConfigError) as info:
        sphkit.load_config(examples / "hydrostatic_tank.toml",
                           overrides={f"run.{field}": value})
    assert f"run.{field}" in str(info.value) and allowed in str(info.value)


def test_particle_encoding_arguments():
    assert particle_encoding("float64", 0) == {"datatype": "f8"}
    assert particle_encoding("float32", 4) == {"datatype": "f4", "compression": "zlib",
                                               "complevel": 4, "shuffle": True}
    with pytest.raises(ValueError):
        particle_encoding("float64", 11)
