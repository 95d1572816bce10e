"""Studies end to end: one command runs the cases in separate processes, a broken case does
not stop the others, the merged dataset, the metrics table and the plots are written, and a
dask LocalCluster gives the same dataset as local processes. Merging and scoring are also
checked on hand-made case files with known answers (no simulation)."""

import contextlib
import io
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from sphkit.cli import main
from sphkit.engine.runner import open_run
from sphkit.reference import metrics, validation
from sphkit.study.execution import CaseResult, compare
from sphkit.study.merge import merge_cases, open_metrics, open_study
from sphkit.study.scoring import score_case, study_metrics
from sphkit.study.spec import Reference, study_from_dict

KO = "dambreak_front_KO1996_experiment_pysph"

# three tiny dam breaks (318 particles, 0.1 s): two alphas, and one with a fixed time step
# 20x the stable one, which blows up within a few steps
STUDY = f"""
base = "{{base}}"
mode = "zip"
names = ["av0.05", "av0.1", "broken"]

[overrides]
"run.end_time" = 0.1
"run.output_interval" = 0.05
"scene.dx" = 0.02

[vary]
"scheme.artificial_viscosity" = [0.05, 0.1, 0.1]
"run.dt" = [2e-4, 2e-4, 5e-3]

[[reference]]
data = "{KO}"
probe = "front"
transform = "dam_break_front"
label = "KO"

[[reference]]
case = "av0.1"
probe = "front"
label = "self"
"""

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DROP = ["case_file", "config", "wall_time", "particle_steps_per_second", "step_time",
        "compile_time", "peak_memory"]  # measured, so they differ between executors


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The study run by the CLI on two local processes (the default executor)."""
    d = tmp_path_factory.mktemp("study")
    path = d / "tiny.toml"
    path.write_text(STUDY.format(base=(EXAMPLES / "dam_break.toml").as_posix()))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["compare", str(path), "-o", str(d / "tiny.nc"), "--processes", "2"])
    return {"dir": d, "study": path, "rc": rc, "log": out.getvalue(), "err": err.getvalue(),
            "ds": open_study(d / "tiny.nc")}


def test_one_command_reports_each_case_and_a_broken_case_does_not_stop_the_others(local):
    log = local["log"]
    assert local["rc"] == 1  # not every case completed
    assert "3 cases, zip of scheme.artificial_viscosity (2) with run.dt (2), on 2 local " \
           "processes" in log
    lines = [ln for ln in log.splitlines() if ln.startswith("[")]
    assert sorted(ln[:5] for ln in lines) == ["[1/3]", "[2/3]", "[3/3]"]
    assert any("broken: FAILED" in ln and "unstable at step" in ln for ln in lines)
    assert sum("completed, 500 steps" in ln for ln in lines) == 2
    assert "3 cases: 2 completed, 1 failed (broken: unstable at step" in log
    # the reason a study exits 1 is on stderr too, so `-q` or a silenced stdout still says it
    assert local["err"].startswith("sphkit: 3 cases: 2 completed, 1 failed (broken: unstable")


def test_stepping_time_is_positive_with_compilation_inside_the_run(local):
    """step_time is the run call's time minus the compilation inside that same call, so it
    is positive even for the case that compiled the loops (the file's wall time starts after
    the first compilations; subtracting from it gave negative stepping and rates)."""
    ds = local["ds"]
    ok = np.array([not str(s).startswith("unstable") for s in ds.status.values])
    assert ok.sum() == 2
    assert (ds.step_time.values[ok] > 0).all() and (ds.compile_time.values[ok] >= 0).all()
    assert (ds.particle_steps_per_second.values[ok] > 0).all()


def test_the_dataset_has_a_case_dim_with_coords_naming_what_varied(local):
    ds = local["ds"]
    assert ds.sizes["case"] == 3 and list(ds["case"].values) == ["av0.05", "av0.1", "broken"]
    assert ds["scheme.artificial_viscosity"].values.tolist() == [0.05, 0.1, 0.1]
    assert ds["run.dt"].values.tolist() == [2e-4, 2e-4, 5e-3]
    assert ds["status"].values[:2].tolist() == ["completed", "completed"]
    assert ds["status"].values[2].startswith("unstable at step")
    assert json.loads(ds.attrs["varied"]) == ["scheme.artificial_viscosity", "run.dt"]
    # probe series are the runs' own, on their common probe_time; the failed case is NaN
    for i in (0, 1):
        run = open_run(local["dir"] / str(ds["case_file"].values[i]))
        assert run.attrs["status"] == "completed"
        np.testing.assert_array_equal(ds["front"].values[i], run["front"].values)
        np.testing.assert_array_equal(ds["probe_time"].values, run["probe_time"].values)
    assert ds.sizes["probe_time"] == 21 and ds["probe_time"].values[-1] == pytest.approx(0.1)
    assert np.isnan(ds["front"].values[2]).all() and np.isnan(ds["wall_time"].values[2])
    # the alphas differ, so do the fronts
    assert not np.array_equal(ds["front"].values[0], ds["front"].values[1])
    # same particles in every case: per-particle fields are kept
    assert ds.attrs["particle_fields"] == "included"
    assert ds["x"].dims == ("case", "time", "particle") and ds.sizes["particle"] == 318
    assert ds["n_particles"].values.tolist() == [318, 318, -1]
    assert (ds["steps"].values[:2] == 500).all()


def test_the_metrics_table_scores_every_case_against_data_and_against_a_case(local):
    ds = local["ds"]
    m = open_metrics(local["dir"] / "tiny.nc")
    assert list(m["reference"].values) == ["KO", "self"]
    # by hand: the run's front in KO variables, interpolated at the measured times it spans
    run = open_run(local["dir"] / str(ds["case_file"].values[0]))
    T, Z = validation.dam_break_front(run)
    t_ref = np.array([0.0, 0.381, 0.769, 1.153])
    z_ref = np.array([1.000, 1.111, 1.252, 1.505])
    assert T[-1] > t_ref[-1] and T[-1] < 1.537  # exactly these four points are inside
    want = metrics.all_metrics(z_ref, np.interp(t_ref, T, Z))
    for k, v in want.items():
        assert float(m[k].sel(case="av0.05", reference="KO")) == pytest.approx(v, rel=1e-12)
    assert int(m["n"].sel(case="av0.05", reference="KO")) == 4
    # the reference case against itself is perfect; the failed case scores NaN
    me = m.sel(case="av0.1", reference="self")
    assert float(me["r"]) == pytest.approx(1.0) and float(me["eL2"]) == 0.0
    assert int(me["n"]) == 21
    assert np.isnan(m["r"].sel(case="broken")).all()
    # the CSV next to the dataset holds the same numbers, one row per case and reference
    csv = pd.read_csv(local["dir"] / "tiny_metrics.csv")
    assert len(csv) == 6 and {"r", "MAE", "RMSE", "NSE", "NRMSE", "eL2", "n"} <= set(csv)
    row = csv[(csv.case == "av0.05") & (csv.reference == "KO")].iloc[0]
    assert row["eL2"] == pytest.approx(want["eL2"], rel=1e-12)
    assert row["scheme.artificial_viscosity"] == 0.05
    # and the CLI printed the table
    assert "against KO:" in local["log"] and "broken (failed)" in local["log"]
    # recomputed from the saved dataset alone (references stored in its attrs): the same
    again = study_metrics(ds)
    xr.testing.assert_allclose(again[["r", "eL2", "n"]], m[["r", "eL2", "n"]])


def test_plots_are_written_next_to_the_dataset_and_sphkit_plot_redraws_them(local):
    d = local["dir"]
    names = ["tiny_front.png", "tiny_column_height.png", "tiny_kinetic_energy.png",
             "tiny_metrics.png"]
    for n in names:
        assert (d / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        (d / n).unlink()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["plot", str(d / "tiny.nc"), "--probe", "front"])
    assert rc == 0 and "against KO:" in out.getvalue()
    assert (d / "tiny_front.png").is_file() and (d / "tiny_metrics.png").is_file()
    assert not (d / "tiny_column_height.png").exists()


def test_a_dask_local_cluster_gives_the_same_dataset_as_local_processes(local):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        ds = compare(local["study"], output=local["dir"] / "dask" / "tiny.nc",
                     scheduler=cluster.scheduler_address, plots=False, progress=False)
    assert (local["dir"] / "dask" / "tiny_cases").is_dir()
    xr.testing.assert_equal(ds.drop_vars(DROP), local["ds"].drop_vars(DROP))
    for v in ("front", "column_height", "kinetic_energy"):
        np.testing.assert_array_equal(ds[v].values, local["ds"][v].values)


def test_cli_compare_errors_are_one_paragraph_and_run_nothing(tmp_path, capsys, examples):
    p = tmp_path / "bad.toml"
    p.write_text(f'base = "{(examples / "dam_break.toml").as_posix()}"\n'
                 '[vary]\n"scheme.artificial_viscosity" = [0.1]\n"scheme.alpah" = [0.2]\n')
    assert main(["compare", str(p), "-o", str(tmp_path / "bad.nc")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sphkit: error: study ")
    assert "unknown key 'scheme.alpah'" in err
    assert not (tmp_path / "bad_cases").exists() and not (tmp_path / "bad.nc").exists()


def _crash_or_complete(name, raw, source, output, threads):
    """A stand-in for run_case (top level, so spawned workers can import it)."""
    if name == "crash":
        os._exit(3)  # the worker process dies, as on a segfault
    return CaseResult(name, output, "completed", 1, 0.0)


def test_a_worker_process_that_dies_fails_only_its_own_case(tmp_path):
    from sphkit.study.execution import _Job, _run_local

    names = ["a", "crash", "b", "c"]
    jobs = [_Job(i, n, (n, {}, "", str(tmp_path / f"{n}.nc"), 1)) for i, n in enumerate(names)]
    got = {}
    _run_local(jobs, 2, lambda job, res: got.__setitem__(job.name, res), fn=_crash_or_complete)
    assert sorted(got) == sorted(names)
    assert got["crash"].status.startswith("failed: the worker process died")
    assert all(got[n].status == "completed" for n in ("a", "b", "c"))


# -- merging and scoring on hand-made runs --------------------------------------------------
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


def _fake_run(path, probe_time, front, *, n_particles=4, frames=(0.0, 0.5, 1.0),
              surface=None, surface_x=None):
    """A file in the layout sphkit.engine.output writes (only what merging reads)."""
    frames = np.asarray(frames)
    ds = xr.Dataset(
        {"front": ("probe_time", np.asarray(front, float), {"units": "m"}),
         "density_error": ("time", np.linspace(0, 1, frames.size)),
         "x": (("time", "particle"), np.ones((frames.size, n_particles)))},
        coords={"probe_time": np.asarray(probe_time, float), "time": frames,
                "particle": np.arange(n_particles),
                "kind": ("particle", ["fluid"] * n_particles),
                "material": ("particle", ["water"] * n_particles)})
    if surface is not None:
        ds["surface"] = (("probe_time", "surface_point"), np.asarray(surface, float),
                         {"units": "m", "long_name": "free-surface elevation"})
        ds["surface_x"] = ("surface_point", np.asarray(surface_x, float), {"units": "m"})
    ds.attrs.update(status="completed", wall_time=1.5, steps=7, mean_dt=0.1, dx=0.02, h=0.03,
                    config="{}")
    ds.to_netcdf(path)
    return str(path)


@pytest.fixture
def two_cases(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    return study_from_dict({"base": "base.toml", "vary": {"scheme.artificial_viscosity":
                                                         [0.0, 0.1, 0.2]},
                            "names": ["a", "b", "c"]}, tmp_path,
                           output=tmp_path / "s.nc")


def test_merge_interpolates_differing_probe_times_and_drops_unequal_particles(two_cases,
                                                                            tmp_path):
    ta = np.linspace(0.0, 1.0, 11)          # every 0.1 s
    tb = np.linspace(0.0, 0.8, 5)           # every 0.2 s, ends early
    a = _fake_run(tmp_path / "a.nc", ta, 2.0 * ta)
    b = _fake_run(tmp_path / "b.nc", tb, 1.0 + tb, n_particles=6, frames=(0.0, 0.5))
    results = [CaseResult("a", a, "completed", 7, 1.0), CaseResult("b", b, "completed", 7, 1.0),
               CaseResult("c", str(tmp_path / "c.nc"), "failed: SolverError: no")]
    ds = merge_cases(two_cases, results)
    np.testing.assert_allclose(ds["probe_time"].values, ta)  # the union of both grids
    np.testing.assert_allclose(ds["front"].values[0], 2.0 * ta)
    # b is linear, so interpolation is exact; NaN past its last sample
    np.testing.assert_allclose(ds["front"].values[1][:9], 1.0 + ta[:9])
    assert np.isnan(ds["front"].values[1][9:]).all()
    assert np.isnan(ds["front"].values[2]).all()
    assert ds["status"].values.tolist() == ["completed", "completed", "failed: SolverError: no"]
    assert ds["scheme.artificial_viscosity"].values.tolist() == [0.0, 0.1, 0.2]
    # frame diagnostics on the union of frame times; b has no frame at 1.0 s
    np.testing.assert_allclose(ds["time"].values, [0.0, 0.5, 1.0])
    assert np.isnan(ds["density_error"].values[1, 2])
    assert "particle" not in ds.dims and ds.attrs["particle_fields"].startswith(
        "omitted: particle counts differ (4, 6)")
    assert ds.attrs["summary"] == "3 cases: 2 completed, 1 failed (c: failed: SolverError: no)"


def test_vector_probes_share_points_or_keep_them_per_case_and_score_against_data(two_cases,
                                                                               tmp_path):
    t = np.array([0.0, 0.5, 1.0])
    xs = np.array([1.0, 2.0, 3.0])
    prof = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.3], [0.2, 0.4, 0.6]])
    a = _fake_run(tmp_path / "a.nc", t, t, surface=prof, surface_x=xs)
    b = _fake_run(tmp_path / "b.nc", t, t, surface=prof[:, :2] * 2, surface_x=xs[:2])
    c = _fake_run(tmp_path / "c.nc", t, t, surface=prof, surface_x=xs)
    ds = merge_cases(two_cases, [CaseResult(n, p, "completed") for n, p in
                                 zip("abc", (a, b, c), strict=True)])
    # b has two points only: padded with NaN, and the point coordinate gets a case dim
    assert ds["surface"].dims == ("case", "probe_time", "surface_point")
    assert ds["surface_x"].dims == ("case", "surface_point")
    assert np.isnan(ds["surface"].values[1, :, 2]).all()
    assert ds["particle"].size == 4  # equal particles: kept
    # a measured profile at t = 0.5 s, between the gauges: scored after interpolation
    mx, my = np.array([1.5, 2.5, 3.5]), np.array([0.16, 0.24, 0.0])
    ref = Reference(kind="data", label="gauges", probe="surface", time=0.5, x=mx, y=my)
    got, n = score_case(ds, 0, ref)
    assert n == 2  # x = 3.5 is beyond the last gauge: left out
    want = metrics.all_metrics(my[:2], np.array([0.15, 0.25]))
    assert got == pytest.approx(want)
    # against case a, case c (identical) is perfect and b is not
    self_ref = Reference(kind="case", label="vs a", probe="surface", time=1.0, case="a")
    assert score_case(ds, 2, self_ref)[0]["eL2"] == 0.0
    assert score_case(ds, 1, self_ref)[0]["eL2"] > 0.5
    m = study_metrics(ds, [ref, self_ref])
    assert m["eL2"].dims == ("case", "reference") and m["n"].values.tolist() == [[2, 3],
                                                                                 [1, 2],
                                                                                 [2, 3]]


def test_plot_study_draws_every_probe_generic_over_scalar_and_vector(two_cases, tmp_path):
    pytest.importorskip("matplotlib")
    from sphkit.study.plots import plot_study, probe_variables

    t = np.linspace(0.0, 1.0, 6)
    xs = np.linspace(0.0, 1.0, 5)
    runs = [_fake_run(tmp_path / f"{n}.nc", t, t * (k + 1),
                      surface=np.outer(t, xs) * (k + 1), surface_x=xs)
            for k, n in enumerate("abc")]
    results = [CaseResult(n, p, "completed") for n, p in zip("ab", runs, strict=False)]
    results.append(CaseResult("c", runs[2], "unstable at step 3"))
    ds = merge_cases(two_cases, results)
    assert probe_variables(ds) == ["front", "surface"]
    files = plot_study(ds, directory=tmp_path / "png", stem="s", times=[0.4, 1.0])
    assert [f.name for f in files] == ["s_front.png", "s_surface.png"]
    assert all(f.read_bytes()[:4] == b"\x89PNG" for f in files)
