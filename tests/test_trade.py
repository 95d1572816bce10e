"""The speed/accuracy trade: Richardson extrapolation and the observed order on sequences with
a known order, Pareto marking on a hand-checkable table, bounds and their errors, the answer
line, the named exact references against the closed forms of sphkit.reference.analytic, bad
[trade] input refused before anything runs, and one small end-to-end study whose saved file
``sphkit plot`` redraws with the same answer line."""

import contextlib
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from sphkit.api.errors import ConfigError
from sphkit.cli import main
from sphkit.engine.config import load_config
from sphkit.reference import analytic
from sphkit.study.exact import SOLUTIONS
from sphkit.study.merge import open_study, open_trade
from sphkit.study.quantities import Bound, parse_bounds
from sphkit.study.scoring import score_case
from sphkit.study.spec import Reference, study_from_dict
from sphkit.study.trade import (
    answer_line,
    evaluate_saved,
    observed_order,
    pareto_front,
    richardson,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


# -- Richardson extrapolation ---------------------------------------------------------------
@pytest.mark.parametrize("p", [1.0, 2.0, 3.5])
def test_richardson_recovers_a_known_order_and_the_limit(p):
    h = np.array([0.4, 0.2, 0.1, 0.05])  # constant ratio 2; q - q* well above round-off
    q = 0.7 + 3.0 * h**p                     # q(h) = q* + C h^p exactly
    conv = richardson(h, q)
    assert conv.order == pytest.approx(p, rel=1e-12)
    assert all(o == pytest.approx(p, rel=1e-10) for o in conv.orders)
    assert conv.extrapolated == pytest.approx(0.7, rel=1e-12, abs=1e-13)
    assert conv.asymptotic and conv.warning is None
    # the error estimate per case is the true relative error of q, since q* is recovered
    np.testing.assert_allclose(conv.errors(), 3.0 * np.sort(h) ** p / 0.7, rtol=1e-9)


def test_observed_order_with_unequal_refinement_ratios():
    h = np.array([0.01, 0.015, 0.025])       # ratios 1.5 and 1.67: Celik's iteration
    q = 2.0 - 5.0 * h**2
    assert observed_order(h, q) == pytest.approx(2.0, rel=1e-12)
    assert richardson(h, q).extrapolated == pytest.approx(2.0, rel=1e-12)
    # ratios 1.25 and 2 with p = 1.7: a fixed-point iteration of the same equation diverges
    h = np.array([1e-4, 1.25e-4, 2.5e-4])
    assert observed_order(h, 1e-3 + 2.0 * h**1.7) == pytest.approx(1.7, rel=1e-10)


def test_noise_puts_the_sequence_outside_the_asymptotic_range():
    h = 0.1 / 2.0 ** np.arange(5)
    noise = np.array([0.0, 3e-3, -3e-3, 2e-3, -2e-3])  # 0.3 % noise on an h^2 error
    conv = richardson(h, 1.0 + 0.5 * h**2 + noise * 0.5 * h[0]**2)
    assert not conv.asymptotic
    assert "outside the asymptotic range" in conv.warning


def test_oscillating_convergence_is_flagged():
    conv = richardson([0.01, 0.02, 0.04], [1.0, 1.1, 0.95])
    assert "not monotone convergence" in conv.warning


def test_richardson_needs_three_resolutions():
    with pytest.raises(ValueError, match="at least three distinct resolutions"):
        richardson([0.02, 0.01], [1.0, 1.1])
    with pytest.raises(ValueError, match="at least three"):
        richardson([0.04, 0.02, 0.01], [1.0, np.nan, 1.2])  # a failed case leaves two


# -- Pareto front ----------------------------------------------------------------------------
def test_pareto_marking_on_a_hand_checked_table():
    #            A     B     C     D     E       F     G
    error = [0.10, 0.05, 0.08, 0.05, np.nan, 0.10, 0.01]
    cost = [1.0, 2.0, 3.0, 2.0, 0.5, 1.5, 10.0]
    # A cheapest with data; B and D tie (neither dominates the other); C is beaten by B in
    # both; F costs more than A for the same error; G the most accurate; E has no error
    np.testing.assert_array_equal(pareto_front(error, cost), [1, 1, 0, 1, -1, 0, 1])


# -- bounds ----------------------------------------------------------------------------------
KNOWN = ["front eL2", "front RMSE", "density_error", "step_time", "wall_time"]


def test_bounds_on_several_quantities_at_once():
    b = parse_bounds("front eL2 < 0.03 and density error <= 2 %", KNOWN)
    assert b == [Bound("front eL2", "<", 0.03, "front eL2 < 0.03"),
                 Bound("density_error", "<=", 0.02, "density_error <= 0.02")]
    assert parse_bounds(["step_time < 10", "front  RMSE>=1e-3"], KNOWN)[1].value == 1e-3
    assert b[0].holds(0.029) and not b[0].holds(0.03) and not b[0].holds(math.nan)
    assert b[1].holds(0.02) and b[1].excess(0.03) == pytest.approx(0.5)


@pytest.mark.parametrize("text, message", [
    ("front eL3 < 0.03", r"unknown quantity 'front eL3'\. Did you mean 'front eL2'\?"),
    ("front eL2 < 0.03 and densty_error < 0.02",
     r"unknown quantity 'densty_error'\. Did you mean 'density_error'\?"),
    ("front eL2 ~ 0.03", r"cannot read 'front eL2 ~ 0.03': write '<quantity> < <number>'"),
    ("front eL2 < small", r"cannot read"),
])
def test_bound_errors_name_the_clause_and_what_is_allowed(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_bounds(text, KNOWN)


# -- the answer line -------------------------------------------------------------------------
CASES = ["a", "b", "c", "d"]
VALUES = {"front eL2": np.array([0.05, 0.02, 0.01, np.nan]),
          "density_error": np.array([0.01, 0.03, 0.015, 0.0]),
          "step_time": np.array([1.0, 2.0, 4.0, 0.5])}


def test_the_answer_is_the_cheapest_case_meeting_every_bound():
    bounds = parse_bounds("front eL2 < 0.03 and density_error < 0.02", list(VALUES))
    line = answer_line(CASES, VALUES, bounds, "step_time")
    # b is cheaper but fails the density bound; d has no front error (a failed run)
    assert line == ("answer: c is the cheapest case meeting front eL2 < 0.03 and "
                    "density_error < 0.02: step_time = 4 s (front eL2 = 0.01, "
                    "density_error = 0.015)")


def test_no_case_meets_the_bounds_and_the_nearest_miss_is_named():
    bounds = parse_bounds("front eL2 < 0.015 and density_error < 0.012", list(VALUES))
    line = answer_line(CASES, VALUES, bounds, "step_time")
    # excesses: a 233 %, b 150 %, c 25 % (density 0.015 over 0.012): c is the nearest miss
    assert line.startswith("answer: no case meets front eL2 < 0.015 and density_error < 0.012;"
                           " nearest miss: c (step_time = 4 s): ")
    assert "density_error = 0.015 (25% past < 0.012)" in line


# -- exact references ------------------------------------------------------------------------
def _fake_study(cfg, probe_time, probes):
    """A one-case study dataset holding ``probes`` (name -> (values, point y or None))."""
    data, coords = {}, {"case": ["c"], "probe_time": probe_time}
    for name, (vals, y) in probes.items():
        if y is None:
            data[name] = (("case", "probe_time"), vals[None])
        else:
            data[name] = (("case", "probe_time", f"{name}_point"), vals[None])
            coords[f"{name}_x"] = (f"{name}_point", np.zeros_like(y))
            coords[f"{name}_y"] = (f"{name}_point", y)
    data["config"] = ("case", [json.dumps(cfg.to_dict(), default=str)])
    ds = xr.Dataset(data, coords=coords)
    ds.attrs["study"] = json.dumps({"base": str(EXAMPLES / "x.toml")})
    return ds


def _score(ds, exact, probe, time=None):
    ref = Reference(kind="exact", label="x", probe=probe, time=time, exact=exact)
    return score_case(ds, 0, ref)[0]


def test_taylor_green_exact_energy_is_the_closed_form():
    cfg = load_config(EXAMPLES / "taylor_green.toml",
                      {"scene.velocity": 2.0, "scene.length": 0.5})
    t = np.linspace(0.0, 0.3, 31)
    nu = 0.01 / 1.0
    exact = 0.25 * 2.0**2 * np.exp(-16 * math.pi**2 * nu * t / 0.5**2)
    np.testing.assert_allclose(SOLUTIONS["taylor_green_kinetic_energy"].evaluate(cfg, t, None),
                               exact, rtol=1e-13)
    # with U = L = 1 it is analytic.taylor_green_kinetic_energy itself
    unit = load_config(EXAMPLES / "taylor_green.toml")
    np.testing.assert_allclose(SOLUTIONS["taylor_green_kinetic_energy"].evaluate(unit, t, None),
                               analytic.taylor_green_kinetic_energy(t, 100.0), rtol=1e-13)
    # a series 1 % above the exact one scores eL2 = 0.01
    ds = _fake_study(cfg, t, {"kinetic_energy": (1.01 * exact, None)})
    assert _score(ds, "taylor_green_kinetic_energy", "kinetic_energy")["eL2"] == \
        pytest.approx(0.01, rel=1e-10)


def test_poiseuille_centreline_against_the_start_up_series():
    cfg = load_config(EXAMPLES / "poiseuille.toml")
    F, nu, L = 10.0, 1e-3, 1e-3
    t = np.linspace(0.0, 6e-3, 13)
    got = SOLUTIONS["poiseuille_centreline"].evaluate(cfg, t, None)
    ref = [analytic.poiseuille_newtonian_transient(np.array([L / 2]), tk, F, nu, L)[0]
           for tk in t]
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-16)
    assert got[-1] == pytest.approx(F * L**2 / (8 * nu), rel=1e-6)  # steady by 6 L^2 / nu
    # a profile that is the exact one at 20 bin centres: the centre line (a bin edge) is
    # interpolated between the two middle bins, an error of at most (dx / L)^2 = 1/400
    y = (np.arange(20) + 0.5) * L / 20
    prof = np.array([analytic.poiseuille_newtonian_transient(y, tk, F, nu, L) for tk in t])
    ds = _fake_study(cfg, t, {"velocity_profile": (prof, y)})
    e = _score(ds, "poiseuille_centreline", "velocity_profile")["eL2"]
    assert 0 < e <= (1 / 20) ** 2


def test_couette_centreline_hydrostatic_and_channel_profiles():
    cfg = load_config(EXAMPLES / "couette.toml")
    t = np.array([0.0, 1e-4, 1e-3])
    got = SOLUTIONS["couette_centreline"].evaluate(cfg, t, None)
    ref = [analytic.couette_newtonian_transient(np.array([5e-4]), tk, 1e-3, 1e-3, 1e-3)[0]
           for tk in t]
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-18)
    y = np.linspace(0.0, 1e-3, 11)
    np.testing.assert_allclose(SOLUTIONS["channel_profile"].evaluate(cfg, t, y), y, rtol=1e-13)

    tank = load_config(EXAMPLES / "hydrostatic_tank.toml")
    yp = np.linspace(0.05, 0.45, 5)
    np.testing.assert_allclose(SOLUTIONS["hydrostatic_pressure"].evaluate(tank, t, yp),
                               1000.0 * 9.81 * (0.5 - yp), rtol=1e-13)
    ds = _fake_study(tank, t, {"pressure": (np.tile(1000 * 9.81 * (0.5 - yp), (3, 1)), yp)})
    assert _score(ds, "hydrostatic_pressure", "pressure")["eL2"] == pytest.approx(0, abs=1e-14)

    pois = load_config(EXAMPLES / "poiseuille.toml")
    yc = np.linspace(0.0, 1e-3, 21)  # Newtonian: the parabola F y (L - y) / (2 nu)
    np.testing.assert_allclose(SOLUTIONS["channel_profile"].evaluate(pois, t, yc),
                               10.0 * yc * (1e-3 - yc) / 2e-3, rtol=1e-7, atol=1e-12)


def test_bingham_plug_is_the_ideal_bingham_profile():
    cfg = load_config(EXAMPLES / "poiseuille.toml", {
        "materials.fluid.rheology": {"model": "bingham", "mu_p": 1.0, "tau_y": 1.0, "m": 1e3}})
    G, h, tau_y, mu_p = 1000.0 * 10.0, 5e-4, 1.0, 1.0
    y = np.array([0.0, 5e-4, 5e-4 + 0.5 * tau_y / G, 1e-3])  # wall, centre, in the plug, wall
    u = SOLUTIONS["bingham_plug"].evaluate(cfg, np.array([0.0]), y)
    plug = (G * h - tau_y) ** 2 / (2 * mu_p * G)
    np.testing.assert_allclose(u, [0.0, plug, plug, 0.0], rtol=1e-13, atol=1e-18)


# -- bad [trade] input is refused before anything runs ---------------------------------------
def _tg_study(tmp_path, extra, dx=(0.1, 0.0625, 0.05), reference=True):
    text = f"""
base = "{(EXAMPLES / 'taylor_green.toml').as_posix()}"
processes = 0
[overrides]
"run.end_time" = 0.02
"run.output_interval" = 0.01
"run.probe_interval" = 0.005
[vary]
"scene.dx" = {list(dx)}
"""
    if reference:
        text += ('[[reference]]\nexact = "taylor_green_kinetic_energy"\n'
                 'probe = "kinetic_energy"\nlabel = "energy"\n')
    p = tmp_path / "tg.toml"
    p.write_text(text + extra)
    return p


@pytest.mark.parametrize("extra, message", [
    ('[trade]\nbounds = "energy eL2 < 0.1 and speed_error < 0.02"\n',
     r"trade.bounds \('speed_error < 0.02'\): unknown quantity 'speed_error'"),
    ('[trade]\nerror = "energy NSE"\n', r"trade.error = 'energy NSE': larger is better"),
    ('[trade.convergence]\nprobe = "kinetic_energy"\nby = "scene.length"\n',
     r"trade.convergence.by = 'scene.length': not a varied key"),
    ('[trade.convergence]\nprobe = "max_sped"\n',
     r"trade.convergence.probe = 'max_sped': not a probe of every case\. Did you mean "
     r"'max_speed'\?"),
])
def test_bad_trade_input_is_a_clear_error(tmp_path, extra, message):
    from sphkit.study.spec import load_study

    with pytest.raises(ConfigError, match=message):
        load_study(_tg_study(tmp_path, extra))
    assert not (tmp_path / "tg_cases").exists()


def test_an_order_needs_three_resolutions_per_group(tmp_path):
    from sphkit.study.spec import load_study

    p = _tg_study(tmp_path, '[trade.convergence]\nprobe = "kinetic_energy"\n', dx=(0.1, 0.05))
    with pytest.raises(ConfigError, match=r"an observed order needs at least three "
                                          r"resolutions \(scene.dx\) per group; all cases "
                                          r"has 2: 0.05, 0.1"):
        load_study(p)


def test_an_exact_reference_for_a_scene_that_has_none_is_refused():
    base = (EXAMPLES / "dam_break.toml").as_posix()
    raw = {"base": base, "vary": {"scene.dx": [0.02, 0.03]},
           "reference": {"exact": "taylor_green_kinetic_energy", "probe": "kinetic_energy"}}
    with pytest.raises(ConfigError, match=r"exact = 'taylor_green_kinetic_energy' \(every case"
                                          r"\): taylor_green_kinetic_energy is the exact "
                                          r"solution of scene 'taylor_green', not of scene "
                                          r"'dam_break'"):
        study_from_dict(raw)
    raw["reference"] = {"exact": "taylor_green_energy"}
    with pytest.raises(ConfigError, match=r"unknown exact solution\. Did you mean "
                                          r"'taylor_green_kinetic_energy'\?"):
        study_from_dict(raw)
    raw = {"base": (EXAMPLES / "poiseuille_carreau.toml").as_posix(),
           "vary": {"scheme.sound_speed": [0.1, 0.2]},
           "reference": {"exact": "poiseuille_centreline"}}
    with pytest.raises(ConfigError, match=r"poiseuille_centreline is exact for a Newtonian "
                                          r"fluid"):
        study_from_dict(raw)


# -- end to end ---------------------------------------------------------------------------------
def test_a_small_trade_study_runs_and_sphkit_plot_redraws_it(tmp_path):
    pytest.importorskip("matplotlib")
    extra = """
[trade]
bounds = "energy eL2 < 0.05 and density_error < 5 %"
[trade.convergence]
probe = "kinetic_energy"
[plot]
enabled = false
"""
    path = _tg_study(tmp_path, extra)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["compare", str(path), "-o", str(tmp_path / "tg.nc")]) == 0
    log = out.getvalue()
    ds = open_study(tmp_path / "tg.nc")
    # the console line and the dataset show the same wall time for every case
    for i, case in enumerate(ds["case"].values):
        line = next(ln for ln in log.splitlines() if f"] {case}: completed" in ln)
        assert re.search(r"in ([0-9.]+) s", line)[1] == f"{ds['wall_time'].values[i]:.1f}"
    for k in ("step_time", "compile_time", "peak_memory", "particle_steps_per_second"):
        assert np.isfinite(ds[k].values).all() and (ds[k].values >= 0).all(), k
    assert (ds["step_time"].values <= ds["wall_time"].values + 1e-9).all()
    csv = (tmp_path / "tg_metrics.csv").read_text().splitlines()[0].split(",")
    assert {"wall_time", "step_time", "compile_time", "steps", "particle_steps_per_second",
            "peak_memory"} <= set(csv)

    tr = open_trade(tmp_path / "tg.nc")
    answer = tr.attrs["answer"]
    assert answer in log and answer.startswith("answer: ")
    ev = evaluate_saved(tr)
    assert set(ev["pareto"].tolist()) <= {0, 1} and (ev["pareto"] == 1).any()
    # the cheapest case on the front is never dominated, and the answer meets both bounds
    assert ev["pareto"][int(np.nanargmin(ev["cost"]))] == 1
    if "is the cheapest case meeting" in answer:
        i = list(ev["cases"]).index(answer.split()[1])
        assert ev["meets"][i] == 1
    assert "richardson_error" in list(tr["quantity"].values)
    conv = json.loads(tr.attrs["convergence"])
    assert conv[0]["cases"] == list(ds["case"].values)

    # sphkit plot redraws the Pareto plot and reprints the answer line from the file alone
    (tmp_path / "tg_cases").rename(tmp_path / "moved_cases")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["plot", str(tmp_path / "tg.nc"), "-d", str(tmp_path / "redraw")]) == 0
    assert answer in out.getvalue().splitlines()
    assert (tmp_path / "redraw" / "tg_pareto.png").stat().st_size > 0


def test_the_docs_show_the_trade_example_verbatim():
    docs = (EXAMPLES.parent / "docs" / "studies.md").read_text()
    assert "## The speed/accuracy trade" in docs
    assert (EXAMPLES / "trade_taylor_green.toml").read_text() in docs
