"""The schemes' strain_rate_gradient option: which gradient the viscosity stage uses, and
the strain rate it gives beside a wall (with dummy_particles' linear wall velocity)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from sphkit.api.errors import ConfigError
from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "scripts" / "channel_flows.py"
_spec = importlib.util.spec_from_file_location("channel_flows_script_rate", SCRIPT)
cf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cf)

U0 = 1.0e-3  # m/s


@pytest.mark.parametrize("scheme", ["wcsph", "isph_three_step"])
def test_option_reaches_the_viscosity_stage_and_the_plan(scheme):
    from sphkit.engine.config import validate_config

    raw = {"run": {"end_time": 1e-4, "output_interval": 1e-4, "progress": False},
           "scene": {"name": "poiseuille", "width": cf.WIDTH, "dx": cf.WIDTH / 10},
           "scheme": {"name": scheme, "strain_rate_gradient": "renormalised"},
           "kernel": {"name": cf.KERNEL, "h_over_dx": 1.3},
           "boundary": {"name": "dummy_particles"},
           "materials": [{"name": "fluid", "density": cf.RHO,
                          "rheology": cf.CASES["carreau_yasuda"]}],
           "gravity": [cf.FORCE, 0.0]}
    cfg = validate_config(raw)
    sim = assemble(cfg)
    assert sim.viscosity.gradient_form == "renormalised"
    stages = type(sim.scheme).stages(cfg.scheme.options, sim.needs)
    assert any("velocity_gradient_renormalised" in st.terms for st in stages)


def test_option_typo_is_a_config_error():
    with pytest.raises(ConfigError, match="strain_rate_gradient"):
        cf.config(cf.CASES["carreau_yasuda"], 10, scheme={"strain_rate_gradient": "bonet"})


def _couette_shear(form: str, velocity: str) -> tuple[np.ndarray, np.ndarray]:
    """(y, shear rate) of the fluid of a 10-row Carreau-Yasuda Couette channel with the
    exact linear profile u = U0 y / L imposed."""
    cfg = cf.config(cf.CASES["carreau_yasuda"], 10, end=1e-4, scene="couette",
                    gravity=(0.0, 0.0), scheme={"strain_rate_gradient": form},
                    boundary={"velocity": velocity}, wall_velocity=U0)
    sim = assemble(cfg)
    ps = sim.particles
    fluid = ps.kind == FLUID
    ps.vel[fluid, 0] = U0 * ps.pos[fluid, 1] / cf.WIDTH
    sim.boundary.update()
    sim.viscosity.update(ps.vel_wall)
    return ps.pos[fluid, 1], ps.shear_rate[fluid]


def test_renormalised_gradient_with_linear_walls_is_exact_beside_walls():
    """A linear shear U0 / L: with both corrections the strain rate is U0 / L at every fluid
    particle, wall rows included, to rounding; with the defaults the wall rows are more than
    2 % low (measured 2.8 %: Adami's wall velocity) and the interior 1.05 % high (the lattice
    factor at h = 1.3 dx)."""
    g = U0 / cf.WIDTH
    _, rate = _couette_shear("renormalised", "linear")
    np.testing.assert_allclose(rate, g, rtol=1e-9)
    y, plain = _couette_shear("standard", "shepard")
    wall_rows = (y < 0.1 * cf.WIDTH) | (y > 0.9 * cf.WIDTH)
    assert np.all(plain[wall_rows] < 0.98 * g)
    middle = np.abs(y - 0.5 * cf.WIDTH) < 0.2 * cf.WIDTH
    np.testing.assert_allclose(plain[middle], 1.01054 * g, rtol=1e-4)
