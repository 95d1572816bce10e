"""The no-slip wall velocity of ``dummy_particles``: Adami's Shepard form (the default) and
the linear continuation through the wall surface (``boundary.velocity = "linear"``)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from sphkit.api.errors import ConfigError
from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "scripts" / "channel_flows.py"
_spec = importlib.util.spec_from_file_location("channel_flows_script_walls", SCRIPT)
cf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cf)

U0 = 1.0e-3  # m/s, the Couette plate's speed
ROWS = 10


def couette_sim(velocity: str, h_over_dx: float = 1.3):
    """A 10-row Couette channel (plate at y = L moving at U0) with the exact linear
    profile u = U0 y / L imposed on the fluid and the wall velocity extrapolated."""
    cfg = cf.config(cf.CASES["newtonian"], ROWS, h_over_dx, end=1e-4, scene="couette",
                    gravity=(0.0, 0.0), boundary={"velocity": velocity}, wall_velocity=U0)
    sim = assemble(cfg)
    ps = sim.particles
    fluid = ps.kind == FLUID
    ps.vel[fluid, 0] = U0 * ps.pos[fluid, 1] / cf.WIDTH
    ps.vel[fluid, 1] = 0.0
    sim.boundary.update()
    return sim


def _seen(sim) -> np.ndarray:
    """Wall particles within the kernel support of some fluid particle (the others keep the
    prescribed velocity and enter no fluid sum)."""
    ps = sim.particles
    walls = np.flatnonzero(ps.kind != FLUID)
    fluid = ps.pos[ps.kind == FLUID]
    rc = sim.kops.support * sim.h
    dx = ps.pos[walls, None, 0] - fluid[None, :, 0]
    px = sim.neighbors.px
    dx -= px * np.round(dx / px)
    r = np.hypot(dx, ps.pos[walls, None, 1] - fluid[None, :, 1])
    return walls[np.any(r < rc, axis=1)]


@pytest.mark.parametrize("h_over_dx", [1.3, 1.5])
def test_linear_wall_velocity_continues_a_linear_shear_exactly(h_over_dx):
    """u = U0 y / L in the fluid: every wall particle a fluid particle sees gets U0 y_w / L
    (below the bottom wall and above the moving plate alike) to rounding, whatever its
    depth; Adami's Shepard form gets the first wall row within 1 % of U0 / L dx / 2 but the
    second row's velocity at less than 60 % of the continuation (it averages only the first
    fluid rows), which is why a sheared wall row's strain rate is low with it."""
    lin = couette_sim("linear", h_over_dx)
    seen = _seen(lin)
    y = lin.particles.pos[seen, 1]
    exact = U0 * y / cf.WIDTH
    np.testing.assert_allclose(lin.particles.vel_wall[seen, 0], exact, rtol=0, atol=1e-12 * U0)
    np.testing.assert_allclose(lin.particles.vel_wall[seen, 1], 0.0, atol=1e-15)
    shep = couette_sim("shepard", h_over_dx)
    dx = cf.WIDTH / ROWS
    second = seen[np.isclose(y, -1.5 * dx)]
    assert len(second) > 0
    ratio = shep.particles.vel_wall[second, 0] / (U0 * -1.5 * dx / cf.WIDTH)
    assert np.all(ratio < 0.6), ratio


def test_shepard_wall_velocity_is_adamis_formula():
    """The default is unchanged: v_w = 2 v_prescribed - sum_f u_f W / sum_f W."""
    sim = couette_sim("shepard")
    ps = sim.particles
    seen = _seen(sim)
    fluid = np.flatnonzero(ps.kind == FLUID)
    ops, h, px = sim.kops, sim.h, sim.neighbors.px
    for w in seen[::7]:
        dx = ps.pos[w, 0] - ps.pos[fluid, 0]
        dx -= px * np.round(dx / px)
        r = np.hypot(dx, ps.pos[w, 1] - ps.pos[fluid, 1])
        k = r < ops.support * h
        wts = np.array([ops.w(x, h) for x in r[k]])
        avg = wts @ ps.vel[fluid[k], 0] / wts.sum()
        vp = ps.vel[w, 0] + (ps.wall_velocity[w, 0] if ps.has("wall_velocity") else 0.0)
        assert ps.vel_wall[w, 0] == pytest.approx(2 * vp - avg, rel=1e-12, abs=1e-18)


def test_linear_wall_velocity_is_refused_with_a_typo():
    with pytest.raises(ConfigError, match="velocity"):
        cf.config(cf.CASES["newtonian"], ROWS, boundary={"velocity": "linaer"})
