"""Rigid bodies with isph_three_step: the Heinrich (1992) prism against its own 1-DOF
equation with the computed fluid force (the approach of tests/test_bodies.py)."""

import math

import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ConfigError

DX = 0.04
ISPH = {"name": "isph_three_step", "artificial_viscosity": 0.05}
QUICK = {"scene.length": 3.0, "scene.dx": DX, "run.progress": False, "scheme": ISPH}


def test_incline_slide_with_isph_follows_its_equation_and_stops_at_the_foot(examples,
                                                                           tmp_path):
    """The prism's speed along the slope equals the integral of g . t + F . t / M over the
    recorded fluid force within 1% (measured 0.16% at 0.8 of the slide); it stops exactly at
    ``travel`` and stays there, slower than a free fall along the slope."""
    # steps of at most 0.5 ms, as the probe interval used to impose: the 1-DOF integral of
    # the sampled force is only as fine as the steps (at the scheme's own, longer steps the
    # speed at 0.8 of the slide is 1.1195 m/s against the integral's 1.0284, 9 % apart)
    ds = sphkit.run(examples / "heinrich.toml", output=tmp_path / "isph_slide.nc",
                    overrides={**QUICK, "scheme": {**ISPH, "max_dt": 0.0005},
                               "run.end_time": 1.0, "run.probe_interval": 0.0005})
    t = ds.probe_time.values
    tan = np.array([math.cos(math.pi / 4), -math.sin(math.pi / 4)])
    mass = 2000.0 * np.sum(ds.kind.values == "body") * DX**2
    force = np.column_stack([ds.prism_force_x.values, ds.prism_force_y.values])
    speed = np.column_stack([ds.prism_velocity_x.values, ds.prism_velocity_y.values]) @ tan
    stop = np.flatnonzero(speed > 0)[-1]
    acc = 9.81 * math.sin(math.pi / 4) + force @ tan / mass
    predicted = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * np.diff(t))])
    k = int(0.8 * stop)
    print(f"\nISPH: speed at t = {t[k]:.3f} s: {speed[k]:.4f} m/s, integral of the 1-DOF "
          f"equation {predicted[k]:.4f} m/s; stops at t = {t[stop]:.3f} s")
    assert speed[k] == pytest.approx(predicted[k], rel=0.01)
    disp = np.hypot(ds.prism_displacement_x.values, ds.prism_displacement_y.values)
    assert disp[-1] == pytest.approx(0.693, abs=1e-9)
    assert np.all(speed[stop + 2:] == 0.0)
    assert speed[k] < 9.81 * math.sin(math.pi / 4) * t[k]
    assert stop < len(t) - 10  # it reached the foot before the end of the run
    fluid = ds.kind.values == "fluid"
    assert np.isfinite(ds.p.values[:, fluid]).all()


def test_isph_bodies_need_extrapolated_walls(examples):
    with pytest.raises(ConfigError, match="wall_pressure = 'ppe' with rigid bodies"):
        sphkit.engine.assembly.assemble(sphkit.load_config(examples / "heinrich.toml", overrides={
            **QUICK, "scheme": {**ISPH, "wall_pressure": "ppe", "density": "summation"}}))


def test_continuity_density_is_galilean_invariant_next_to_a_body(examples):
    """Fluid and prism translating together at one velocity: the end-of-step continuity
    density of every fluid particle whose support holds no static wall stays rho_0, those
    next to the prism included (the prism's velocity enters the continuity sum)."""
    from sphkit.api.particles import BODY, FLUID, WALL

    # without the Shepard filter, which would mix in the density of particles that move
    # towards a static wall
    over = {**QUICK, "scheme": {**ISPH, "density_filter": 0}}
    sim = sphkit.engine.assembly.assemble(sphkit.load_config(examples / "heinrich.toml",
                                                      overrides=over))
    sc = sim.scheme
    sc.initialise()
    ps, nb = sim.particles, sim.neighbors
    nb.update(ps)
    moving = np.concatenate([ps.indices(FLUID), ps.indices(BODY)])
    ps.vel[moving] = [0.7, -0.3]
    ps.vel_t[:] = ps.vel
    fluid = ps.indices(FLUID)
    ps.rho_t[:] = ps.rho  # as a step starts
    ps.rho_t[fluid] = sc._rho_ref(fluid)
    sc._continuity_after(1e-3, fluid)
    support = 2.0 * sim.h
    near_wall = np.zeros(len(ps), dtype=bool)
    near_body = np.zeros(len(ps), dtype=bool)
    for i in fluid:
        j = nb.index[nb.start[i]:nb.start[i + 1]]
        close = j[np.hypot(*(ps.pos[j] - ps.pos[i]).T) < support]
        near_wall[i] = np.any(ps.kind[close] == WALL)
        near_body[i] = np.any(ps.kind[close] == BODY)
    free = fluid[~near_wall[fluid]]
    assert near_body[free].sum() > 10
    rho0 = sc._rho_ref(free)
    assert np.max(np.abs(ps.rho[free] - rho0) / rho0) < 1e-12


@pytest.mark.slow
def test_heinrich_at_the_example_resolution_runs_with_the_defaults(examples, tmp_path):
    """examples/heinrich.toml at its dx = 0.02 m with isph_three_step's bare defaults
    (alpha = 0.25, density_relaxation = 1), 0.3 s: completed without health warnings, and
    no fluid particle faster than twice the prism's free fall along the slope at 0.3 s
    (g sin 45 t = 2.08 m/s; measured 2.98 m/s, water pushed ahead of the prism). With the
    symmetric gradient a
    bottom-row particle on the flat bed reached 0.50 m/s in the first step, 1.68 m/s in the
    second and the run blew up by 0.04 s (docs/schemes/isph.md, the bed kick)."""
    ds = sphkit.run(examples / "heinrich.toml", output=tmp_path / "heinrich.nc",
                    overrides={"run.progress": False, "run.end_time": 0.3,
                               "scheme": {"name": "isph_three_step"}})
    assert ds.attrs["status"] == "completed", ds.attrs["status"]
    fluid = ds.kind.values == "fluid"
    speed = np.hypot(ds.u.values[:, fluid], ds.v.values[:, fluid])
    print(f"\nHeinrich dx 0.02, defaults: largest fluid speed {speed.max():.3f} m/s, "
          f"status {ds.attrs['status']}")
    assert speed.max() < 2 * 9.81 * math.sin(math.pi / 4) * 0.3
