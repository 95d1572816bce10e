"""The lazy study merge: the per-particle fields are read from the case files where they are
used, and the study file written from them is the file the eager merge (every case's fields
stacked in memory, as sphkit did before) writes, variable for variable. Hand-made case files
in the run files' layout, no simulation."""

import sys
import tracemalloc

import netCDF4
import numpy as np
import pytest
import xarray as xr

from sphkit.api.errors import SphkitError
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


def _append(path):
    """The file opened for writing: netCDF-C refuses a file that this process holds open
    for reading, so this also shows that nothing holds it open."""
    return netCDF4.Dataset(path, "a")


@pytest.mark.parametrize("use_dask", [_dask_param(True), _dask_param(False)])
def test_merged_particle_fields_are_read_from_the_case_files_when_used(study, results,
                                                                        use_dask):
    merged = merge_cases(study, results, dask=use_dask)
    # change case d's file after the merge (no case file is held open): the merged field
    # shows the new values, so it was never copied into memory
    with _append(results[3].path) as nc:
        nc["p"][1, :] = 123.0
    got = merged["p"].isel(case=3).values
    assert (got[1] == 123.0).all() and not (got[0] == 123.0).any()
    with _append(results[3].path):  # the read closed the file again
        pass
    # any basic selection reads the same values as the eager stack (xarray turns a
    # reversed slice into a forward read)
    want = _eager_fields(results)["p"]
    want[3, 1] = 123.0
    sel = {"case": slice(None, None, -1), "time": slice(1, None), "particle": [6, 0, 3]}
    np.testing.assert_array_equal(merged["p"].isel(sel).values,
                                  want[::-1, 1:][:, :, [6, 0, 3]])
    np.testing.assert_array_equal(merged["p"].isel(case=2).values, np.nan * want[0])
    # probe series were read at the merge (small): b's front, sampled every 0.25 s, is
    # interpolated onto the union of the grids (exact for a line)
    t = merged["probe_time"].values
    assert t.size == 13 and np.isclose(t, 0.25).any() and np.isclose(t, 0.3).any()
    np.testing.assert_allclose(merged["front"].values[1], 1.0 + 2.0 * t, rtol=0, atol=1e-12)


def _write_peak(tmp_path, k, use_dask, n=10000, frames=20):
    """Peak of the allocations traced while the study of ``k`` cases (``n`` particles,
    ``frames`` frames, blocks of five frames) is merged and written (numpy reports its
    buffers to tracemalloc), and the bytes of every case's particle fields."""
    d = tmp_path / f"k{k}"
    d.mkdir()
    (d / "base.toml").write_text(BASE)
    st = study_from_dict({"base": "base.toml",
                          "vary": {"scheme.artificial_viscosity": [0.1 * i for i in range(k)]}},
                         d, output=d / "s.nc")
    res = [CaseResult(c.name, _case_file(d / f"{j}.nc", j, n_particles=n, n_frames=frames),
                      "completed", 7, 1.0) for j, c in enumerate(st.cases)]
    tracemalloc.start()
    try:
        write_study(merge_cases(st, res, dask=use_dask), d / "s.nc")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    with xr.open_dataset(d / "s.nc") as g:  # and the file holds every case's fields
        np.testing.assert_array_equal(g["y"].values[-1], xr.open_dataset(res[-1].path)["y"])
    return peak, k * frames * n * 8 * len(FIELDS)


@pytest.mark.parametrize("use_dask", [_dask_param(True), _dask_param(False)])
def test_writing_a_study_holds_a_block_of_particle_data_not_every_case(tmp_path, monkeypatch,
                                                                       use_dask):
    """The eager merge stacked every case's fields (np.full over case x time x particle):
    its peak was at least their total and grew by a case's fields per case. The lazy merge
    and write hold a block of frames, plus per case its file's metadata while merging
    (the particle index: tens of bytes per particle, against 480 here)."""
    monkeypatch.setattr(lazy_fields, "BLOCK_BYTES", 5 * 8 * 10000)
    peak2, total2 = _write_peak(tmp_path, 2, use_dask)
    peak6, total6 = _write_peak(tmp_path, 6, use_dask)
    assert peak6 < total6 / 4, (peak6, total6)
    assert peak6 - peak2 < (total6 - total2) / 4, (peak2, peak6)


def test_open_study_reads_all_but_the_particle_fields_and_closes_the_file(study, results,
                                                                          tmp_path):
    write_study(merge_cases(study, results), tmp_path / "s.nc")
    ds = open_study(tmp_path / "s.nc")
    with _append(tmp_path / "s.nc") as nc:  # not held open
        nc["x"][0, 0, :] = 7.0
        nc["front"][0, :] = 7.0
    assert (ds["x"].values[0, 0] == 7.0).all()  # read now, from the file
    assert not (ds["front"].values[0] == 7.0).any()  # read by open_study
    assert ds["status"].values.tolist()[2] == "failed: SolverError: no"
    np.testing.assert_array_equal(ds["y"].values, _eager_fields(results)["y"])
    assert ds["x"].attrs == {"units": "m", "long_name": "x position"}


def test_a_study_file_held_by_open_study_can_be_opened_again(study, results, tmp_path):
    """netCDF-C crashed the process when a study file that open_study held open was opened
    again (as `sphkit plot` does); open_study now holds no handle."""
    path = tmp_path / "s.nc"
    write_study(merge_cases(study, results), path)
    held = open_study(path)
    for _ in range(3):
        again = open_study(path)
        assert again["x"].shape == held["x"].shape == (4, 3, 7)
        np.testing.assert_array_equal(again["x"].values, held["x"].values, strict=True)


def test_case_files_are_closed_after_merging_without_particle_fields(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    st = study_from_dict({"base": "base.toml", "particle_fields": False,
                          "vary": {"scheme.artificial_viscosity": [0.0, 0.1]},
                          "names": ["a", "b"]}, tmp_path, output=tmp_path / "s.nc")
    res = [CaseResult(c, _case_file(tmp_path / f"{c}.nc", k), "completed", 7, 1.0)
           for k, c in enumerate("ab")]
    merged = merge_cases(st, res)
    assert "particle" not in merged.dims
    with _append(res[0].path) as nc:
        nc["front"][0] = 5.0
    assert merged["front"].values[0, 0] != 5.0


def test_asking_for_dask_without_dask_is_a_clear_error(study, results, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.array", None)  # import dask.array fails
    with pytest.raises(SphkitError, match=r"merge_cases\(dask=True\): dask is not installed"):
        merge_cases(study, results, dask=True)
    merged = merge_cases(study, results)  # the default falls back to the lazily indexed array
    assert merged["x"].chunks is None
    np.testing.assert_array_equal(merged["x"].values, _eager_fields(results)["x"])
