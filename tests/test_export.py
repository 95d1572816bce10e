"""sphkit export --vtk: a .vtu per frame and a .pvd collection that VTK's own reader opens,
with the run's fields and times read back unchanged; bad input refused before any file."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from sphkit.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_files import write_run_file  # noqa: E402

pytest.importorskip("meshio")

FRAMES = 5


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    return write_run_file(tmp_path_factory.mktemp("run") / "tank.nc", frames=FRAMES)


@pytest.fixture(scope="module")
def exported(run_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("vtk")
    assert main(["export", str(run_file), "--vtk", "-d", str(out), "--no-progress"]) == 0
    return out / "tank.pvd"


def _pvd(path: Path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection"
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def test_pvd_lists_every_frame_with_its_time(run_file, exported):
    entries = _pvd(exported)
    with xr.open_dataset(run_file) as ds:
        times = ds["time"].values
    assert len(entries) == FRAMES
    np.testing.assert_array_equal([t for t, _ in entries], times)  # repr round-trips exactly
    for _, name in entries:
        assert (exported.parent / name).is_file()


def test_vtu_declares_every_particle_field(run_file, exported):
    """Parsed with the standard library: one point per particle, one array per field."""
    with xr.open_dataset(run_file) as ds:
        n = ds.sizes["particle"]
        fields = {v for v in ds.data_vars if ds[v].dims in (("time", "particle"), ("particle",))}
    root = ET.parse(exported.parent / _pvd(exported)[0][1]).getroot()
    piece = root.find("UnstructuredGrid/Piece")
    assert int(piece.get("NumberOfPoints")) == n
    names = {a.get("Name") for a in piece.find("PointData")}
    assert names == (fields - {"x", "y"}) | {"velocity", "kind", "material"}


def test_vtk_reader_reads_back_fields_points_and_codes(run_file, exported):
    """VTK's own XML reader (the one ParaView uses) returns the run's values bit for bit."""
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    with xr.open_dataset(run_file) as ds:
        for k, (_, name) in enumerate(_pvd(exported)):
            r = vtk.vtkXMLUnstructuredGridReader()
            r.SetFileName(str(exported.parent / name))
            r.Update()
            grid = r.GetOutput()
            pts = vtk_to_numpy(grid.GetPoints().GetData())
            np.testing.assert_array_equal(pts[:, 0], ds["x"].values[k])
            np.testing.assert_array_equal(pts[:, 1], ds["y"].values[k])
            np.testing.assert_array_equal(pts[:, 2], 0.0)
            pd = grid.GetPointData()
            for f in ("u", "v", "p", "rho", "mu"):
                np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray(f)), ds[f].values[k])
            np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("mass")), ds["mass"].values)
            vel = vtk_to_numpy(pd.GetArray("velocity"))
            np.testing.assert_array_equal(vel[:, :2].T, [ds["u"].values[k], ds["v"].values[k]])
            kind = vtk_to_numpy(pd.GetArray("kind"))
            names = np.array(["fluid", "wall", "body"])[kind]
            np.testing.assert_array_equal(names, ds["kind"].values.astype(str))
            assert grid.GetNumberOfCells() == ds.sizes["particle"]  # a vertex per particle


def test_times_and_fields_select_what_is_written(run_file, tmp_path):
    assert main(["export", str(run_file), "--vtk", "-d", str(tmp_path), "--times", "0.1",
                 "0.38", "0.4", "--fields", "pressure", "rho", "--no-progress"]) == 0
    entries = _pvd(tmp_path / "tank.pvd")
    assert [t for t, _ in entries] == [0.1, 0.4]  # the nearest frames, each once
    assert sorted(p.name for p in tmp_path.glob("*.vtu")) == ["tank_0001.vtu", "tank_0004.vtu"]
    piece = ET.parse(tmp_path / "tank_0004.vtu").getroot().find("UnstructuredGrid/Piece")
    assert {a.get("Name") for a in piece.find("PointData")} == {
        "p", "rho", "velocity", "kind", "material"}


def test_unknown_field_refused_naming_the_valid_ones(run_file, tmp_path, capsys):
    out = tmp_path / "vtk"
    assert main(["export", str(run_file), "--vtk", "-d", str(out), "--fields", "presure"]) == 2
    err = capsys.readouterr().err
    assert "sphkit: error: --fields 'presure'" in err
    assert "valid fields: mass, x, y, u, v, p, rho, mu" in err
    assert "Did you mean 'pressure'?" in err
    assert not out.exists()  # refused before anything was written


def test_time_outside_the_run_refused(run_file, tmp_path, capsys):
    assert main(["export", str(run_file), "--vtk", "-d", str(tmp_path), "--times", "2"]) == 2
    assert "--times 2: outside the run's frames, which span t = 0 to 0.4 s" in (
        capsys.readouterr().err)
    assert not list(tmp_path.iterdir())


def test_non_sphkit_netcdf_refused(tmp_path, capsys):
    """A netCDF file with the right dims and variables but none of sphkit's attributes."""
    path = tmp_path / "other.nc"
    xr.Dataset({"x": (("time", "particle"), np.zeros((2, 3))),
                "y": (("time", "particle"), np.zeros((2, 3)))},
               coords={"time": [0.0, 1.0]}).to_netcdf(path)
    assert main(["export", str(path), "--vtk", "-d", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "is not a run file written by sphkit run" in err
    assert "no attribute 'config'" in err and "no variable 'kind'" in err


def test_non_netcdf_file_refused(tmp_path, capsys):
    path = tmp_path / "notes.nc"
    path.write_text("not a netCDF file\n")
    assert main(["export", str(path), "--vtk"]) == 2
    assert "is not a netCDF run file written by sphkit run" in capsys.readouterr().err


def test_export_needs_a_format(run_file, capsys):
    assert main(["export", str(run_file)]) == 2
    assert "sphkit export needs a format: --vtk" in capsys.readouterr().err


def test_unwritten_last_frame_is_left_out(run_file, tmp_path):
    """A run killed while writing a frame leaves its time but no positions: not exported."""
    import shutil

    import netCDF4

    cut = tmp_path / "cut.nc"
    shutil.copy(run_file, cut)
    with netCDF4.Dataset(cut, "a") as nc:
        nc["time"][FRAMES] = 0.5
    assert main(["export", str(cut), "--vtk", "-d", str(tmp_path / "o"), "--no-progress"]) == 0
    assert len(_pvd(tmp_path / "o" / "cut.pvd")) == FRAMES


def test_frames_past_the_complete_counter_are_left_out(run_file, tmp_path):
    """Frames the writer did not mark complete (its frames_complete counter) are not
    exported, even when their positions were written: the rule open_run applies."""
    import shutil

    import netCDF4

    cut = tmp_path / "counted.nc"
    shutil.copy(run_file, cut)
    with netCDF4.Dataset(cut, "a") as nc:
        nc.setncattr("frames_complete", FRAMES - 2)
    assert main(["export", str(cut), "--vtk", "-d", str(tmp_path / "o"), "--no-progress"]) == 0
    assert len(_pvd(tmp_path / "o" / "counted.pvd")) == FRAMES - 2


@pytest.mark.skipif(not Path("/proc/self/statm").is_file(), reason="reads Linux's statm")
def test_reading_every_frame_keeps_memory_bounded(tmp_path):
    """Reading 40 frames of 20k particles (7 fields, 45 MB) one at a time: the process grows
    by less than a quarter of the data (netCDF-C's default chunk cache of 64 MiB a variable
    kept every frame read: +43.8 MB measured)."""
    import netCDF4

    n, frames, fields = 20_000, 40, ["x", "y", "u", "v", "p", "rho", "mu"]
    path = tmp_path / "big.nc"
    with netCDF4.Dataset(path, "w") as nc:
        nc.createDimension("time", None)
        nc.createDimension("particle", n)
        t = nc.createVariable("time", "f8", ("time",))
        nc.createVariable("kind", str, ("particle",))[:] = np.full(n, "fluid", dtype=object)
        for f in fields:  # laid out as sphkit.engine.output.RunWriter does
            nc.createVariable(f, "f8", ("time", "particle"), chunksizes=(1, n)).units = "1"
        nc.config, nc.sphkit_version, nc.status = "{}", "test", "completed"
        rng = np.random.default_rng(1)
        for k in range(frames):  # a frame at a time, as a run writes them
            t[k] = 0.1 * k
            for f in fields:
                nc[f][k, :] = rng.random(n)

    # read in a fresh process: one that wrote the file shares HDF5 state that hides the growth
    code = (
        "import sys; from pathlib import Path\n"
        "from sphkit.post.reader import open_run_lazy, read_frame\n"
        "rss = lambda: int(Path('/proc/self/statm').read_text().split()[1]) * 4096 / 1e6\n"
        f"fields = {fields!r}\n"
        "with open_run_lazy(sys.argv[1]) as ds:\n"
        "    read_frame(ds, 0, fields); start = rss()\n"
        "    for k in range(1, ds.sizes['time']): read_frame(ds, k, fields)\n"
        "    print(rss() - start)\n")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                         text=True, check=True, env={**os.environ,
                                                     "HDF5_USE_FILE_LOCKING": "FALSE"})
    grown = float(out.stdout.split()[-1])
    data = frames * n * len(fields) * 8 / 1e6
    assert grown < 0.25 * data, f"grew {grown:.1f} MB reading {data:.0f} MB of frames"


def test_second_export_into_the_same_directory_is_refused_unless_overwrite(run_file, tmp_path,
                                                                           capsys):
    """The overwrite policy of docs/output.md: an earlier export's .pvd and .vtu files are
    not replaced unless --overwrite is given; the refused attempt leaves them unchanged."""
    out = tmp_path / "o"
    args = ["export", str(run_file), "--vtk", "-d", str(out), "--no-progress"]
    assert main(args) == 0
    pvd = out / f"{run_file.stem}.pvd"
    before = pvd.stat().st_mtime_ns, pvd.read_bytes()
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "sphkit: error:" in err and str(pvd) in err and "--overwrite" in err
    assert (pvd.stat().st_mtime_ns, pvd.read_bytes()) == before
    assert main([*args, "--overwrite"]) == 0
    assert len(_pvd(pvd)) == FRAMES
