"""wcsph on the Taylor-Green vortex (issue 13, target 1): the options that make the decay
converge (transport velocity, viscous eta, velocity-carrying shifting), their errors and the
convergence itself (docs/validation/taylor_green.md, docs/scripts/taylor_green_convergence.py).
"""

import math

import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.engine.assembly import assemble, plan
from sphkit.engine.config import load_config
from sphkit.reference.analytic import taylor_green_kinetic_energy


def decay_time(re: float) -> float:
    """One e-folding time Re / (16 pi^2) of the mean kinetic energy (U = L = 1), s."""
    return re / (16.0 * math.pi**2)


#: the convergence runs of docs/validation/taylor_green.md: c0 = 20 U (Mach 0.05), so that
#: the weak compressibility's O(Mach^2) error stays below the L/100 target (at the example's
#: c0 = 10 U the L/100 error is 0.68 %, order 1.22 from L/50)
CONVERGENCE = {"scheme.sound_speed_factor": 20.0}


def tg_overrides(n: int, re: float, decays: float, **over) -> dict:
    end = decays * decay_time(re)
    return {**CONVERGENCE, "scene.dx": 1.0 / n, "run.end_time": end, "run.output_interval": end,
            "run.probe_interval": end / 40, "run.progress": False,
            "materials": [{"name": "fluid", "density": 1.0,
                           "rheology": {"model": "newtonian", "mu": 1.0 / re}}], **over}


def energy_error(ds, re: float) -> float:
    """Largest |E / E_exact - 1| over the probe samples after t = 0 (as the docs script)."""
    t = ds.probe_time.values
    exact = taylor_green_kinetic_energy(t, re)
    return float(np.max(np.abs(ds.kinetic_energy.values[1:] / exact[1:] - 1.0)))


def run_tg(examples, tmp_path, n, re, decays=2.0, **over):
    return sphkit.run(examples / "taylor_green.toml", overrides=tg_overrides(n, re, decays, **over),
                      output=tmp_path / f"tg{n}_{re:g}_{decays:g}.nc")


# -- options ---------------------------------------------------------------------------------
def test_transport_velocity_needs_kick_drift_kick(examples):
    with pytest.raises(ConfigError, match=r"transport_velocity.*integrator = 'kdk'.*symplectic"):
        load_config(examples / "taylor_green.toml",
                    overrides={"scheme.transport_velocity": 1.0,
                               "scheme.integrator": "symplectic"})


@pytest.mark.parametrize("field, value", [("transport_velocity", -1.0),
                                          ("viscous_eta", 0.0), ("viscous_eta", 0.8)])
def test_out_of_range_options_are_config_errors(examples, field, value):
    with pytest.raises(ConfigError, match=field):
        load_config(examples / "taylor_green.toml", overrides={f"scheme.{field}": value})


def test_transport_velocity_stage_fields_and_pressure(examples):
    """The plan lists the transport stage and its two fields only when it is on, and its
    background pressure is the option times rho0 c0^2."""
    on = load_config(examples / "taylor_green.toml",
                     overrides={"scheme.transport_velocity": 0.5, "scene.dx": 0.1})
    off = on.with_overrides({"scheme.transport_velocity": 0.0})
    p_on, p_off = plan(on), plan(off)
    assert "transport velocity" in [s.name for s in p_on.stages]
    assert "transport velocity" not in [s.name for s in p_off.stages]
    assert {"dvel", "acc_bg"} <= set(p_on.fields)
    assert not {"dvel", "acc_bg"} & set(p_off.fields)
    sim = assemble(on)
    assert sim.scheme.pb_transport == pytest.approx(0.5 * 1.0 * sim.scheme.c0**2, rel=1e-14)


def test_viscous_eta_sets_the_regularisation(examples):
    cfg = load_config(examples / "taylor_green.toml",
                      overrides={"scheme.viscous_eta": 0.01, "scene.dx": 0.1})
    sim = assemble(cfg)
    assert sim.scheme.eta2 == pytest.approx((0.01 * sim.h) ** 2, rel=1e-14)


def test_background_push_vanishes_on_a_lattice_and_spreads_a_pair(examples):
    """On the undisturbed periodic lattice the background-pressure acceleration is zero to
    rounding (every neighbour has its mirror); a particle moved towards a neighbour is pushed
    back, away from it."""
    cfg = load_config(examples / "taylor_green.toml",
                      overrides={"scheme.transport_velocity": 1.0, "scene.dx": 0.1})
    sim = assemble(cfg)
    sim.scheme.initialise()
    ps = sim.particles
    scale = sim.scheme.pb_transport / (1.0 * sim.h)
    assert np.abs(ps.acc_bg).max() < 1e-10 * scale
    i = 44
    d = ps.pos[i + 1] - ps.pos[i]
    ps.pos[i] += 0.2 * d
    sim.neighbors.update(ps)
    sim.scheme._evaluate()
    assert float(ps.acc_bg[i] @ d) < -0.01 * scale * np.linalg.norm(d)


def test_shifting_velocity_moves_as_plain_shifting_and_carries_the_velocity(examples):
    """scheme.shifting_velocity: the same displacement dr as Lind's shifting of wcsph, and the
    velocity change (dr . grad) u, here against the exact gradient of the Taylor-Green field
    on a perturbed lattice (renormalised SPH gradient at dx = L/40, h = 1.5 dx: within 5 %
    of the largest change)."""
    over = {"scene.dx": 0.025, "scene.perturbation": 0.2, "scheme.shifting": 10.0}
    sims = {}
    for carry in (False, True):
        cfg = load_config(examples / "taylor_green.toml",
                          overrides={**over, "scheme.shifting_velocity": carry})
        sim = assemble(cfg)
        sim.scheme.initialise()
        before = (sim.particles.pos.copy(), sim.particles.vel.copy())
        sim.scheme._apply_shifting(0.01)
        sims[carry] = (sim, before)
    (plain, (x0, u0)), (carried, _) = sims[False], sims[True]
    dr = carried.particles.pos - x0
    np.testing.assert_allclose(dr, plain.particles.pos - x0, rtol=0, atol=1e-14)
    assert np.array_equal(plain.particles.vel, u0)
    assert np.abs(dr).max() > 1e-4 * 0.025  # the lattice was perturbed: particles moved
    k = 2 * math.pi
    x, y = x0[:, 0], x0[:, 1]
    dudx, dudy = k * np.sin(k * x) * np.sin(k * y), -k * np.cos(k * x) * np.cos(k * y)
    dvdx, dvdy = k * np.cos(k * x) * np.cos(k * y), -k * np.sin(k * x) * np.sin(k * y)
    want = np.column_stack([dudx * dr[:, 0] + dudy * dr[:, 1], dvdx * dr[:, 0] + dvdy * dr[:, 1]])
    got = carried.particles.vel - u0
    assert np.abs(got - want).max() < 0.05 * np.abs(want).max()


# -- convergence (issue 13, target 1) ------------------------------------------------------
def test_decay_error_shrinks_from_l25_to_l50(examples, tmp_path):
    """examples/taylor_green.toml (shifting with the velocity carried, gradient correction,
    normalised viscous term) at c0 = 20 U, Re 100, two decay times: the energy error falls
    from L/25 to L/50 at the target's observed order >= 1.5 (measured 1.56: 4.12 % and
    1.40 %, the table of docs/validation/taylor_green.md), L/50 within 1.5 %, and the mean
    density stays within 0.1 % of rho0 (measured +0.027 % and -0.002 %; +1.4 % and +1.0 %
    without the gradient correction)."""
    err = {}
    for n in (25, 50):
        ds = run_tg(examples, tmp_path, n, 100.0)
        assert ds.attrs["status"] == "completed"
        err[n] = energy_error(ds, 100.0)
        fluid = ds.kind.values == 0 if ds.kind.dtype.kind in "iu" else ds.kind.values == "fluid"
        assert abs(float(ds.rho.isel(time=-1).values[fluid].mean()) - 1.0) < 1e-3
    order = math.log2(err[25] / err[50])
    print(f"\nL/25 {100 * err[25]:.3f} %, L/50 {100 * err[50]:.3f} %, order {order:.2f}")
    assert order >= 1.5
    assert err[50] < 0.015


def test_density_diffusion_holds_the_re_1000_vortex(examples, tmp_path):
    """At Re 1000 (L/25, c0 = 20 U) the continuity density's particle-scale noise grows
    without bound: its spread is 6e-4 at the start, 1.9e-3 at t = 3 s and 1.05e-2 at 6 s, the
    mean density climbs with it (+3.6 % at 6 s) and the run blows up at t = 9.4 s, with or
    without the gradient correction and the shifting velocity (measured, docs/schemes/wcsph.md);
    the physical viscosity damps it at Re 100. delta-SPH density diffusion, delta = 0.02,
    holds it: at 6 s the spread is 2.7e-4 and the mean within 0.02 % of rho0, and the energy
    error so far is 0.98 % (bounded here at 2 %, half the Re 100 error at this resolution:
    this test is about stability; the accuracy is the convergence page's)."""
    end = 6.0 / decay_time(1000.0)  # in decay times, t = 6 s
    runs = {}
    for d in (0.0, 0.02):
        (tmp_path / f"delta{d}").mkdir()
        runs[d] = run_tg(examples, tmp_path / f"delta{d}", 25, 1000.0, decays=end,
                         **{"scheme.delta": d})
    stats = {}
    for d, ds in runs.items():
        fluid = ds.kind.values == 0 if ds.kind.dtype.kind in "iu" else ds.kind.values == "fluid"
        rho = ds.rho.isel(time=-1).values[fluid]
        stats[d] = (float(rho.std()), float(rho.mean()) - 1.0, energy_error(ds, 1000.0))
    print(f"\nRe 1000 L/25 to 6 s (spread, mean drift, energy error): {stats}")
    spread0, drift0, _ = stats[0.0]
    spread, drift, err = stats[0.02]
    assert spread0 > 5e-3 and drift0 > 0.01  # the instability, without diffusion
    assert spread < 6.25e-4 and abs(drift) < 1e-3 and err < 0.02


@pytest.mark.slow
def test_issue_13_target_1_at_re_100(examples, tmp_path):
    """The target at Re 100 (c0 = 20 U): the energy error over two decay times falls at an
    observed order >= 1.5 over L/25, L/50, L/100 and is <= 0.5 % at L/100 (measured 4.12 %,
    1.40 %, 0.478 %: orders 1.56, 1.55), and the mean density stays within 0.1 %."""
    err = []
    for n in (25, 50, 100):
        ds = run_tg(examples, tmp_path, n, 100.0)
        err.append(energy_error(ds, 100.0))
        fluid = ds.kind.values == 0 if ds.kind.dtype.kind in "iu" else ds.kind.values == "fluid"
        assert abs(float(ds.rho.isel(time=-1).values[fluid].mean()) - 1.0) <= 1e-3
    orders = [math.log2(a / b) for a, b in zip(err[:-1], err[1:], strict=True)]
    print(f"\nRe 100: errors {err}, orders {orders}")
    assert min(orders) >= 1.5
    assert err[-1] <= 0.005


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "issue 13 target 1 not reached by wcsph at Re 1000 (docs/validation/taylor_green.md): "
    "with delta-SPH 0.02 (without it the runs go unstable, test_density_diffusion_holds_the_"
    "re_1000_vortex) the errors are 1.18 %, 0.764 %, 0.471 % at L/25, L/50, L/100, orders "
    "0.63 and 0.70, the error changing sign between successive resolutions"))
def test_issue_13_target_1_at_re_1000(examples, tmp_path):
    """The target at Re 1000 with the page's delta = 0.02: order >= 1.5 over L/25, L/50,
    L/100, <= 0.5 % at L/100."""
    err = [energy_error(run_tg(examples, tmp_path, n, 1000.0, **{"scheme.delta": 0.02}),
                        1000.0) for n in (25, 50, 100)]
    orders = [math.log2(a / b) for a, b in zip(err[:-1], err[1:], strict=True)]
    print(f"\nRe 1000: errors {err}, orders {orders}")
    assert min(orders) >= 1.5
    assert err[-1] <= 0.005


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "issue 13 target 1, ten decay times, not reached (docs/validation/taylor_green.md): "
    "2.35 % at L/100, c0 = 20 U (the normalised viscous term's second-order bias, summed "
    "over ten decay times); the mean density drifts -0.0034 %"))
def test_issue_13_target_1_ten_decay_times(examples, tmp_path):
    """At L/100 and Re 100 the energy over ten decay times stays within 2 % of exact and the
    mean density within 0.1 % of rho0."""
    ds = run_tg(examples, tmp_path, 100, 100.0, decays=10.0)
    assert energy_error(ds, 100.0) <= 0.02
    fluid = ds.kind.values == 0 if ds.kind.dtype.kind in "iu" else ds.kind.values == "fluid"
    assert abs(float(ds.rho.isel(time=-1).values[fluid].mean()) - 1.0) <= 1e-3
