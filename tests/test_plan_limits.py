"""`sphkit plan` states the time-step limits (sphkit/engine/limits.py, Scheme.time_step_limits):
each limit and the binding one, equal to the first step a run takes, for both built-in
schemes; the sound speed and Mach number; the numerical-viscosity warning where it must fire
and not where it must not; zero gravity's collapsed sound speed."""

import math
import warnings

import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.engine.assembly import assemble, plan
from sphkit.engine.limits import NUMERICAL_VISCOSITY_RATIO
from sphkit.engine.runner import open_run, run_simulation

L12 = 0.146 / 12  # m: the dam break at L/12
SHORT = {"run.progress": False, "scene.dx": L12, "run.end_time": 0.05,
         "run.output_interval": 0.05}


def cfg(examples, name, **over):
    return sphkit.load_config(examples / f"{name}.toml", overrides={**SHORT, **over})


def first_step(config, tmp_path):
    """(dt of the first step, dataset) of a one-step run of ``config``."""
    sim = assemble(config.with_overrides({"run.max_steps": 1}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_simulation(sim, tmp_path / "one.nc", progress=False)
    ds = open_run(tmp_path / "one.nc")
    return float(ds.attrs["mean_dt"]), ds


def test_wcsph_plan_names_each_limit_and_the_first_step_uses_the_binding_one(examples,
                                                                              tmp_path):
    c = cfg(examples, "dam_break")
    p = plan(c)
    lim = p.limits
    assert set(lim.limits) == {"acoustic CFL", "force", "viscous"}
    h, c0 = p.h, lim.sound_speed
    # at rest: cfl h / (c0 + 0), and the viscous limit of water, 0.125 h^2 rho / mu
    assert lim.limits["acoustic CFL"] == pytest.approx(0.25 * h / c0, rel=1e-12)
    assert lim.limits["viscous"] == pytest.approx(0.125 * h * h / 1e-6, rel=0.01)
    assert lim.binding == "acoustic CFL"
    text = str(p)
    for name, dt in lim.limits.items():
        assert f"{name}: {dt:.4g} s" in text
    assert "acoustic CFL: " in text and "<- binds" in text.split("acoustic CFL:")[1].split("\n")[0]
    dt1, _ = first_step(c, tmp_path)
    assert dt1 == pytest.approx(lim.dt, rel=1e-12)
    assert lim.dt == min(lim.limits.values())


def test_wcsph_viscous_limit_binds_for_a_viscous_fluid(examples, tmp_path):
    """mu = 500 Pa s (nu = 0.5 m^2/s): 0.125 h^2 / nu = 6.3e-5 s, below the acoustic 1.65e-4
    (to 1e-3: nu_max is mu over the smallest density, the Tait density of the initial
    hydrostatic pressure at the surface)."""
    c = cfg(examples, "dam_break", **{"materials.water.rheology.mu": 500.0})
    lim = plan(c).limits
    assert lim.binding == "viscous"
    assert lim.limits["viscous"] == pytest.approx(0.125 * (1.3 * L12) ** 2 / 0.5, rel=1e-3)
    dt1, _ = first_step(c, tmp_path)
    assert dt1 == pytest.approx(lim.limits["viscous"], rel=1e-12)


def test_isph_plan_names_each_limit_and_the_first_step_uses_the_binding_one(examples,
                                                                             tmp_path):
    c = cfg(examples, "dam_break_isph")
    p = plan(c)
    lim = p.limits
    # at rest there is no advective limit; acceleration (initial pressure and g) and the
    # viscous one with the artificial viscosity's alpha h c / 8 added
    assert set(lim.limits) == {"acceleration", "viscous"}
    h = p.h
    nu = 1e-6 + 0.1 * h * 10 * math.sqrt(2 * 9.81 * 0.292) / 8
    assert lim.limits["viscous"] == pytest.approx(0.25 * h * h / nu, rel=1e-3)
    assert lim.limits["acceleration"] <= 0.25 * math.sqrt(h / 9.81)
    assert lim.binding == "acceleration"
    assert lim.sound_speed is None and lim.mach is None
    dt1, ds = first_step(c, tmp_path)
    assert float(ds.step_dt[0]) == pytest.approx(lim.dt, rel=1e-12)
    assert dt1 == pytest.approx(lim.dt, rel=1e-12)
    text = str(p)
    assert "acceleration: " in text and "sound speed: none" in text
    # the density relaxation and filter are stated
    assert "scheme.density_relaxation = 1" in text and "scheme.density_filter = 1" in text


def test_isph_max_dt_is_a_stated_limit(examples):
    lim = plan(cfg(examples, "dam_break_isph", **{"scheme.max_dt": 1e-4})).limits
    assert lim.limits["scheme.max_dt"] == 1e-4 and lim.binding == "scheme.max_dt"


@pytest.mark.parametrize("factor", [10.0, 20.0])
def test_wcsph_sound_speed_and_mach_number(examples, factor):
    p = plan(cfg(examples, "dam_break", **{"scheme.sound_speed_factor": factor}))
    lim = p.limits
    u = math.sqrt(2 * 9.81 * 0.292)  # the dam break's velocity scale sqrt(2 g H)
    assert lim.sound_speed == pytest.approx(factor * u, rel=1e-9)
    assert lim.mach == pytest.approx(1 / factor, rel=1e-9)
    assert f"Mach = U / c0 = {1 / factor:.3g}" in str(p)
    # the blow-up bound is c0, or run.max_speed when set
    assert lim.speed_bound == pytest.approx(factor * u, rel=1e-9)


def test_speed_bound_from_run_max_speed(examples):
    lim = plan(cfg(examples, "dam_break", **{"run.max_speed": 7.5})).limits
    assert lim.speed_bound == 7.5 and lim.speed_bound_source == "run.max_speed"


def test_numerical_viscosity_warning_fires_on_the_dam_break(examples):
    """alpha = 0.1: nu_art = 0.1 h c0 / 16 = 2.4e-3 m^2/s at L/12, 2400 x water's 1e-6 (half
    of Monaghan's alpha h c / 8: the term damps approaching pairs only, half the pairs of a
    shear flow; measured 0.49-0.53 by docs/scripts/numerical_viscosity.py)."""
    p = plan(cfg(examples, "dam_break"))
    lim = p.limits
    assert lim.nu_numerical == pytest.approx(0.1 * p.h * lim.sound_speed / 16, rel=1e-12)
    assert lim.nu_physical == pytest.approx(1e-6, rel=1e-12)
    assert len(lim.plan_warnings) == 1
    w = lim.plan_warnings[0]
    assert w.startswith("physical Re = ") and ", numerical Re = " in w
    assert "the physical viscosity is not resolved" in w
    assert f"warning: {w}" in str(p)
    # a plan warning only: a run does not repeat it
    assert not lim.run_warnings


TG = {"run.progress": False, "scene.dx": 0.05, "run.end_time": 0.1,
      "run.output_interval": 0.1}


@pytest.mark.parametrize("alpha, fires", [(0.0, False), (0.02, False), (0.03, True)])
def test_numerical_viscosity_warning_threshold_on_taylor_green(examples, alpha, fires):
    """Re = 100 (nu = 0.01 m^2/s), c0 = 10 m/s, h = 0.075 m: nu_art = alpha h c0 / 16 is
    0, 9.4e-4 (0.094 nu, below the 0.1 threshold) and 1.4e-3 m^2/s (0.14 nu, above)."""
    p = plan(sphkit.load_config(examples / "taylor_green.toml", overrides={
        **TG, "scheme.artificial_viscosity": alpha}))
    lim = p.limits
    assert lim.nu_numerical == pytest.approx(alpha * 0.075 * 10.0 / 16, rel=1e-12, abs=0)
    assert (lim.nu_numerical > NUMERICAL_VISCOSITY_RATIO * 0.01) is fires
    assert bool(lim.plan_warnings) is fires
    assert ("the physical viscosity is not resolved" in str(p)) is fires
    assert lim.reynolds(lim.nu_physical) == pytest.approx(100.0, rel=1e-9)


def test_zero_gravity_collapses_c0_and_plan_and_run_say_so(examples, tmp_path):
    c = cfg(examples, "dam_break", gravity=[0.0, 0.0])
    lim = plan(c).limits
    assert lim.sound_speed < 1e-4  # 10 sqrt(2 x 1e-12 x H): the scene's floor on |g|
    assert len(lim.run_warnings) == 1
    w = lim.run_warnings[0]
    assert "gravity = [0.0, 0.0]" in w and "scheme.sound_speed" in w
    assert "longer than run.end_time" in w
    sim = assemble(c.with_overrides({"run.max_steps": 1}))
    with pytest.warns(RuntimeWarning, match=r"gravity = \[0.0, 0.0\]"):
        run_simulation(sim, tmp_path / "g0.nc", progress=False)
    # at the usual gravity no such warning
    assert not plan(cfg(examples, "dam_break")).limits.run_warnings


def test_sound_speed_below_the_initial_flow_speed_is_refused(examples):
    """Taylor-Green starts at U = 1 m/s: c0 = 0.5 m/s is Mach 2, refused before a run."""
    c = sphkit.load_config(examples / "taylor_green.toml",
                           overrides={**TG, "scheme.sound_speed": 0.5})
    with pytest.raises(ConfigError, match=r"scheme.sound_speed gives c0 = 0.5 m/s.*Mach >= 1"):
        assemble(c)


def test_fixed_dt_past_the_limit_is_warned(examples):
    lim = plan(cfg(examples, "dam_break", **{"run.dt": 1e-3})).limits
    assert lim.dt == 1e-3 and lim.dt_source == "fixed by run.dt"
    assert any("run.dt = 0.001 s is above the scheme's acoustic CFL limit" in w
               for w in lim.run_warnings)


EDAC_TANK = """
[run]
end_time = 0.05
output_interval = 0.05
progress = false
[scene]
name = "hydrostatic_tank"
dx = 0.02
[scheme]
name = "edac"
[kernel]
name = "wendland_c2"
[boundary]
name = "dummy_particles"
[[materials]]
name = "water"
density = 1000.0
"""


def test_plugin_scheme_limits_are_stated_and_bind(tmp_path):
    """The example EDAC scheme declares its limits with sphkit.sph.stability's formulas: the
    plan states them, its sound speed, and the binding one is the first dt."""
    pytest.importorskip("sphkit_example_plugins")
    path = tmp_path / "edac.toml"
    path.write_text(EDAC_TANK)
    p = plan(sphkit.load_config(path))
    assert "acoustic CFL" in p.limits.limits
    assert p.limits.dt == pytest.approx(min(p.limits.limits.values()), rel=1e-12)
    assert "limits not declared" not in str(p)


def test_scheme_without_declared_limits_says_so(tmp_path):
    """A scheme that declares no limits (EDAC with them removed): the plan says so and
    states its dt."""
    edac = pytest.importorskip("sphkit_example_plugins.edac")
    from sphkit.engine.registry import build_registry

    class Undeclared(edac.EDAC):
        name = "edac_undeclared"

        def time_step_limits(self):
            return {}

        def time_step(self):
            return 0.25 * self.sim.h / (self.c0 + 1.0)

    reg = build_registry()
    reg.add(Undeclared)
    path = tmp_path / "edac.toml"
    path.write_text(EDAC_TANK.replace('name = "edac"', 'name = "edac_undeclared"'))
    p = plan(sphkit.load_config(path, registry=reg), registry=reg)
    assert p.limits.limits == {}
    assert "limits not declared by scheme 'edac_undeclared'" in str(p)
    assert np.isfinite(p.limits.dt) and p.limits.dt > 0


@pytest.mark.parametrize("ppe, kept", [
    ({"solver": "jacobi", "max_iterations": 50}, ("max_iterations (now 50)", "'bicgstab'",
                                                  "'direct'")),
    ({"preconditioner": "none", "max_iterations": 5}, ("max_iterations (now 5)",
                                                       "'aggregation'", "'direct'")),
])
def test_failed_pressure_solve_advises_only_what_helped(examples, tmp_path, ppe, kept):
    """benchmarks/ppe_failure_advice.py: these solves fail at step 1 of the L/12 dam break;
    ten times the iterations, the aggregation preconditioner and the direct solver each made
    the run complete, alpha = 0.1 or 0.05 did not: the message gives the first three only."""
    from sphkit.api.errors import SolverError

    c = cfg(examples, "dam_break_isph", **{f"scheme.ppe.{k}": v for k, v in ppe.items()})
    with pytest.raises(SolverError) as err, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sphkit.run(c, output=tmp_path / "fail.nc")
    msg = str(err.value)
    assert "pressure Poisson solve failed at step 1" in msg
    for words in kept:
        assert words in msg
    assert "alpha" not in msg and "time step" not in msg



def test_settings_past_the_measured_stability_limits_are_warned(examples):
    """docs/stability.md: wcsph was clean on every bracketed map up to cfl 0.525 and ISPH on
    the dam break up to alpha 0.6; the plan warns past them, naming the limit, and not at the
    defaults. Where the viscous limit binds (Poiseuille), cfl sets no step: no warning."""
    def warned(p, text):
        return any(text in w for w in p.limits.run_warnings + p.limits.plan_warnings)

    assert not warned(plan(cfg(examples, "dam_break")), "scheme.cfl")
    p = plan(cfg(examples, "dam_break", **{"scheme.cfl": 0.6}))
    assert warned(p, "scheme.cfl = 0.6 is past 0.525") and "docs/stability.md" in str(p)
    assert not warned(plan(sphkit.load_config(examples / "poiseuille.toml",
                                              overrides={"scheme.cfl": 0.9})), "scheme.cfl")
    assert not warned(plan(cfg(examples, "dam_break_isph")), "scheme.alpha")
    assert warned(plan(cfg(examples, "dam_break_isph", **{"scheme.alpha": 0.7})),
                  "scheme.alpha = 0.7 is past 0.6")
