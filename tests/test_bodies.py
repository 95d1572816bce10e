"""Rigid bodies: forces from the fluid, prescribed motion, the 1-DOF incline slide."""

import math

import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ConfigError

QUICK = {"scene.length": 3.0, "scene.dx": 0.04, "run.progress": False}


def heinrich(examples, tmp_path, name, **over):
    return sphkit.run(examples / "heinrich.toml", overrides={**QUICK, **over},
                      output=tmp_path / f"{name}.nc")


def fixed_prism_force(examples, tmp_path, dx):
    fixed = [{"name": "prescribed", "body": "prism", "times": [0.0, 10.0], "x": [0.0, 0.0],
              "y": [0.0, 0.0]}]
    ds = heinrich(examples, tmp_path, f"fixed{dx}", **{"bodies": fixed, "scene.dx": dx,
                                                       "scene.submergence": 0.1,
                                                       "run.end_time": 1.0})
    late = slice(0.5, 1.0)
    return (float(ds.prism_force_x.sel(probe_time=late).mean()),
            float(ds.prism_force_y.sel(probe_time=late).mean()), ds)


FX = -1000 * 9.81 * (0.6**2 - 0.1**2) / 2  # vertical face from 0.1 m to 0.6 m depth
FY = -1000 * 9.81 * 0.1 * 0.5  # top face 0.5 m wide at 0.1 m depth


def test_fixed_prism_feels_hydrostatic_force(examples, tmp_path):
    """A prism held still (prescribed zero displacement) with its top 0.1 m under water: the
    fluid force, averaged over 0.5-1 s after the start transient, against the hydrostatic
    pressure on its vertical face, Fx, and on its top face, Fy. The error is first order in
    dx (the faces sit within dx/2 of the lattice; measured -14.5% at dx = 0.04 m, -6.8% at
    0.02 m, see the slow test), so at dx = 0.04 the bound is 20%."""
    fx, fy, ds = fixed_prism_force(examples, tmp_path, 0.04)
    print(f"\nfixed prism dx = 0.04: Fx = {fx:.1f} N/m (hydrostatic {FX:.1f}), "
          f"Fy = {fy:.1f} N/m (hydrostatic {FY:.1f})")
    assert fx == pytest.approx(FX, rel=0.20)
    assert abs(fy - FY) < 0.20 * abs(FX)
    fluid = ds.kind.values == "fluid"
    body = ds.kind.values == "body"
    np.testing.assert_array_equal(ds.x.values[0, body], ds.x.values[-1, body])
    assert np.isfinite(ds.p.values[:, fluid]).all()


@pytest.mark.slow
def test_fixed_prism_force_converges(examples, tmp_path):
    """Halving dx halves the error of the horizontal force (first order)."""
    e = {dx: abs(fixed_prism_force(examples, tmp_path, dx)[0] / FX - 1) for dx in (0.04, 0.02)}
    print(f"\nrelative Fx error: {e}")
    assert e[0.02] < 0.1 and e[0.02] < 0.7 * e[0.04]


def test_incline_slide_follows_its_equation_and_stops_at_the_foot(examples, tmp_path):
    """Consistency: the body's speed along the slope equals the integral of
    g . t + F . t / M over the recorded (per ~step) fluid force, within 3%; it stops
    exactly at ``travel`` and stays there."""
    ds = heinrich(examples, tmp_path, "slide", **{"run.end_time": 1.2,
                                                   "run.probe_interval": 0.0005})
    t = ds.probe_time.values
    tan = np.array([math.cos(math.pi / 4), -math.sin(math.pi / 4)])
    mass = 2000.0 * np.sum(ds.kind.values == "body") * 0.04**2
    force = np.column_stack([ds.prism_force_x.values, ds.prism_force_y.values])
    vel = np.column_stack([ds.prism_velocity_x.values, ds.prism_velocity_y.values])
    speed = vel @ tan
    moving = speed > 0
    stop = np.flatnonzero(moving)[-1]
    acc = 9.81 * math.sin(math.pi / 4) + force @ tan / mass
    predicted = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * np.diff(t))])
    k = int(0.8 * stop)
    print(f"\nspeed at t = {t[k]:.3f} s: {speed[k]:.4f} m/s, integral of the 1-DOF equation "
          f"{predicted[k]:.4f} m/s")
    assert speed[k] == pytest.approx(predicted[k], rel=0.03)
    disp = np.hypot(ds.prism_displacement_x.values, ds.prism_displacement_y.values)
    assert disp[-1] == pytest.approx(0.693, abs=1e-9)
    assert np.all(speed[stop + 2:] == 0.0)
    # a heavy prism in water: slower than a free fall along the slope
    assert speed[k] < 9.81 * math.sin(math.pi / 4) * t[k]


def test_prescribed_motion_is_followed_exactly(examples, tmp_path):
    series = [{"name": "prescribed", "body": "prism", "times": [0.0, 0.05, 0.1],
               "x": [0.0, 0.01, 0.03], "y": [0.0, -0.01, -0.03]}]
    ds = heinrich(examples, tmp_path, "pres", **{"bodies": series, "run.end_time": 0.1,
                                                  "run.output_interval": 0.05,
                                                  "scene.submergence": 0.1})
    body = ds.kind.values == "body"
    shift = ds.x.values[:, body] - ds.x.values[0, body]
    np.testing.assert_allclose(shift[:, 0], [0.0, 0.01, 0.03], atol=1e-12)
    np.testing.assert_allclose(np.ptp(shift, axis=1), 0.0, atol=1e-12)  # rigid


def test_body_config_errors(examples):
    with pytest.raises(ConfigError, match="no body block of that name"):
        sphkit.engine.assembly.assemble(sphkit.load_config(
            examples / "heinrich.toml", overrides={**QUICK, "bodies": [
                {"name": "incline_slide", "body": "box", "travel": 0.5}]}))
    isph = sphkit.engine.registry.get_registry().get("scheme", "isph_three_step")
    isph.supports_bodies = False  # a scheme that does not move bodies is refused by name
    try:
        with pytest.raises(ConfigError, match="does not move rigid bodies"):
            sphkit.engine.assembly.assemble(sphkit.load_config(
                examples / "heinrich.toml",
                overrides={**QUICK, "scheme": {"name": "isph_three_step"}}))
    finally:
        isph.supports_bodies = True
    with pytest.raises(ConfigError, match="extrapolated"):
        sphkit.engine.assembly.assemble(sphkit.load_config(
            examples / "heinrich.toml", overrides={**QUICK, "boundary.name": "dynamic"}))
