"""Resource guards and the time-step floor (sphkit/engine/limits.py, issue 17 item 5): a run
past [run.limits] or whose time would not advance is refused before any file is written,
naming the setting; a time step that collapses during a run stops it with an error naming
the step and dt."""

import os
import subprocess
import sys
import warnings

import pytest

import sphkit
from sphkit.api.errors import ConfigError, InstabilityError
from sphkit.engine.assembly import assemble, plan
from sphkit.engine.runner import open_run, run_simulation

L12 = 0.146 / 12  # m: the dam break at L/12
SHORT = {"run.progress": False, "scene.dx": L12, "run.end_time": 0.05,
         "run.output_interval": 0.05}


def cfg(examples, name="dam_break", **over):
    return sphkit.load_config(examples / f"{name}.toml", overrides={**SHORT, **over})


def refused(config, tmp_path, match):
    """The run raises a ConfigError matching ``match`` and writes no file."""
    out = tmp_path / "refused.nc"
    with pytest.raises(ConfigError, match=match):
        sphkit.run(config, output=out)
    assert not out.exists()


def test_tiny_output_interval_is_refused_naming_it(examples, tmp_path):
    """1e-7 s over 0.4 s: 4e6 frames of 7 fields x 1806 particles, about 400 GB."""
    c = cfg(examples, **{"scene.dx": 0.146 / 24, "run.end_time": 0.4,
                         "run.output_interval": 1e-7})
    refused(c, tmp_path, r"run.output_interval = 1e-07 s gives 4e\+06 frames.*"
                         r"max_output_gb = 10 GB")


def test_output_bound_is_configurable(examples, tmp_path):
    c = cfg(examples, **{"run.end_time": 0.1, "run.output_interval": 0.005})
    est = plan(c).limits.output_bytes
    assert 1e5 < est < 1e7
    small = c.with_overrides({"run.limits.max_output_gb": est / 2 / 1e9})
    refused(small, tmp_path, r"run.output_interval = 0.005 s gives 21 frames")
    with pytest.raises(ConfigError, match="run.limits.max_output_gb.*greater than 0"):
        c.with_overrides({"run.limits.max_output_gb": 0})
    with pytest.raises(ConfigError, match=r"unknown key 'max_output'.*max_output_gb"):
        c.with_overrides({"run.limits.max_output": 1})


def test_output_estimate_matches_the_file(examples, tmp_path):
    """frames x fields x particles x 8 bytes plus probes: what 20 more frames add to an
    uncompressed netCDF file without restart state is the estimate's increment to 5 %; the
    whole file exceeds the estimate by its fixed part (header, per-particle coordinates, HDF5
    metadata). The estimate is of the uncompressed file: zlib (the default) only makes it
    smaller. With the restart state (the default) the estimate is an upper bound."""
    sizes, est = [], []
    for interval in (0.005, 0.0025):
        c = cfg(examples, **{"run.end_time": 0.1, "run.output_interval": interval,
                             "run.output_compression": 0, "run.restart": "off"})
        lim = plan(c).limits
        out = tmp_path / f"run{interval}.nc"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sphkit.run(c, output=out)
        assert lim.frames == len(open_run(out).time)
        sizes.append(os.path.getsize(out))
        est.append(lim.output_bytes)
    assert (sizes[1] - sizes[0]) / (est[1] - est[0]) == pytest.approx(1.0, abs=0.05)
    assert 1.0 < sizes[0] / est[0] < 1.5
    c = cfg(examples, **{"run.end_time": 0.1, "run.output_interval": 0.0025,
                         "run.output_compression": 0})
    lim = plan(c).limits
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sphkit.run(c, output=tmp_path / "restart.nc")
    size = os.path.getsize(tmp_path / "restart.nc")
    assert sizes[1] < size < lim.output_bytes
    assert lim.restart_bytes > 0 and lim.output_bytes == pytest.approx(
        lim.frame_bytes + lim.probe_bytes + lim.restart_bytes)


def test_tiny_probe_interval_is_refused_naming_it(examples, tmp_path):
    c = cfg(examples, **{"run.probe_interval": 1e-12})
    refused(c, tmp_path, r"run.probe_interval = 1e-12 s gives 5e\+10 probe samples")


def test_tiny_fixed_dt_is_refused(examples, tmp_path):
    """run.dt = 1e-15 s: below the floor 1e-12 x 0.05 s = 5e-14 s (with run.max_steps the
    step estimate is capped, and the floor refuses it)."""
    refused(cfg(examples, **{"run.dt": 1e-15, "run.max_steps": 10}), tmp_path,
            r"dt = 1e-15 s \(fixed by run.dt\), below the floor 1e-12 x run.end_time = "
            r"5e-14 s: time would not advance")


def test_small_fixed_dt_passes_the_step_estimate_bound(examples, tmp_path):
    """run.dt = 1e-10 s over 0.05 s: 5e8 steps, more than max_steps_estimate = 1e8."""
    refused(cfg(examples, **{"run.dt": 1e-10}), tmp_path,
            r"run.end_time = 0.05 s at run.dt = 1e-10 s: an estimated 5e\+08 steps, more "
            r"than run.limits.max_steps_estimate = 1e\+08")


def test_huge_viscosity_is_refused_naming_the_viscous_limit(examples, tmp_path):
    """mu = 1e300 Pa s: 0.125 h^2 rho / mu ~ 3e-302 s, time would not advance."""
    c = cfg(examples, **{"materials.water.rheology.mu": 1e300})
    refused(c, tmp_path, r"at the first time step .* s \(the viscous limit of wcsph; the "
                         r"largest kinematic viscosity mu / rho at the start is 1e\+297 m\^2/s"
                         r".*: an estimated .* steps")
    refused(c.with_overrides({"run.max_steps": 10}), tmp_path,
            r"the first time step is dt = .* \(the viscous limit of wcsph; .*1e\+297 m\^2/s.*"
            r"below the floor")


def test_tiny_density_is_refused_through_its_viscosity(examples, tmp_path):
    """density = 1e-300 kg/m^3 (issue 17's NaN route) with water's mu: nu = 1e297 m^2/s."""
    c = cfg(examples, **{"materials.water.density": 1e-300})
    refused(c, tmp_path, r"mu / rho at the start is 1e\+297 m\^2/s \(the materials' viscosity "
                         r"over their density\)")


def test_huge_end_time_is_refused_naming_it(examples, tmp_path):
    c = cfg(examples, **{"run.end_time": 1e300})
    refused(c, tmp_path, r"run.end_time = 1e\+300 s at the first time step .* \(the acoustic "
                         r"CFL limit of wcsph\): an estimated .* steps")
    # with run.max_steps the step estimate is capped, and the floor still refuses it (the
    # runner lands a step ending within 1e-9 end_time = 1e291 s of a frame time on it)
    with pytest.raises(ConfigError, match=r"below the floor 1e-12 x run.end_time = 1e\+288 s"):
        plan(c.with_overrides({"run.max_steps": 3}))
    # run.max_steps caps the estimate of a sane end time
    assert plan(cfg(examples, **{"run.end_time": 10.0, "run.max_steps": 3})).limits.steps == 3


def test_plan_refuses_what_the_run_refuses_and_the_cli_exits_2(examples, tmp_path):
    c = cfg(examples, **{"run.end_time": 1e300})
    with pytest.raises(ConfigError, match="max_steps_estimate"):
        plan(c)
    proc = subprocess.run(
        [sys.executable, "-m", "sphkit.cli", "plan", str(examples / "dam_break.toml"),
         "--set", "run.end_time=1e300"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("sphkit: error: run.end_time = 1e+300 s")


def test_step_estimate(examples):
    """ceil(end_time / first dt) plus one per frame after the first."""
    import math

    lim = plan(cfg(examples, **{"run.output_interval": 0.01})).limits
    assert lim.frames == 6
    assert lim.steps == math.ceil(0.05 / lim.dt) + 5


def collapsing(sim, after):
    """Make the scheme's time-step limits 1e-20 times smaller from step ``after`` on."""
    limits = sim.scheme.time_step_limits

    def shrunk():
        scale = 1e-20 if sim.step >= after else 1.0
        return {k: v * scale for k, v in limits().items()}

    sim.scheme.time_step_limits = shrunk


@pytest.mark.parametrize("name", ["dam_break", "dam_break_isph"])
def test_dt_collapse_during_a_run_stops_it_naming_step_and_dt(examples, tmp_path, name):
    sim = assemble(cfg(examples, name, **{"run.output_interval": 0.01}))
    collapsing(sim, after=3)
    out = tmp_path / "collapse.nc"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InstabilityError, match=r"time does not advance at step 3, t = .* "
                           r"dt = .* s \(.* limit\), below the floor 1e-12 x run.end_time"
                           ) as err:
            run_simulation(sim, out, progress=False)
    assert err.value.step == 3 and err.value.quantity == "time step"
    ds = open_run(out)
    assert ds.attrs["status"].startswith("unstable: time does not advance at step 3")
    assert len(ds.time) >= 1  # the frames written are kept


def test_time_that_does_not_change_t_is_an_error(examples):
    """t + dt == t (t = 1e8 s, dt = 1e-9 s, above the floor 5e-14 s) is refused too."""
    sim = assemble(cfg(examples))
    sim.t = 1e8
    with pytest.raises(InstabilityError, match="time does not advance"):
        sim.scheme.advancing_step(1e-9, "test")
    assert sim.scheme.advancing_step(1e-3, "test") == 1e-3
