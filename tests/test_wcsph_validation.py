"""WCSPH against experiment and exact solutions: dam break (Koshizuka & Oka 1996, Martin &
Moyce 1952), hydrostatic tank (each boundary plugin), Taylor-Green decay."""

import math
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.engine.assembly import compatible
from sphkit.reference import metrics
from sphkit.reference.validation import KO, MM, front_statistics

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
T_END = 3.0  # T = t sqrt(2 g / L)
L = 0.146


def dam_break(examples, tmp_path, dx_fraction=24, **extra):
    t_end = T_END / math.sqrt(2 * 9.81 / L) * 1.04
    over = {"scene.dx": L / dx_fraction, "run.end_time": t_end, "run.output_interval": 0.05,
            "run.progress": False, **extra}
    return sphkit.run(examples / "dam_break.toml", overrides=over,
                      output=tmp_path / f"db{dx_fraction}.nc")


def test_dam_break_front_against_experiments(examples, tmp_path):
    """CI resolution L/24 (1176 fluid particles): r >= 0.99 and NSE >= 0.9 against
    Koshizuka & Oka up to T = 3 (the issue's bar); Martin & Moyce printed alongside."""
    ds = dam_break(examples, tmp_path)
    ko = front_statistics(ds, KO, t_max=T_END)
    mm = front_statistics(ds, MM, t_max=T_END)
    print("\n" + metrics.format_table({"KO 1996": ko, "MM 1952": mm}))
    assert ko["r"] >= 0.99 and ko["NSE"] >= 0.9
    assert mm["r"] >= 0.99 and mm["NSE"] >= 0.9
    # weakly compressible: the density stays within a few percent (Mach ~ 0.1)
    assert float(ds.density_error.max()) < 0.05


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "known: the front's largest change from L/48 to L/96 (0.109 L) exceeds that from L/24 to "
    "L/48 (0.093 L), so these runs do not show the front converging by T = 3; the runs are "
    "unchanged since the validation page was first generated (same statistics to four "
    "digits), so the claim was wrong, not the code changed. docs/validation/wcsph.md."))
def test_dam_break_front_converges(examples, tmp_path):
    """L/24, L/48, L/96: the front converges (the change from L/48 to L/96 is smaller than
    from L/24 to L/48) towards a front ahead of the experiments, so the agreement degrades
    slightly with resolution (docs/validation/wcsph.md): NSE >= 0.85, r >= 0.99."""
    from sphkit.reference.validation import dam_break_front

    fronts = {}
    for fraction in (24, 48, 96):
        ds = dam_break(examples, tmp_path, fraction)
        ko = front_statistics(ds, KO, t_max=T_END)
        print("\n" + metrics.format_table({f"KO L/{fraction}": ko}))
        assert ko["r"] >= 0.99 and ko["NSE"] >= 0.85
        fronts[fraction] = dam_break_front(ds)
    grid = np.linspace(0.0, T_END, 31)
    z = {f: np.interp(grid, *fronts[f]) for f in fronts}
    assert np.abs(z[96] - z[48]).max() < np.abs(z[48] - z[24]).max()


# every registered boundary that meets wcsph's declared requirements in this scene
BOUNDARIES = compatible(sphkit.load_config(EXAMPLES / "hydrostatic_tank.toml"), "boundary")


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_hydrostatic_tank(examples, tmp_path, boundary):
    """After 3 s of settling (alpha = 0.1 damps the acoustic waves) the kernel-averaged
    pressure at five depths, averaged over the last 0.5 s, is within 2% of rho g H of
    rho g (H - y); no fluid particle crosses a wall; the residual speed is below 2% of
    sqrt(2 g H). Per-particle pressure noise (printed): 0.3-0.4 % of rho g H with the
    example's initial_mass = 'density' (docs/validation/wcsph.md; the issue-13 targets,
    0.5 % and 2 % against the compressed Tait column, are tests/test_hydrostatic_tank.py)."""
    over = {"boundary.name": boundary, "scheme.artificial_viscosity": 0.1,
            "run.end_time": 3.0, "run.output_interval": 0.5, "run.probe_interval": 0.05,
            "run.progress": False}
    ds = sphkit.run(examples / "hydrostatic_tank.toml", overrides=over,
                    output=tmp_path / f"tank_{boundary}.nc")
    rho, g, H, W = 1000.0, 9.81, 0.5, 1.0
    scale = rho * g * H
    late = ds.pressure.sel(probe_time=slice(2.5, 3.0)).mean("probe_time").values
    exact = rho * g * (H - ds.pressure_y.values)
    rel = np.abs(late - exact) / scale
    fluid = ds.kind.values == "fluid"
    last = ds.isel(time=-1)
    noise = np.sqrt(np.mean((last.p.values[fluid] - rho * g * (H - last.y.values[fluid])) ** 2))
    print(f"\n{boundary}: probe error / rho g H = {np.round(rel, 4)}, "
          f"particle rms / rho g H = {noise / scale:.4f}, "
          f"final max speed = {float(ds.max_speed[-1]):.4f} m/s")
    assert rel.max() < 0.02
    x, y = ds.x.values[:, fluid], ds.y.values[:, fluid]
    assert x.min() > 0.0 and x.max() < W and y.min() > 0.0
    assert float(ds.max_speed.sel(probe_time=slice(2.5, 3.0)).max()) < 0.02 * math.sqrt(2 * g * H)
    assert noise / scale < 0.1


def taylor_green_rate(examples, tmp_path, dx):
    ds = sphkit.run(examples / "taylor_green.toml",
                    overrides={"scene.dx": dx, "run.progress": False},
                    output=tmp_path / f"tg{dx}.nc")
    t, ke = ds.probe_time.values, ds.kinetic_energy.values
    rate = np.polyfit(t, np.log(ke), 1)[0]
    return rate, ds


def test_taylor_green_decay_rate_quick(examples, tmp_path):
    """Re = 100, 25 x 25 particles, Lind shifting A = 10: the fitted decay rate of the mean
    kinetic energy over t in [0, 1] is within 10% of -16 pi^2 / Re."""
    exact = -16 * math.pi**2 / 100
    rate, ds = taylor_green_rate(examples, tmp_path, 0.04)
    print(f"\nTaylor-Green dx = 0.04: rate {rate:.4f} vs exact {exact:.4f}")
    assert abs(rate / exact - 1) < 0.10
    assert ds.attrs["status"] == "completed"


@pytest.mark.slow
def test_taylor_green_decay_rate_convergence(examples, tmp_path):
    exact = -16 * math.pi**2 / 100
    for dx in (0.02, 0.01):
        rate, _ = taylor_green_rate(examples, tmp_path, dx)
        print(f"\nTaylor-Green dx = {dx}: rate {rate:.4f} vs exact {exact:.4f}")
        assert abs(rate / exact - 1) < 0.10
