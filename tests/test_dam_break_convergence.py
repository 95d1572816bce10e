"""Dam-break self-convergence, issue 13 target 2 (docs/validation/dam_break_convergence.md):
the largest difference between successive resolutions L/24, L/48, L/96 of the surge front
and of the filtered pressure on the downstream wall at 0.2 H shrinks by >= 1.5x per
halving, with both schemes' examples. The runs are those of
docs/scripts/dam_break_convergence.py (to 0.4 s, a point probe at (4L, 0.2H) on the wall)."""

import math

import numpy as np
import pytest

import sphkit
from sphkit.reference import dam_break as db

L, H, TANK = 0.146, 0.292, 0.584  # m: the examples' column width and height, tank length
END = 0.40  # s: T = 4.64, past the impact on the downstream wall (T ~ 2.6)
EXAMPLE = {"wcsph": "dam_break.toml", "isph_three_step": "dam_break_isph.toml"}
P_WALL = {"name": "p_wall", "type": "point", "points": [[TANK, 0.2 * H]],
          "include_walls": True}
TARGET = 1.5  # each halving shrinks the largest difference by at least this


def dam_break(examples, path, scheme, n, end=END):
    """One run of the scheme's example at dx = L/n to ``end`` s, frames every 0.01 s and
    probes every 0.0025 s (the page's settings); its :func:`db.statistics`."""
    over = {"scene.dx": L / n, "run.end_time": end, "run.output_interval": 0.01,
            "run.probe_interval": 0.0025, "run.progress": False, "probes": [P_WALL]}
    ds = sphkit.run(examples / EXAMPLE[scheme], overrides=over,
                    output=path / f"{scheme}_{n}.nc")
    return db.statistics(ds)


def test_mass_front_is_steadier_than_the_furthest_particle(examples, tmp_path):
    """wcsph at L/12 and L/24 to T = 1 (the collapse before the tip thins): the mass-quantile
    front of the two runs agrees to 0.01 L (measured 0.0054) while the furthest-particle
    front differs by 0.05 L (measured 0.050, a particle spacing at L/24 is 0.042 L), and the
    mass front starts at 0.99 L at both resolutions."""
    end = 1.0 / math.sqrt(2 * 9.81 / L)
    s = {n: dam_break(examples, tmp_path, "wcsph", n, end) for n in (12, 24)}
    mass = db.successive_differences({n: (s[n]["T_frame"], s[n]["front_mass"]) for n in s},
                                     (0.0, 1.0))[0]["max"]
    tip = db.successive_differences({n: (s[n]["T"], s[n]["front"]) for n in s},
                                    (0.0, 1.0))[0]["max"]
    print(f"\nL/12 - L/24 over T <= 1: mass front {mass:.4f}, furthest particle {tip:.4f}")
    assert mass < 0.01
    assert tip > 4 * mass
    for n in s:
        assert s[n]["front_mass"][0] == pytest.approx(1 - db.MASS_FRACTION, abs=1e-9)


@pytest.fixture(scope="module")
def three_resolutions(examples, tmp_path_factory):
    """Both schemes at L/24, L/48, L/96 (run once for the module's slow tests)."""
    cache = {}

    def get(scheme):
        if scheme not in cache:
            path = tmp_path_factory.mktemp(scheme)
            cache[scheme] = {n: dam_break(examples, path, scheme, n) for n in (24, 48, 96)}
        return cache[scheme]
    return get


def convergence(runs, key, window):
    t_key = "T_frame" if key == "front_mass" else "T"
    d = db.successive_differences({n: (np.asarray(r[t_key]), np.asarray(r[key]))
                                   for n, r in runs.items()}, window)
    print(f"\n{key} over T {window}: " + ", ".join(
        f"L/{e['pair'][0]}-L/{e['pair'][1]} {e['max']:.4f} at T = {e['at']:.2f}" for e in d)
        + f"; ratio {db.ratios(d)[0]:.2f}")
    return db.ratios(d)[0]


@pytest.mark.slow
def test_wcsph_wall_pressure_converges(three_resolutions):
    """The wall pressure at (4L, 0.2H), running mean over 0.2 in T, over T = 2-4.5: the
    largest difference halves with each halving of dx (measured 0.337 then 0.165 rho0 g H,
    ratio 2.04)."""
    assert convergence(three_resolutions("wcsph"), "p_wall_mean", (2.0, 4.5)) >= TARGET


@pytest.mark.slow
def test_wcsph_front_converges_before_the_tip_thins(three_resolutions):
    """The furthest-particle front up to T = 2: 0.062 then 0.035 L, ratio 1.79."""
    assert convergence(three_resolutions("wcsph"), "front", (0.0, 2.0)) >= TARGET


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured (docs/validation/dam_break_convergence.md): up to T = 3 the wcsph example's "
    "furthest-particle front changes by 0.093 L from L/24 to L/48 and 0.109 L from L/48 to "
    "L/96 (ratio 0.85), the 1 % mass-quantile front by 0.0745 and 0.0762 (0.98): the "
    "largest differences sit at T = 3, the fronts speed up with refinement between T = 2 "
    "and the impact"))
@pytest.mark.parametrize("key", ["front", "front_mass"])
def test_wcsph_front_converges_to_the_impact(three_resolutions, key):
    assert convergence(three_resolutions("wcsph"), key, (0.0, 3.0)) >= TARGET


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured (docs/validation/dam_break_convergence.md), isph_three_step example: up to "
    "T = 3 the furthest-particle front changes by 0.092 then 0.077 L (ratio 1.20), the mass "
    "front by 0.075 then 0.056 (1.35); the wall pressure (running mean 0.2 in T, T = 2-4.5) "
    "by 4.79 then 5.14 rho0 g H (0.93: spikes of several rho0 g H after the impact at every "
    "resolution)"))
@pytest.mark.parametrize("key, window", [("front", (0.0, 3.0)), ("front_mass", (0.0, 3.0)),
                                         ("p_wall_mean", (2.0, 4.5))])
def test_isph_converges(three_resolutions, key, window):
    assert convergence(three_resolutions("isph_three_step"), key, window) >= TARGET


NO_WALL_AV = {"scheme.artificial_viscosity_walls": False}


def test_artificial_viscosity_at_walls_holds_the_front_back(examples, tmp_path):
    """wcsph at L/24 to T = 2.5: without the fluid-wall pairs of the artificial viscosity
    the front is ahead by 0.23 L at T = 2.5 (measured: Z = 3.266 against 3.039; the default's
    L/96 front is at 3.194), the bed friction that term adds at a no-slip wall."""
    end = 2.5 / math.sqrt(2 * 9.81 / L)
    over = {"scene.dx": L / 24, "run.end_time": end, "run.output_interval": end,
            "run.progress": False}
    z = {}
    for walls in (True, False):
        ds = sphkit.run(examples / "dam_break.toml", output=tmp_path / f"w{walls}.nc",
                        overrides={**over, "scheme.artificial_viscosity_walls": walls})
        z[walls] = float(ds["front"].values[-1]) / L
    print(f"\nZ(T = 2.5) at L/24: with the wall pairs {z[True]:.3f}, without {z[False]:.3f}")
    assert z[False] - z[True] > 0.15


@pytest.mark.slow
@pytest.mark.parametrize("key", ["front", "front_mass"])
def test_wcsph_front_converges_without_artificial_viscosity_at_walls(examples, tmp_path, key):
    """Issue 13 target 2 for the wcsph front, with artificial_viscosity_walls = false, to
    T = 3 (before the run-up, which overtops the tank wall at L/48 and L/96 from T = 3.9):
    measured 0.040 then 0.023 L (ratio 1.74) for the furthest particle, 0.020 then 0.0065
    (3.04) for the mass quantile (docs/validation/dam_break_convergence.md)."""
    end = 3.05 / math.sqrt(2 * 9.81 / L)
    runs = {}
    for n in (24, 48, 96):
        over = {"scene.dx": L / n, "run.end_time": end, "run.output_interval": 0.01,
                "run.probe_interval": 0.0025, "run.progress": False, **NO_WALL_AV}
        runs[n] = db.statistics(sphkit.run(examples / "dam_break.toml", overrides=over,
                                           output=tmp_path / f"nw{n}.nc"))
    assert convergence(runs, key, (0.0, 3.0)) >= TARGET
