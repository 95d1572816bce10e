"""The dam-break convergence statistics (sphkit.reference.dam_break) against cases with a
known answer: the mass-quantile front on lattices and layers, the running mean on linear
and periodic signals, the differences between runs at successive resolutions."""

import math

import numpy as np
import pytest

from sphkit.reference import dam_break as db
from sphkit.scenes.lattice import lattice


@pytest.mark.parametrize("n", [12, 24, 48, 96])
@pytest.mark.parametrize("q", [0.005, 0.01, 0.05])
def test_mass_front_on_the_initial_column_is_resolution_free(n, q):
    """On the initial lattice (column L x 2L, dx = L/n) the front is L (1 - q) to round-off
    at every n: the slabs tile [0, L] exactly, so the cumulative mass is linear."""
    L = 0.146
    dx = L / n
    pts = lattice(0.0, 0.0, L, 2 * L, dx)
    mass = np.full(len(pts), 1000.0 * dx * dx)
    assert db.mass_front(pts[:, 0], mass, dx, q) == pytest.approx(L * (1 - q), abs=1e-12)


def test_mass_front_of_a_thin_layer_ahead_of_a_block():
    """A block of mass 0.98 on [0, 1] and a layer of mass 0.02 spread evenly on [1, 3]: the
    1 % of mass furthest out lies in [2, 3] (0.02 over length 2 -> 0.01 over length 1), so
    the front is at x = 2 to within a particle spacing's interpolation."""
    dx = 1e-3
    block = np.arange(dx / 2, 1.0, dx)
    layer = np.arange(1.0 + dx / 2, 3.0, dx)
    x = np.concatenate([block, layer])
    m = np.concatenate([np.full(block.size, 0.98 / block.size),
                        np.full(layer.size, 0.02 / layer.size)])
    assert db.mass_front(x, m, dx, 0.01) == pytest.approx(2.0, abs=1e-9)
    # the furthest-particle statistic would say 3: the two differ by the layer's length
    assert x.max() + dx / 2 == pytest.approx(3.0)


def test_mass_front_ignores_one_particle_ahead():
    """One particle of 1/1000 of the mass sent 5 L ahead moves the furthest-particle front
    by 5 L and the q = 1 % front by less than dx (the quantile sits inside the bulk)."""
    L, n = 1.0, 30
    dx = L / n
    x = lattice(0.0, 0.0, L, L, dx)[:, 0]
    m = np.full(x.size, 1.0 / x.size)
    before = db.mass_front(x, m, dx)
    x2 = x.copy()
    x2[np.argmax(x2)] = 6.0
    assert abs(db.mass_front(x2, m, dx) - before) < dx
    assert x2.max() - x.max() > 5.0 * L - dx


def test_mass_front_rejects_a_fraction_outside_0_1():
    with pytest.raises(ValueError, match=r"q = 1\.0: must be a mass fraction in \(0, 1\)"):
        db.mass_front(np.zeros(3), np.ones(3), 0.1, 1.0)


def test_running_mean_is_exact_for_a_linear_signal():
    """The centred mean of a + b t over any window is a + b t (trapezoids are exact), and NaN
    where the window leaves the record."""
    t = np.linspace(0.0, 5.0, 501)
    f = 2.0 - 0.7 * t
    m = db.running_mean(t, f, 0.4)
    inside = (t >= 0.2 - 1e-9) & (t <= 4.8 + 1e-9)
    np.testing.assert_allclose(m[inside], f[inside], atol=1e-12)
    assert np.isnan(m[~inside]).all()


def test_running_mean_attenuates_a_sine_by_its_sinc():
    """A window of width w multiplies sin(k t) by sin(k w/2) / (k w/2): w = one period
    removes it (to the trapezoid's O(dt^2)), w = half a period leaves 2/pi of it."""
    t = np.linspace(0.0, 10.0, 20001)
    k = 2 * math.pi
    f = np.sin(k * t)
    full = db.running_mean(t, f, 1.0)
    half = db.running_mean(t, f, 0.5)
    ok = np.isfinite(full)
    assert np.abs(full[ok]).max() < 1e-6
    ok = np.isfinite(half)
    np.testing.assert_allclose(half[ok], (2 / math.pi) * f[ok], atol=1e-6)


def test_successive_differences_interpolate_each_run_to_the_grid():
    """Three straight lines f_n = 1 + (1 + 0.4/n') T on different sample times (n' = n/24):
    the largest gaps over [0, 2] are 0.4 and 0.2, both at T = 2, so the ratio is 2."""
    runs = {n: (np.linspace(0, 2, 5 + n), 1.0 + (1.0 + 0.4 * 24 / n) * np.linspace(0, 2, 5 + n))
            for n in (24, 48, 96)}
    d = db.successive_differences(runs, (0.0, 2.0))
    assert [e["pair"] for e in d] == [(24, 48), (48, 96)]
    assert [e["max"] for e in d] == pytest.approx([0.4, 0.2], rel=1e-12)
    assert [e["at"] for e in d] == pytest.approx([2.0, 2.0])
    assert db.ratios(d) == pytest.approx([2.0], rel=1e-12)


def test_successive_differences_stop_where_a_run_stopped():
    """A run that ended at T = 1.5 (an unstable one keeps its frames): the pair is compared
    up to 1.5 only, not against the constant its series would be extrapolated with."""
    t = np.linspace(0, 3, 31)
    runs = {24: (t, t.copy()), 48: (t[:16], 2 * t[:16])}
    d = db.successive_differences(runs, (0.0, 3.0))[0]
    assert d["until"] == pytest.approx(1.5)
    assert d["max"] == pytest.approx(1.5) and d["at"] == pytest.approx(1.5)
