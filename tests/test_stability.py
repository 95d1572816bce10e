"""Stability maps (sphkit.study.stability, `sphkit stability`): the bisection on a judge with a
known threshold, a real WCSPH bracket, the command's errors before anything runs, and the
redraw of a saved map by `sphkit plot`."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sphkit.api.errors import ConfigError
from sphkit.cli import main
from sphkit.study.stability import (
    CLEAN,
    ERROR,
    FLAGGED,
    Bracket,
    MapSpec,
    Verdict,
    bisect,
    format_map,
    make_spec,
    map_dataset,
    open_stability,
    probe_run,
    stability_map,
)

EX = Path(__file__).resolve().parents[1] / "examples"
L = 0.146


def threshold_judge(threshold: float, calls: list[float]):
    def judge(value: float) -> Verdict:
        calls.append(value)
        if value <= threshold:
            return Verdict(CLEAN)
        return Verdict(FLAGGED, "fake", value=value, bound=threshold)
    return judge


# -- the bisection -------------------------------------------------------------------------
@pytest.mark.parametrize("threshold", [0.137, 0.5, 0.6234, 0.99])
@pytest.mark.parametrize("tol", [0.1, 0.01, 1e-4])
def test_bisection_brackets_a_known_threshold_within_tol(threshold, tol):
    calls: list[float] = []
    b = bisect(threshold_judge(threshold, calls), 0.05, 1.0, tol)
    assert b.clean <= threshold < b.flagged
    assert b.flagged - b.clean <= tol * b.flagged
    assert b.flag is not None and b.flag.check == "fake"
    # halving from a (hi - lo) bracket to tol * limit: the two ends plus log2 of the ratio
    expected = 2 + math.log2((1.0 - 0.05) / (tol * threshold))
    assert b.runs == len(calls) == len(b.probes)
    assert expected - 1 <= b.runs <= expected + 1
    assert calls[:2] == [0.05, 1.0]


def test_bisection_outside_the_range_stops_after_the_ends():
    calls: list[float] = []
    b = bisect(threshold_judge(0.01, calls), 0.05, 1.0, 0.01)
    assert (math.isnan(b.clean), b.flagged, b.runs) == (True, 0.05, 1)
    calls.clear()
    b = bisect(threshold_judge(2.0, calls), 0.05, 1.0, 0.01)
    assert (b.clean, math.isnan(b.flagged), b.runs) == (1.0, True, 2)


def test_a_config_refused_inside_the_range_ends_the_row_without_a_bracket():
    """A probe whose config is refused at set-up (verdict error) is bad input, not a limit:
    the row stops there and has neither a clean nor a flagged value."""
    calls: list[float] = []

    def judge(value: float) -> Verdict:
        calls.append(value)
        if value > 0.5:
            return Verdict(ERROR, "config error", status="error: ConfigError: off lattice")
        return Verdict(CLEAN)

    b = bisect(judge, 0.1, 1.0, 0.01)
    assert calls == [0.1, 1.0]
    assert math.isnan(b.clean) and math.isnan(b.flagged)
    assert b.flag is not None and b.flag.verdict == ERROR
    calls.clear()
    b = bisect(judge, 0.6, 1.0, 0.01)
    assert calls == [0.6] and math.isnan(b.clean) and math.isnan(b.flagged)


def test_dataset_holds_every_probe_and_the_bracket(tmp_path):
    spec = MapSpec(raw={}, source="fake.toml", knob="scheme.cfl", lo=0.05, hi=1.0,
                   against="scene.dx", values=(0.02, 0.01), tol=0.05,
                   output=tmp_path / "m.nc")
    rows = [bisect(threshold_judge(t, []), 0.05, 1.0, 0.05) for t in (0.7, 0.4)]
    ds = map_dataset(spec, rows, wall_time=0.0)
    assert ds.sizes["probe"] == sum(b.runs for b in rows)
    assert ds.sizes["row"] == 2
    np.testing.assert_array_equal(ds["against"].values, [0.02, 0.01])
    for r, t in enumerate((0.7, 0.4)):
        sel = ds["probe_row"].values == r
        clean = ds["verdict"].values[sel] == CLEAN
        assert np.all(ds["value"].values[sel][clean] <= t)
        assert np.all(ds["value"].values[sel][~clean] > t)
        assert ds["largest_clean"].values[r] == ds["value"].values[sel][clean].max()
        assert ds["first_flagged"].values[r] == ds["value"].values[sel][~clean].min()
    assert list(ds["flag_check"].values) == ["fake", "fake"]
    assert "scene.dx" in format_map(ds)


# -- a real bracket ------------------------------------------------------------------------
TINY = {"scene.dx": L / 8, "run.end_time": 0.06, "run.output_interval": 0.02,
        "run.probe_interval": 0.02}


def test_wcsph_dam_break_cfl_bracket(tmp_path):
    """L/8 dam break to 0.06 s: cfl 0.3 completes clean, cfl 1.0 (the largest value the
    config accepts) is flagged by a health check; the bracket lies between and its flagged run
    names the check and a value above its bound."""
    spec = make_spec(EX / "dam_break.toml", "scheme.cfl", 0.3, 1.0, tol=0.1, overrides=TINY,
                     output=tmp_path / "db.nc")
    ds = stability_map(spec, processes=0)
    clean, flagged = float(ds["largest_clean"][0]), float(ds["first_flagged"][0])
    assert 0.3 <= clean < flagged <= 1.0
    assert flagged - clean <= 0.1 * flagged
    probes = {float(v): str(c) for v, c in zip(ds["value"].values, ds["verdict"].values,
                                               strict=True)}
    assert probes[0.3] == CLEAN and probes[1.0] == FLAGGED
    assert str(ds["flag_check"].values[0]) in ("density_error", "energy", "volume")
    assert float(ds["flag_value"][0]) > float(ds["flag_bound"][0])
    flagged_status = ds["status"].values[ds["verdict"].values == FLAGGED]
    # early stop: the warn bounds ran as error bounds, so a flagged probe ended at its frame
    assert all(st.startswith("unstable: health check ") for st in flagged_status)
    assert np.all(ds["steps"].values > 0)
    assert np.all(ds["wall_time"].values > 0)
    assert not spec.runs_dir.exists()  # probe files are removed unless kept
    again = open_stability(tmp_path / "db.nc")
    assert float(again["first_flagged"][0]) == flagged


def test_probe_run_with_warnings_names_the_worst_check(tmp_path):
    """A probe run to its end in warn mode (--full-runs): the verdict names the variable
    that passed its bound by the largest factor, with its largest value over the frames."""
    import xarray as xr

    from sphkit.engine.config import read_file, set_dotted

    raw = read_file(EX / "dam_break.toml")
    for key, value in {**TINY, "scheme.cfl": 1.0, "run.progress": False}.items():
        set_dotted(raw, key, value)
    out = tmp_path / "p.nc"
    from sphkit.engine.health import HealthWarning

    with pytest.warns(HealthWarning):
        res = probe_run(raw, str(EX / "dam_break.toml"), str(out), keep=True)
    assert res.verdict == FLAGGED and res.status.startswith("completed with health warnings")
    with xr.open_dataset(out) as ds:
        assert res.value == pytest.approx(float(ds[res.variable].max()), rel=1e-12)
        ratios = {v: float(ds[v].max()) / res.bound for v in ds.data_vars
                  if ds[v].attrs.get("health_check") == res.check}
        assert ratios[res.variable] > 1
        assert ds.attrs["steps"] == res.steps
    assert res.time > 0


def test_probes_run_health_checks_in_error_mode_keeping_bounds_and_offs():
    spec = MapSpec(raw={"run": {"health": {"energy": "off", "volume": 0.01,
                                           "density_error": {"mode": "warn", "bound": 0.02}}}},
                   source="x.toml", knob="scheme.cfl", lo=0.1, hi=0.5, against=None,
                   values=(None,), tol=0.1, output=Path("m.nc"))
    health = spec.row_raw(0)["run"]["health"]
    assert health["energy"] == "off"
    assert health["volume"] == {"mode": "error", "bound": 0.01}
    assert health["density_error"] == {"mode": "error", "bound": 0.02}
    assert health["mass"] == {"mode": "error"}
    assert spec.raw["run"]["health"]["volume"] == 0.01  # the spec's own data untouched
    full = MapSpec(**{**spec.__dict__, "early_stop": False})
    assert full.row_raw(0)["run"]["health"] == spec.raw["run"]["health"]


# -- the command's errors ------------------------------------------------------------------
def _cli(capsys, *argv: str) -> tuple[int, str]:
    code = main(["stability", str(EX / "dam_break.toml"), *argv])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--knob", "scheme.cfll", "--range", "0.1", "0.5"], ["scheme.cfll", "Did you mean 'cfl'"]),
    (["--knob", "scheme.cfl", "--range", "0.5", "0.5"], ["0.5 0.5", "LO must be below HI"]),
    (["--knob", "scheme.cfl", "--range", "0.6", "0.2"], ["LO must be below HI"]),
    (["--knob", "scheme.name", "--range", "0.1", "0.5"], ["scheme.name", "not a number",
                                                          "'wcsph'"]),
    (["--knob", "scheme.cfl", "--range", "0.3", "1.5"], ["--range 0.3 1.5: scheme.cfl = 1.5",
                                                          "less than or equal to 1"]),
    (["--knob", "scheme.cfl", "--range", "0.1", "0.5", "--tol", "0"], ["--tol", "(0, 1)"]),
    (["--knob", "scheme.cfl", "--range", "0.1", "0.5", "--against", "scene.dxx", "0.01"],
     ["scene.dxx", "Did you mean 'dx'"]),
    (["--knob", "scheme.cfl", "--range", "0.1", "0.5", "--against", "scene.dx", "-0.01"],
     ["--against scene.dx -0.01: scene.dx = -0.01", "greater than 0"]),
    (["--knob", "scheme.cfl", "--range", "0.1", "0.5", "--against", "scheme.cfl", "0.2"],
     ["must differ"]),
    (["--knob", "kernel.name", "--range", "0.1", "0.5"], ["kernel.name", "not a number"]),
])
def test_cli_refuses_bad_input_before_running(capsys, tmp_path, argv, words):
    code, err = _cli(capsys, *argv, "-o", str(tmp_path / "m.nc"))
    assert code == 2
    assert err.startswith("sphkit: error: ")
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "m.nc").exists()
    assert not (tmp_path / "m_runs").exists()


def test_integer_knob_is_refused():
    with pytest.raises(ConfigError, match="real-valued"):
        make_spec(EX / "dam_break.toml", "boundary.layers", 2.0, 4.0)


# -- the redraw ----------------------------------------------------------------------------
def test_plot_redraws_the_map_from_the_saved_file(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    spec = MapSpec(raw={}, source="fake.toml", knob="scheme.cfl", lo=0.05, hi=1.0,
                   against="scene.dx", values=(0.02, 0.01, 0.005), tol=0.05,
                   output=tmp_path / "m.nc")
    rows: list[Bracket] = [bisect(threshold_judge(t, []), 0.05, 1.0, 0.05)
                           for t in (0.7, 0.5, 0.3)]
    map_dataset(spec, rows, wall_time=0.0).to_netcdf(spec.output)
    assert main(["plot", str(spec.output), "-d", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr().out
    png = tmp_path / "figs" / "m.png"
    assert png.is_file() and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the table printed is the file's: every row's bracket
    for b in rows:
        assert f"{b.clean:.4g}" in out and f"{b.flagged:.4g}" in out
