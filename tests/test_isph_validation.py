"""isph_three_step against experiment and exact solutions: the dam break (Koshizuka & Oka
1996, Martin & Moyce 1952) with the statistics of the reference paper's Table 4, the
hydrostatic tank of Carreau-Yasuda fluid (its Table 6), and Newtonian transient Poiseuille
flow against the Morris et al. (1997) series. Each long run has a quick CI variant."""

import math

import numpy as np
import pytest

import sphkit
from sphkit.reference.analytic import poiseuille_newtonian_transient
from sphkit.reference.validation import KO, MM, front_statistics

T_END = 3.0  # T = t sqrt(2 g / L): before the surge reaches the far wall (T ~ 3.3)
L = 0.146
TABLE4 = ("r", "MAE", "RMSE", "NSE", "NRMSE")


def dam_break(examples, tmp_path, dx_fraction, **extra):
    t_end = T_END / math.sqrt(2 * 9.81 / L) * 1.04
    over = {"scene.dx": L / dx_fraction, "run.end_time": t_end, "run.output_interval": 0.01,
            "run.progress": False, **extra}
    return sphkit.run(examples / "dam_break_isph.toml", overrides=over,
                      output=tmp_path / f"isph_db{dx_fraction}.nc")


def table4(ds):
    rows = {}
    for label, ref in (("Koshizuka & Oka 1996", KO), ("Martin & Moyce 1952", MM)):
        rows[label] = front_statistics(ds, ref, t_max=T_END)
    width = max(len(k) for k in rows)
    lines = [f"{'reference':<{width}}  " + "  ".join(f"{k:>7}" for k in TABLE4)]
    lines += [f"{k:<{width}}  " + "  ".join(f"{v[s]:7.4f}" for s in TABLE4)
              for k, v in rows.items()]
    return rows, "\n".join(lines)


def test_dam_break_quick(examples, tmp_path):
    """CI resolution L/24 (1176 fluid particles) to T = 3: r >= 0.99 and NSE >= 0.9 against
    both experiments; density error (continuity density, Shepard re-initialised every step)
    below the issue's 1% in every frame (0.59-0.72% measured with the probe-capped steps,
    0.65% since probe samples no longer shorten a step: the largest frame moves with
    rounding-level changes such as the particle order; the slow test holds L/40 to it)."""
    ds = dam_break(examples, tmp_path, 24)
    rows, text = table4(ds)
    print("\nISPH dam break, dx = L/24, T <= 3\n" + text)
    print(f"max density error {float(ds.density_error.max()):.4f}, "
          f"mean dt {ds.attrs['mean_dt']:.3g} s over {ds.attrs['steps']} steps")
    for stats in rows.values():
        assert stats["r"] >= 0.99 and stats["NSE"] >= 0.9
    assert float(ds.density_error.max()) < 0.01
    assert float(ds.ppe_residual_max.max()) <= 1e-4 * (1 + 1e-6)


@pytest.mark.slow
def test_dam_break_table4_and_density_error(examples, tmp_path):
    """L/40 (3300 fluid particles) to T = 3: the five statistics of the paper's Table 4
    against both experiments, r >= 0.99, NSE >= 0.9, and max |rho - rho_0| / rho_0 < 1% in
    every output frame."""
    ds = dam_break(examples, tmp_path, 40)
    rows, text = table4(ds)
    print("\nISPH dam break, dx = L/40, T <= 3\n" + text)
    err = ds.density_error.values[1:]
    print(f"density error per frame: max {err.max():.4f}, mean {err.mean():.4f}")
    for stats in rows.values():
        assert stats["r"] >= 0.99 and stats["NSE"] >= 0.9
    assert err.max() < 0.01


# -- hydrostatic tank of Carreau-Yasuda fluid (the paper's Table 6) ---------------------------
RHO, G, H = 800.0, 9.81, 0.5


def tank(examples, tmp_path, end_time, **extra):
    """The paper's tank (2 m x 0.5 m, dx = 0.018 m, h = 1.5 dx, 3 wall rows, P = 0 at the
    start) with eq. 45's adaptive time step (the paper's fixed 1e-5 s is 100 times below the
    stability limit alpha h^2 rho / mu_0 = 1.1e-3 s and would need 10^6 steps for 10 s)."""
    over = {"run.end_time": end_time, "run.dt": None, "run.output_interval": end_time / 4,
            "run.probe_interval": end_time / 40, "run.progress": False, **extra}
    return sphkit.run(examples / "hydrostatic_tank_carreau.toml", overrides=over,
                      output=tmp_path / "isph_tank.nc")


def tank_pressure_statistics(ds):
    """Relative error of p against rho g (H - y) (rms and max over fluid, in units of
    rho g H) and the noise: std of p - (a + b y) fitted by least squares, in Pa."""
    fluid = ds.kind.values == "fluid"
    y = ds.y.values[-1][fluid]
    p = ds.p.values[-1][fluid]
    e = p - RHO * G * (H - y)
    A = np.column_stack([np.ones_like(y), y])
    fit = np.linalg.lstsq(A, p, rcond=None)[0]
    return {"rms": float(np.sqrt(np.mean(e**2)) / (RHO * G * H)),
            "max": float(np.abs(e).max() / (RHO * G * H)),
            "slope": float(-fit[1] / (RHO * G)),
            "noise_pa": float(np.std(p - A @ fit))}


#: bound on the spurious speed in the first second, after the start-up (m/s): a pressure
#: error dp over a particle spacing drives a Stokes flow u ~ dp dx / mu_0 in this fluid; with
#: the measured pressure noise (< 10 Pa) that is < 1.3e-3 m/s, and the bound allows 1.5x that
SPEED_AT_REST = 2.0e-3
#: bound over the paper's 10 s: 1% of the fluid's own velocity scale sqrt(g H) = 2.2 m/s. A
#: slow mode grows from t ~ 3 s (0.016 m/s at most, measured, then decaying); see
#: docs/schemes/isph.md, "Known limits"
SPEED_RUN = 0.01 * math.sqrt(9.81 * 0.5)
#: over the first steps from P = 0 (the fluid falls freely until the first Poisson solve:
#: u ~ g dt_1 = 0.011 m/s at most)
SPEED_START = 1.5e-2


def check_tank(ds, settle, speed_bound, rms=0.02, noise=0.005):
    stats = tank_pressure_statistics(ds)
    t = ds.probe_time.values
    speed = ds.max_speed.values
    print(f"\npressure vs rho g (H - y): rms {stats['rms']:.4f}, max {stats['max']:.4f} of "
          f"rho g H; fitted slope {stats['slope']:.4f} rho g; noise {stats['noise_pa']:.1f} Pa "
          f"({stats['noise_pa'] / (RHO * G * H):.2e} rho g H); max speed {speed.max():.2e} "
          f"m/s, after {settle} s {speed[t >= settle].max():.2e} m/s")
    assert stats["rms"] < rms  # 1.4% at 1 s: the top row at p = 0 sits dx/2 below H
    assert abs(stats["slope"] - 1.0) < 0.02
    assert stats["noise_pa"] < noise * RHO * G * H
    assert speed.max() < max(SPEED_START, speed_bound)
    assert speed[t >= settle].max() < speed_bound
    # probes on the centreline at five depths: within one particle spacing of head (the top
    # row, where p = 0 is imposed, sits dx/2 below the surface y = H)
    centre = ds.pressure.values[-1]
    np.testing.assert_allclose(centre, RHO * G * (H - ds.pressure_y.values), rtol=0,
                               atol=RHO * G * 0.018)


def test_carreau_tank_quick(examples, tmp_path):
    """0.6 s of the tank: the pressure is hydrostatic (rms error < 2% of rho g H, slope
    within 2%) and smooth (noise < 0.5% of rho g H), the fluid at rest (< 2e-3 m/s)."""
    check_tank(tank(examples, tmp_path, 0.6), settle=0.3, speed_bound=SPEED_AT_REST)


@pytest.mark.slow
def test_carreau_tank_ten_seconds(examples, tmp_path):
    """The paper's 10 s: the pressure stays hydrostatic and smooth and the spurious speed
    below 1% of sqrt(g H) over the whole run."""
    check_tank(tank(examples, tmp_path, 10.0), settle=0.3, speed_bound=SPEED_RUN, rms=0.025)


# -- Newtonian transient Poiseuille flow (Morris et al. 1997) ---------------------------------
def poiseuille(examples, tmp_path, dx, end_time):
    over = {"scheme": {"name": "isph_three_step"}, "scene.dx": dx, "run.end_time": end_time,
            "run.progress": False}
    return sphkit.run(examples / "poiseuille.toml", overrides=over,
                      output=tmp_path / "isph_poiseuille.nc")


def poiseuille_errors(ds, times):
    F, nu, width = 10.0, 1.0e-3, 1.0e-3
    y = ds.velocity_profile_y.values
    t = ds.probe_time.values
    out = {}
    for when in times:
        k = int(np.argmin(np.abs(t - when)))
        exact = poiseuille_newtonian_transient(y, float(t[k]), F, nu, width)
        out[float(t[k])] = float(np.abs(ds.velocity_profile.values[k] - exact).max()
                                 / (F * width**2 / (8 * nu)))
    return out


def test_poiseuille_quick(examples, tmp_path):
    """10 rows across the channel, to 2 viscous times: the start-up follows the Morris series
    to 2.5% of the steady centreline speed (1.9% measured; the error is the discretisation's,
    0.6% with the example's 20 rows, see the slow test). The closed channel has no free
    surface: the pressure level is held at the mean of the last step."""
    ds = poiseuille(examples, tmp_path, 1.0e-4, 2.0e-3)
    errs = poiseuille_errors(ds, (2e-4, 5e-4, 1e-3, 2e-3))
    print("\nmax |u - u_Morris| / u_max:", {f"{k:.1e}": f"{v:.4f}" for k, v in errs.items()})
    assert max(errs.values()) < 0.025


@pytest.mark.slow
def test_poiseuille_example_resolution(examples, tmp_path):
    """The example's 20 rows to 6 viscous times: within 1% at every time."""
    ds = poiseuille(examples, tmp_path, 5.0e-5, 6.0e-3)
    errs = poiseuille_errors(ds, (2e-4, 5e-4, 1e-3, 2e-3, 4e-3, 6e-3))
    print("\nmax |u - u_Morris| / u_max:", {f"{k:.1e}": f"{v:.4f}" for k, v in errs.items()})
    assert max(errs.values()) < 0.01


def test_dam_break_quick_with_the_papers_walls(examples, tmp_path):
    """wall_pressure = 'ppe' (edge particles in the PPE, dummies copying them) at L/24: the
    same bars against both experiments."""
    ds = dam_break(examples, tmp_path, 24, **{"scheme.wall_pressure": "ppe"})
    rows, text = table4(ds)
    print("\nISPH dam break, paper's edge/dummy walls, dx = L/24, T <= 3\n" + text)
    for stats in rows.values():
        assert stats["r"] >= 0.99 and stats["NSE"] >= 0.9
    assert float(ds.density_error.max()) < 0.015
