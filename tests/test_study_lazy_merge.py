"""The lazy study merge: the per-particle fields are read from the case files where they are
used, and the study file written from them is the file the eager merge (every case's fields
stacked in memory, as sphkit did before) writes, variable for variable. Hand-made case files
in the run files' layout, no simulation."""

import tracemalloc

import netCDF4
import numpy as np
import pytest
import xarray as xr

from sphkit.study import lazy_fields
from sphkit.study.merge import merge_cases, open_study, write_study
from sphkit.study.result import CaseResult
from sphkit.study.spec import study_from_dict

BASE = """
[run]
end_time = 1.0
output_interval = 0.5
[scene]
name = "dam_break"
dx = 0.02
[scheme]
name = "wcsph"
[[materials]]
name = "water"
density = 1000.0
"""
FIELDS = {"x": ("m", "x position"), "y": ("m", "y position"), "p": ("Pa", "pressure")}


def _case_file(path, seed, *, n_particles=7, n_frames=3, written=None, probe_dt=0.1):
    """A run file in the layout sphkit.engine.output writes (what merging reads): ``written``
    frames on disk of which ``n_frames`` are counted complete; probe samples every
    ``probe_dt`` s; values from ``seed``."""
    rng = np.random.default_rng(seed)
    written = written or n_frames
    frames = 0.5 * np.arange(written)
    pt = np.arange(0.0, 1.0 + 1e-9, probe_dt)
    data = {name: (("time", "particle"), rng.normal(size=(written, n_particles)),
                   {"units": u, "long_name": ln}) for name, (u, ln) in FIELDS.items()}
    data["front"] = ("probe_time", 1.0 + pt * (seed + 1), {"units": "m"})
    data["surface"] = (("probe_time", "surface_point"), rng.normal(size=(pt.size, 2)),
                       {"units": "m"})
    data["surface_x"] = ("surface_point", np.array([0.2, 0.4]), {"units": "m"})
    data["density_error"] = ("time", rng.uniform(size=written), {"units": "1"})
    ds = xr.Dataset(data, coords={
        "time": ("time", frames, {"units": "s"}), "probe_time": ("probe_time", pt),
        "particle": np.arange(n_particles),
        "kind": ("particle", ["fluid"] * (n_particles - 2) + ["wall"] * 2),
        "material": ("particle", ["water"] * n_particles)})
    ds.attrs.update(status="completed", wall_time=1.5, steps=7, mean_dt=0.1, dx=0.02, h=0.03,
                    config="{}", frames_complete=n_frames, probe_samples_complete=pt.size)
    ds.to_netcdf(path, engine="netcdf4")
    return str(path)


@pytest.fixture
def study(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    return study_from_dict({"base": "base.toml", "vary": {"scheme.artificial_viscosity":
                                                         [0.0, 0.1, 0.2, 0.3]},
                            "names": ["a", "b", "c", "d"]}, tmp_path,
                           output=tmp_path / "s.nc")


@pytest.fixture
def results(tmp_path):
    """Four cases: one with a frame on disk beyond its complete ones, one sampling its
    probes at another rate (interpolated onto the common grid), one failed."""
    return [CaseResult("a", _case_file(tmp_path / "a.nc", 0, written=4), "completed", 7, 1.0),
            CaseResult("b", _case_file(tmp_path / "b.nc", 1, probe_dt=0.25), "completed",
                       7, 1.0),
            CaseResult("c", str(tmp_path / "c.nc"), "failed: SolverError: no"),
            CaseResult("d", _case_file(tmp_path / "d.nc", 3), "completed", 7, 1.0)]


def _eager_fields(results, n_frames=3):
    """The particle fields as the eager merge stacked them (np.full over case x time x
    particle, each completed case's complete frames read whole)."""
    out = {}
    for name in FIELDS:
        stack = np.full((len(results), n_frames, 7), np.nan)
        for i, r in enumerate(results):
            if r.ok:
                with xr.open_dataset(r.path) as run:
                    stack[i] = run[name].values[:n_frames]
        out[name] = stack
    return out


def _eager_file(merged, results, path):
    """The study file of the eager merge: the same dataset with the particle fields held in
    memory, written whole by xarray."""
    eager = merged.copy()
    for name, stack in _eager_fields(results).items():
        eager[name] = xr.Variable(merged[name].dims, stack, attrs=merged[name].attrs)
    eager.to_netcdf(path, engine="netcdf4")
    return path


def _header(var):
    return (var.dtype, var.dimensions, var.chunking(),
            {k: var.getncattr(k) for k in var.ncattrs() if k != "_FillValue"},
            np.isnan(var.getncattr("_FillValue")) if "_FillValue" in var.ncattrs() else None)


def _dask_param(flag):
    if flag:
        return pytest.param(True, id="dask", marks=pytest.mark.skipif(
            not _has_dask(), reason="dask not installed"))
    return pytest.param(False, id="streamed")


def _has_dask():
    try:
        import dask.array  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.parametrize("use_dask", [_dask_param(True), _dask_param(False)])
def test_the_lazy_study_file_equals_the_eager_one_variable_by_variable(study, results,
                                                                       tmp_path, use_dask,
                                                                       monkeypatch):
    # blocks of one frame, so a case's fields take several blocks
    monkeypatch.setattr(lazy_fields, "BLOCK_BYTES", 8 * 7)
    merged = merge_cases(study, results, dask=use_dask)
    assert merged.attrs["particle_fields"] == "included"
    assert (merged["x"].chunks is not None) == use_dask
    write_study(merged, tmp_path / "lazy.nc")
    eager = _eager_file(merged, results, tmp_path / "eager.nc")
    merged.close()
    with netCDF4.Dataset(eager) as e, netCDF4.Dataset(tmp_path / "lazy.nc") as g:
        assert set(g.variables) == set(e.variables)
        assert {k: g.getncattr(k) for k in g.ncattrs()} == {k: e.getncattr(k)
                                                            for k in e.ncattrs()}
        assert g.dimensions.keys() == e.dimensions.keys()
        for name, var in e.variables.items():
            assert _header(g.variables[name]) == _header(var), name
            a, b = var[...], g.variables[name][...]
            assert np.array_equal(np.ma.getdata(a), np.ma.getdata(b),
                                  equal_nan=a.dtype.kind == "f"), name
    # read back as xarray: the same dataset, and the eager stack's values (failed case NaN,
    # the frame beyond a case's complete ones left out)
    want = _eager_fields(results)
    with xr.open_dataset(eager) as e, xr.open_dataset(tmp_path / "lazy.nc") as g:
        xr.testing.assert_identical(g.load(), e.load())
        for name, stack in want.items():
            np.testing.assert_array_equal(g[name].values, stack)
        assert np.isnan(g["x"].values[2]).all()


@pytest.mark.parametrize("use_dask", [_dask_param(True), _dask_param(False)])
def test_merged_particle_fields_are_read_from_the_case_files_when_used(study, results,
                                                                        use_dask):
    merged = merge_cases(study, results, dask=use_dask)
    merged.close()  # the case files are reopened on the next read
    # change case d's file after the merge: the merged field shows the new values, so it
    # was never copied into memory
    with netCDF4.Dataset(results[3].path, "a") as nc:
        nc["p"][1, :] = 123.0
    got = merged["p"].isel(case=3).values
    assert (got[1] == 123.0).all() and not (got[0] == 123.0).any()
    # probe series were read at the merge (small): b's front, sampled every 0.25 s, is
    # interpolated onto the union of the grids (exact for a line)
    t = merged["probe_time"].values
    assert t.size == 13 and np.isclose(t, 0.25).any() and np.isclose(t, 0.3).any()
    np.testing.assert_allclose(merged["front"].values[1], 1.0 + 2.0 * t, rtol=0, atol=1e-12)


def test_writing_a_study_holds_one_block_of_particle_data_not_the_stack(study, tmp_path,
                                                                        monkeypatch):
    """Allocations traced while the study file is written (numpy reports its buffers to
    tracemalloc): the eager merge held the whole stack, the lazy write one case's block."""
    n, frames = 2000, 20
    res = [CaseResult(c, _case_file(tmp_path / f"{c}.nc", k, n_particles=n, n_frames=frames),
                      "completed", 7, 1.0) for k, c in enumerate("abcd")]
    total = 4 * frames * n * 8 * len(FIELDS)  # bytes of every case's particle fields
    monkeypatch.setattr(lazy_fields, "BLOCK_BYTES", 5 * 8 * n)  # five frames a block
    merged = merge_cases(study, res, dask=False)
    tracemalloc.start()
    try:
        write_study(merged, tmp_path / "s.nc")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        merged.close()
    assert peak < total / 8, (peak, total)
    with xr.open_dataset(tmp_path / "s.nc") as g:
        np.testing.assert_array_equal(g["y"].values, np.stack(
            [xr.open_dataset(r.path)["y"].values for r in res]))


def test_open_study_reads_all_but_the_particle_fields(study, results, tmp_path):
    merged = merge_cases(study, results)
    write_study(merged, tmp_path / "s.nc")
    merged.close()
    ds = open_study(tmp_path / "s.nc")
    ds.close()
    with netCDF4.Dataset(tmp_path / "s.nc", "a") as nc:
        nc["x"][0, 0, :] = 7.0
        nc["front"][0, :] = 7.0
    assert (ds["x"].values[0, 0] == 7.0).all()  # read now, from the file
    assert not (ds["front"].values[0] == 7.0).any()  # read by open_study
    assert ds["status"].values.tolist()[2] == "failed: SolverError: no"


def test_a_study_without_particle_fields_closes_its_case_files(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    st = study_from_dict({"base": "base.toml", "particle_fields": False,
                          "vary": {"scheme.artificial_viscosity": [0.0, 0.1]},
                          "names": ["a", "b"]}, tmp_path, output=tmp_path / "s.nc")
    res = [CaseResult(c, _case_file(tmp_path / f"{c}.nc", k), "completed", 7, 1.0)
           for k, c in enumerate("ab")]
    merged = merge_cases(st, res)
    assert "particle" not in merged.dims
    # closed: a writer can open the case file (HDF5 refuses to reopen a file that this
    # process holds open for reading)
    with netCDF4.Dataset(res[0].path, "a") as nc:
        nc["front"][0] = 5.0
    assert merged["front"].values[0, 0] != 5.0
