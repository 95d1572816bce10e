"""The example package's plugins pass sphkit's conformance kit, are found through their entry
point, and reproduce the physics they claim."""

import math

import numpy as np
import pytest
from sphkit_example_plugins import Casson, QuinticSpline, SloshingTank
from sphkit_example_plugins.sloshing import sloshing_frequency

from sphkit.engine.registry import get_registry
from sphkit.testing import kernel_checks, rheology_checks


@pytest.mark.parametrize("check", rheology_checks(Casson))
def test_casson_kit(check):
    check()


@pytest.mark.parametrize("check", kernel_checks(QuinticSpline))
def test_quintic_kit(check):
    check()


def test_found_through_the_entry_point():
    reg = get_registry()
    assert reg.get("rheology", "casson") is Casson
    assert reg.get("kernel", "quintic_spline") is QuinticSpline
    assert reg.get("scene", "sloshing_tank") is SloshingTank


def test_casson_rest_viscosity_is_the_regularised_limit():
    p = Casson.Options(**Casson.example_params)
    mu0 = (math.sqrt(p.mu_c) + math.sqrt(p.tau_y * p.m)) ** 2
    assert Casson.viscosity(np.array([0.0, 1e-14]), p) == pytest.approx(mu0, rel=1e-6)


def test_casson_stress_is_casson_at_large_rates():
    # sqrt(tau) = sqrt(tau_y) + sqrt(mu_c g) once exp(-sqrt(m g)) is negligible
    p = Casson.Options(**Casson.example_params)
    g = np.array([10.0, 100.0, 1000.0])
    tau = Casson.viscosity(g, p) * g
    assert np.sqrt(tau) == pytest.approx(np.sqrt(p.tau_y) + np.sqrt(p.mu_c * g), rel=1e-12)


SLOSHING = {
    "run": {"end_time": 1.0, "output_interval": 0.5, "probe_interval": 0.005},
    "scene": {"name": "sloshing_tank", "dx": 0.02, "amplitude": 0.05},
    "scheme": {"name": "wcsph"},
    "kernel": {"name": "cubic_spline", "h_over_dx": 1.3},
    "boundary": {"name": "dummy_particles"},
    "materials": [{"name": "water", "density": 1000.0,
                   "rheology": {"model": "newtonian", "mu": 1e-3}}],
}


def _period_from_crossings(t, c):
    """Twice the time between the first two zero crossings of c(t) (linear interpolation)."""
    i = np.flatnonzero(np.diff(np.sign(c)) != 0)[:2]
    tz = t[i] - c[i] * (t[i + 1] - t[i]) / (c[i + 1] - c[i])
    return 2.0 * (tz[1] - tz[0])


def _sloshing(tmp_path, scheme):
    import sphkit
    from sphkit.engine.config import validate_config

    cfg = validate_config({**SLOSHING, "scheme": {"name": scheme}})
    return sphkit.run(cfg, tmp_path / f"slosh_{scheme}.nc", progress=False)


@pytest.mark.parametrize("scheme", ["wcsph", "edac"])
def test_sloshing_period_matches_linear_theory(tmp_path, scheme):
    """First-mode sloshing, W = 1 m, H = 0.5 m, a = 0.05 m, 25 particles deep: the centre of
    mass oscillates with the linear-theory period 2 pi / sqrt(g k tanh(k H)) = 1.182 s.
    Measured 1.168 s (-1.2 %) with WCSPH and 1.162 s (-1.7 %) with EDAC: a/H = 0.1 (finite
    amplitude) and the coarse lattice account for a few per cent, so 3 % is the bound."""
    ds = _sloshing(tmp_path, scheme)
    period = _period_from_crossings(ds.probe_time.values, ds.centre_of_mass_x.values)
    theory = 2 * math.pi / sloshing_frequency(1.0, 0.5, 9.81)
    assert theory == pytest.approx(1.1818, abs=1e-4)
    assert period == pytest.approx(theory, rel=0.03)
    if scheme == "edac":
        # EDAC's pressure diffusion removes the acoustic noise of a Tait pressure: in slow
        # sloshing p stays near hydrostatic, never in tension. Measured at t = 1 s: fluid
        # pressures 54 Pa to 5230 Pa (WCSPH: -2533 Pa to 6423 Pa); rho g H = 4905 Pa.
        p = ds.p.isel(time=-1).values[ds.kind.values == "fluid"]
        rho_g_h = 1000.0 * 9.81 * 0.5
        assert p.min() > -0.05 * rho_g_h
        assert p.max() < 1.2 * rho_g_h
