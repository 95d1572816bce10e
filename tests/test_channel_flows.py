"""SPH channel flows of the six built-in rheologies against the exact steady profile of each
(sphkit.reference.analytic.channel_flow), and the
Newtonian start-up against the Morris et al. (1997)
and Couette series.

The cases are exactly those of docs/validation/channel_flows.md: this module imports
docs/scripts/channel_flows.py (1 mm slot, rho = 1000 kg/m^3, F = 10 m/s^2, c0 = 0.1 m/s,
cubic spline h = 1.3 dx, run 8 ms from rest). Tolerances are the errors that script
measured (see the tables there) with a margin, so a regression of more than about a quarter
fails. Run with ``-s`` to see the errors; the slow tests need ``-m slow``.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "scripts" / "channel_flows.py"
_spec = importlib.util.spec_from_file_location("channel_flows_script", SCRIPT)
cf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cf)

MODELS = list(cf.CASES)


@pytest.mark.parametrize("name", MODELS)
def test_cases_are_really_non_newtonian(name):
    """The exact profiles differ from the Newtonian parabola of the same flow rate by 9-12 %
    (so an SPH error of a few % tells the rheologies apart), and mu varies >= 3 fold."""
    mu_wall, mu_centre, dev = cf.rheology_range(cf.CASES[name])
    if name == "newtonian":
        assert dev < 1e-6
    else:
        assert dev > 0.09
        assert max(mu_wall, mu_centre) / min(mu_wall, mu_centre) > 3.0


@pytest.mark.parametrize("name", MODELS)
def test_coarse_channel_flow_follows_its_own_rheology(name):
    """10 rows (coarse, 1-2 s per case): measured L2 errors 2.4 % (Newtonian) and 7.8-13.6 %
    (the others; the near-wall shear rate is underestimated at this resolution, see the
    docs). Against the Newtonian solution at the centreline viscosity, which a broken
    viscosity stage would produce, the error would be 40-70 %."""
    r = cf.steady_case(name, 10, 1.3)
    print(f"{name}, 10 rows: L2 error {100 * r['error']:.2f} % after {r['steps']} steps")
    assert r["error"] < (0.035 if name == "newtonian" else 0.17)
    assert abs(r["error"] - r["error_at_0.75T"]) < 0.002  # steady
    if name != "newtonian":
        mu_wall, mu_centre, _ = cf.rheology_range(cf.CASES[name])
        y = np.array(r["y"])
        rest = cf.RHO * cf.FORCE / (2 * mu_centre) * y * (cf.WIDTH - y)
        assert cf.l2(np.array(r["u"]), rest) > 0.3


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_channel_flow_below_5_percent_at_20_rows_and_converging_slow(name):
    """20 rows: below 5 % for every model (measured 0.7-4.6 %); 40 rows: lower still
    (measured 0.2-0.6 %). docs/validation/channel_flows.md has the orders and 80 rows."""
    coarse = cf.steady_case(name, 20, 1.3)
    fine = cf.steady_case(name, 40, 1.3)
    order = math.log(coarse["error"] / fine["error"]) / math.log(2.0)
    print(f"{name}: L2 error {100 * coarse['error']:.2f} % (20 rows), "
          f"{100 * fine['error']:.2f} % (40 rows), observed order {order:.2f}")
    assert coarse["error"] < 0.05
    assert fine["error"] < 0.6 * coarse["error"]
    assert fine["error"] < 0.01


#: L2 error bounds at 20 rows for t nu / L^2 = 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1; measured:
#: poiseuille 1.65, 1.11, 0.70, 0.56, 0.60, 0.70, 0.72 %; couette 2.03, 1.03, 0.46, 0.26,
#: 0.15, 0.05, 0.05 % (the bounds are 1.4x, or 2x for the smallest, of these)
TRANSIENT_BOUNDS = {
    "poiseuille": (0.024, 0.016, 0.010, 0.008, 0.0085, 0.010, 0.010),
    "couette": (0.029, 0.015, 0.0065, 0.0037, 0.0025, 0.001, 0.001),
}


@pytest.mark.parametrize("scene", ["poiseuille", "couette"])
def test_newtonian_start_up_matches_the_series(scene):
    """Start-up from rest, 20 rows: the SPH profile against the Morris et al. (1997) series
    (body-force Poiseuille) or the Couette series (plate at u0 = 1 mm/s) at
    t nu / L^2 = 0.01 ... 1. The earliest times have boundary layers sqrt(nu t) of one or two
    rows, hence the larger errors there."""
    r = cf.transient_case(20, 1.3, scene)
    for tau, err, bound in zip(r["times"], r["errors"], TRANSIENT_BOUNDS[scene], strict=True):
        print(f"{scene} start-up, 20 rows, t nu/L^2 = {tau:.3g}: L2 error {100 * err:.2f} %")
        assert err < bound, f"t nu/L^2 = {tau}: {err:.4f} >= {bound}"


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["poiseuille", "couette"])
def test_newtonian_start_up_converges_slow(scene):
    coarse = cf.transient_case(20, 1.3, scene)
    fine = cf.transient_case(40, 1.3, scene)
    for tau, e0, e1 in zip(coarse["times"], coarse["errors"], fine["errors"], strict=True):
        print(f"{scene}, t nu/L^2 = {tau:.3g}: {100 * e0:.2f} % (20 rows), "
              f"{100 * e1:.2f} % (40 rows)")
        assert e1 < e0


# -- the corrected options (issue 13 target 3): cf.CORRECTED = renormalised strain-rate
# gradient + linear no-slip wall velocity


def test_corrected_start_up_converges_at_second_order():
    """Poiseuille start-up with the CORRECTED (linear) wall velocity, 10 and 20 rows: the
    observed order is >= 1.8 at every t nu / L^2 from 0.02 to 1 (measured 1.90-1.98; with
    Adami's wall velocity 1.73-1.81 at these resolutions). At t nu / L^2 = 0.01 the boundary
    layer is one row thick at 10 rows (measured 1.68), so that time is not asserted."""
    coarse = cf.corrected_transient_case(10, 1.3, "poiseuille")
    fine = cf.corrected_transient_case(20, 1.3, "poiseuille")
    for tau, e0, e1 in zip(coarse["times"], coarse["errors"], fine["errors"], strict=True):
        order = math.log(e0 / e1) / math.log(2.0)
        print(f"t nu/L^2 = {tau:.3g}: {100 * e0:.2f} % (10 rows), {100 * e1:.2f} % (20 rows), "
              f"order {order:.2f}")
        if tau >= 0.015:
            assert order >= 1.8, f"t nu/L^2 = {tau}: order {order:.2f}"


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["poiseuille", "couette"])
def test_corrected_start_up_order_slow(scene):
    """20 -> 40 rows with the linear wall velocity: Poiseuille order >= 1.8 at every time
    (measured 1.88-1.97, Adami's wall 1.53-1.81: the target of issue 13 is met with the
    option, not with the default); Couette errors fall at least 3.2x up to t nu / L^2 = 0.2
    (measured 3.5-4.2x) and its steady linear profile is exact (< 0.01 %, measured 0.003 %
    at 0.5 and 0.000 % at 1 with 40 rows)."""
    coarse = cf.corrected_transient_case(20, 1.3, scene)
    fine = cf.corrected_transient_case(40, 1.3, scene)
    for tau, e0, e1 in zip(coarse["times"], coarse["errors"], fine["errors"], strict=True):
        order = math.log(e0 / e1) / math.log(2.0)
        print(f"{scene}, t nu/L^2 = {tau:.3g}: {100 * e0:.3f} % -> {100 * e1:.3f} %, "
              f"order {order:.2f}")
        if scene == "poiseuille":
            assert order >= 1.8
        elif tau < 0.5:
            assert e0 / e1 > 3.2
        else:
            assert e1 < 1e-4


#: L2 errors measured with cf.CORRECTED at 20 and 40 rows (docs/validation/channel_flows.md)
CORRECTED_40 = {"newtonian": 0.0013, "carreau_yasuda": 0.0087, "cross": 0.0126,
                "bingham": 0.0072, "herschel_bulkley": 0.0141, "power_law": 0.0056}


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_corrected_channel_flow_converges_slow(name):
    """20 -> 40 rows with cf.CORRECTED: the error falls at an observed order >= 1.5 with no
    floor in sight (plain runs: the shear-thinning orders go negative from 40 to 80 rows);
    at 40 rows within 1.25x of the measured error (docs/validation/channel_flows.md)."""
    coarse = cf.corrected_case(name, 20, 1.3)
    fine = cf.corrected_case(name, 40, 1.3)
    order = math.log(coarse["error"] / fine["error"]) / math.log(2.0)
    print(f"{name}, corrected: {100 * coarse['error']:.2f} % (20 rows), "
          f"{100 * fine['error']:.2f} % (40 rows), order {order:.2f}")
    assert order >= 1.5
    assert fine["error"] < 1.25 * CORRECTED_40[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", [
    pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=(
        "issue 13 target 3 not met: 0.51 % at 80 rows, measured (the error rises late in "
        "the run, cause not diagnosed)"))) if m == "carreau_yasuda" else m for m in MODELS])
def test_corrected_channel_flow_target_at_80_rows_slow(name):
    """Issue 13 target 3: the steady L2 error <= 0.3 % at 80 rows for every rheology, with
    cf.CORRECTED. NOT MET: Carreau-Yasuda measured 0.51 % (its error passes 0.23 % at 5 ms,
    then rises late in the run; docs/validation/channel_flows.md); the other models were
    not run at 80 rows (a case is 10-30 min)."""
    r = cf.corrected_case(name, 80, 1.3)
    print(f"{name}, corrected, 80 rows: {100 * r['error']:.3f} %")
    assert r["error"] <= 0.003


@pytest.mark.slow
def test_start_up_order_40_80_with_viscous_normalisation_slow():
    """40 -> 80 rows, Poiseuille start-up, linear wall velocity and the scheme's
    viscous_normalisation: order >= 1.9 at every t nu / L^2 (measured 1.99-2.01). Without
    the normalisation the order falls to 1.56 at t nu / L^2 >= 0.5, where the 80-row error
    (0.044 %) nears the viscous term's lattice bias (Laplacian factor 0.99984 at
    h = 1.3 dx)."""
    runs = [cf.transient_case(n, 1.3, "poiseuille", boundary=cf.CORRECTED["boundary"],
                              scheme={"viscous_normalisation": True}) for n in (40, 80)]
    for tau, e0, e1 in zip(runs[0]["times"], runs[0]["errors"], runs[1]["errors"],
                           strict=True):
        order = math.log(e0 / e1) / math.log(2.0)
        print(f"t nu/L^2 = {tau:.3g}: {100 * e0:.3f} % -> {100 * e1:.3f} %, order {order:.2f}")
        assert order >= 1.9
