"""isph_three_step is scale-free: the dam break at 1e-4, 1 and 1000 times the lab size.

Scaling every length by s, time by sqrt(s), velocity by sqrt(s) and pressure by s (g and the
densities kept, mu by s^1.5 so that the Reynolds number is kept; the artificial viscosity
scales with the scene's velocity and h by itself) maps a solution onto a solution. The
scheme's time step (eqs. 45-47) follows that scaling, so a run at scale s takes the same
steps in dimensionless time, and the Poisson systems are, row for row, the lab system times
s in the right-hand side once every row is an equation in pascals (the Laplace rows times
rho_0 h^2: PressureSystem.assemble). Before that scaling the Laplace rows were 1 / (rho h^2)
times the extrapolation rows, and the default solve took 23-25 iterations a step at 1000
times the size against 4-5 at lab size (measured on this coarse L/8 column; the user report
of issue 13: 4 -> 90 iterations and divergence at L/24).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble
from sphkit.engine.config import load_config

L = 0.146  # column width of the lab-scale dam break, m
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
STEPS = 40  # t sqrt(g / L) ~ 0.2: the column is collapsing, the foot is running


def dam_break(examples, s: float, **over):
    """The examples/dam_break_isph.toml column at L/8, every length times s."""
    rt = math.sqrt(s)
    base = {"run.progress": False, "scene.dx": L / 8 * s, "scene.column_width": 0.146 * s,
            "scene.column_height": 0.292 * s, "scene.tank_length": 0.584 * s,
            "scene.tank_height": 0.35 * s, "run.end_time": 0.1 * rt,
            "run.output_interval": 0.1 * rt, "run.probe_interval": 0.1 * rt,
            "materials": [{"name": "water", "density": 1000.0,
                           "rheology": {"model": "newtonian", "mu": 1.0e-3 * s**1.5}}]}
    return assemble(load_config(examples / "dam_break_isph.toml", overrides={**base, **over}))


def dimensionless_run(examples, s: float, **over):
    """STEPS steps at scale s: (t / sqrt(s L / g) at the end, per-step PPE iterations,
    positions / (s L), pressures / (rho g s L), the front / (s L)), particles in id order."""
    sim = dam_break(examples, s, **over)
    sc = sim.scheme
    ps = sim.particles
    sc.initialise()
    its = []
    for _ in range(STEPS):
        dt = sc.time_step()
        sc.step(dt)
        sim.t += dt
        sim.step += 1
        its.append(sc.last.iterations)
    order = np.argsort(ps.id)
    fluid = ps.kind[order] == FLUID
    x = ps.pos[order] / (s * L)
    p = ps.p[order] / (1000.0 * 9.81 * s * L)
    return (sim.t / math.sqrt(s * L / 9.81), np.array(its), x, p, x[fluid, 0].max())


@pytest.fixture(scope="module")
def tight():
    """The runs with the solves converged to 1e-10, where nothing but rounding separates
    the scales."""
    return {s: dimensionless_run(EXAMPLES, s, **{"scheme.ppe.tolerance": 1e-10})
            for s in (1.0, 1e-4, 1000.0)}


@pytest.mark.parametrize("s", [1e-4, 1000.0])
def test_dam_break_is_scale_free(tight, s):
    """Dimensionless time, positions, front and pressures at 1e-4 and 1000 times the lab
    size agree with the lab run to 1e-6 (measured: 1e-12 to 8e-13; the bound leaves room
    for rounding amplified over the steps)."""
    t0, _, x0, p0, f0 = tight[1.0]
    t, _, x, p, f = tight[s]
    assert abs(t - t0) <= 1e-6 * t0
    assert abs(f - f0) <= 1e-6
    assert np.abs(x - x0).max() <= 1e-6
    assert np.abs(p - p0).max() <= 1e-6 * np.abs(p0).max()


def test_default_tolerance_takes_the_same_iterations_at_every_scale(examples):
    """With the default tolerance (1e-4) the solves at 1e-4 and 1000 times the size take the
    lab run's iterations exactly, and the dimensionless positions, front and pressures agree
    with the lab run to 1e-6 (issue 13 target 6; measured 1.5e-14 of the largest pressure,
    2e-15 in positions). The systems are equal to 1e-15; the multigrid pairing counts
    couplings within a relative 1e-9 as ties (sphkit.sph.solvers.amg.TIE), without which it
    broke the lattice's ties by rounding, aggregated each scale differently and the solves
    stopped at different points below the tolerance (7e-6 of the largest pressure)."""
    ref = dimensionless_run(examples, 1.0)
    for s in (1e-4, 1000.0):
        t, its, x, p, front = dimensionless_run(examples, s)
        assert np.array_equal(its, ref[1]), (s, its, ref[1])
        assert abs(t - ref[0]) <= 1e-6 * ref[0]
        assert np.abs(x - ref[2]).max() <= 1e-6
        assert np.abs(p - ref[3]).max() <= 1e-6 * np.abs(ref[3]).max()
        assert abs(front - ref[4]) <= 1e-6
