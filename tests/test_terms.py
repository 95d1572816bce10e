"""sphkit.sph.terms: each pair term against its formula written out here in plain Python, the
conservation properties the docstrings claim, the same values when numba inlines a term, and
every loop that inlines the terms against the naive pair loops of tests/naive.py and
tests/naive_isph.py (the formulas as the loops wrote them before the terms existed).

Tolerances: a scalar term and its written-out formula differ only in the order of a few
roundings (rel 1e-13); a compiled loop sums 20-40 pairs in another order than the naive
bincount and with fastmath, so the sums are compared to 1e-12 of their largest value.
"""

import math

import numpy as np
import pytest
from naive import pairs, wcsph_forces
from naive_isph import continuity as naive_continuity
from naive_isph import ppe_system, pressure_gradient
from naive_isph import viscous as naive_viscous

from sphkit.api.errors import PluginError
from sphkit.api.particles import ParticleSet
from sphkit.api.plugins import Scheme
from sphkit.engine.bodies import body_force_loop
from sphkit.engine.registry import get_registry
from sphkit.sph import terms
from sphkit.sph.jit import jit
from sphkit.sph.kernel_ops import kernel_ops
from sphkit.sph.neighbors import NeighborList
from sphkit_plugins.schemes import _isph_loops, _wcsph_loops

REG = get_registry()
KERNEL = REG.get("kernel", "cubic_spline")
H = 0.013
ETA2 = (0.1 * H) ** 2
REL = 1e-13


def approx(x):
    return pytest.approx(x, rel=REL, abs=0.0)


@pytest.fixture
def rng():
    return np.random.default_rng(12)


def pair_values(rng):
    """A random pair: masses (kg/m), densities, pressures, viscosities, a separation inside
    a support of 2 h and the kernel gradient of the cubic spline there."""
    m_a, m_b = rng.uniform(0.05, 0.2, 2)
    rho_a, rho_b = rng.uniform(900.0, 2100.0, 2)
    p_a, p_b = rng.uniform(-50.0, 5e3, 2)
    mu_a, mu_b = rng.uniform(1e-3, 1.0, 2)
    d = rng.uniform(-1.0, 1.0, 2)
    d *= rng.uniform(0.1, 1.9) * H / np.hypot(*d)
    r2 = float(d @ d)
    r = math.sqrt(r2)
    dwdr = kernel_ops(KERNEL).dwdr(r, H)
    return dict(m_a=m_a, m_b=m_b, rho_a=rho_a, rho_b=rho_b, p_a=p_a, p_b=p_b, mu_a=mu_a,
                mu_b=mu_b, dx=d[0], dy=d[1], r2=r2, r=r, fr=dwdr / r, rdw=dwdr * r,
                u=rng.normal(size=2))


# -- scalar terms against their formulas ----------------------------------------------------------
def test_pair_geometry_is_the_minimum_image(rng):
    pos = rng.uniform(0.0, 1.0, (40, 2))
    for px, py in [(0.0, 0.0), (1.0, 0.0), (1.0, 0.7)]:
        for a, b in rng.integers(0, 40, (30, 2)):
            d = pos[a] - pos[b]
            for k, per in enumerate((px, py)):
                if per > 0:  # the nearest image: |d| <= per / 2
                    d[k] -= per * round(d[k] / per)
            dx, dy, r2 = terms.pair_geometry(pos, a, b, px, py)
            assert (dx, dy) == pytest.approx(tuple(d), abs=1e-15)
            assert r2 == approx(d[0] ** 2 + d[1] ** 2)


def test_continuity_and_density_diffusion(rng):
    for _ in range(20):
        v = pair_values(rng)
        vol_b = v["m_b"] / v["rho_b"]
        gw = np.array([v["fr"] * v["dx"], v["fr"] * v["dy"]])
        ux, uy = v["u"]
        assert terms.continuity(vol_b, ux, uy, gw[0], gw[1]) == approx(vol_b * (v["u"] @ gw))
        # Molteni & Colagrossi: delta h c0 2 (rho_b - rho_a) (r_ba . grad_a W) / r^2 V_b / rho_a
        r_ba = -np.array([v["dx"], v["dy"]])
        want = (0.1 * H * 30.0 * 2.0 * (v["rho_b"] - v["rho_a"]) * (r_ba @ gw) / v["r2"]
                * vol_b / v["rho_a"])
        got = terms.density_diffusion(vol_b, v["rho_a"], v["rho_b"], v["fr"], H, 30.0, 0.1)
        assert got == approx(want)
        # diffusion: the denser neighbour raises the density
        assert np.sign(got) == np.sign(v["rho_b"] - v["rho_a"])


@pytest.mark.parametrize("gamma", [7.0, 1.0, 3.5])
def test_tait_equation_of_state_and_its_inverse(rng, gamma):
    rho0, c0, pb = 1000.0, 25.0, 120.0
    b = rho0 * c0**2 / gamma
    for rho in rng.uniform(950.0, 1050.0, 20):
        p = terms.tait_pressure(rho, rho0, b, gamma, pb)
        assert p == approx(b * ((rho / rho0) ** gamma - 1.0) + pb)
        assert terms.tait_density(p, rho0, b, gamma, pb) == pytest.approx(rho, rel=1e-14)
    assert terms.tait_pressure(rho0, rho0, b, gamma, pb) == pb
    # a tension below -0.99 B: the base is clipped at 0.01
    assert terms.tait_density(pb - 2.0 * b, rho0, b, gamma, pb) == approx(
        rho0 * 0.01 ** (1.0 / gamma))


def test_pressure_terms(rng):
    for _ in range(20):
        v = pair_values(rng)
        args = (v["rho_a"], v["rho_b"], v["p_a"], v["p_b"])
        sym = terms.pressure_symmetric(v["m_b"], *args)
        vol = terms.pressure_volume(v["m_b"], *args)
        assert sym == approx(v["m_b"] * (v["p_a"] / v["rho_a"] ** 2 + v["p_b"] / v["rho_b"] ** 2))
        assert vol == approx(v["m_b"] / v["rho_b"] * (v["p_a"] + v["p_b"]) / v["rho_a"])
        # both conserve momentum pairwise: m_a C_ab = m_b C_ba
        back = (v["rho_b"], v["rho_a"], v["p_b"], v["p_a"])
        assert v["m_a"] * sym == approx(v["m_b"] * terms.pressure_symmetric(v["m_a"], *back))
        assert v["m_a"] * vol == approx(v["m_b"] * terms.pressure_volume(v["m_a"], *back))
        # one density: the two forms are one
        same = (v["rho_a"], v["rho_a"], v["p_a"], v["p_b"])
        assert terms.pressure_volume(v["m_b"], *same) == approx(
            terms.pressure_symmetric(v["m_b"], *same))


@pytest.mark.parametrize("forms", [terms.MASS_FORMS, terms.VOLUME_FORMS], ids=["mass", "volume"])
def test_split_pressure_term_equals_the_pair_term_bit_for_bit(rng, forms):
    """A loop computes ``quotient`` once per particle and ``pressure_q`` per pair: the pair's
    C must be the very number ``pressure`` gives (exact equality, not approx), so a loop may
    use either form without moving a result."""
    for _ in range(50):
        v = pair_values(rng)
        q_a = forms.quotient(v["p_a"], v["rho_a"])
        q_b = forms.quotient(v["p_b"], v["rho_b"])
        split = forms.pressure_q(v["m_b"], v["rho_a"], v["rho_b"], q_a, q_b)
        assert split == forms.pressure(v["m_b"], v["rho_a"], v["rho_b"], v["p_a"], v["p_b"])


def test_viscous_terms(rng):
    for _ in range(20):
        v = pair_values(rng)
        args = (v["rho_a"], v["rho_b"], v["mu_a"], v["mu_b"], v["rdw"], v["r2"], ETA2)
        # eq. (21) as printed in REFERENCE.md
        want = (4 * v["m_b"] * (v["mu_a"] + v["mu_b"]) * (v["dx"] ** 2 + v["dy"] ** 2) * v["fr"]
                / ((v["rho_a"] + v["rho_b"]) ** 2 * (v["r2"] + ETA2)))
        assert terms.viscous_mass(v["m_b"], *args) == approx(want)
        assert terms.viscous_volume(v["m_b"], *args) == approx(
            v["m_b"] / v["rho_b"] * (v["mu_a"] + v["mu_b"]) * v["rdw"]
            / (v["rho_a"] * (v["r2"] + ETA2)))
        # dissipative: K <= 0, so the pair's acceleration opposes u_ab
        assert terms.viscous_mass(v["m_b"], *args) <= 0.0
        back = (v["rho_b"], v["rho_a"], v["mu_b"], v["mu_a"], v["rdw"], v["r2"], ETA2)
        for term in (terms.viscous_mass, terms.viscous_volume):
            assert v["m_a"] * term(v["m_b"], *args) == approx(v["m_b"] * term(v["m_a"], *back))
        same = (v["rho_a"], v["rho_a"], v["mu_a"], v["mu_b"], v["rdw"], v["r2"], ETA2)
        assert terms.viscous_volume(v["m_b"], *same) == approx(
            terms.viscous_mass(v["m_b"], *same))


def test_artificial_viscosity(rng):
    alpha, c = 0.1, 30.0
    for _ in range(20):
        v = pair_values(rng)
        vr = float(v["u"] @ [v["dx"], v["dy"]])
        got = terms.artificial_viscosity(v["m_b"], v["rho_a"], v["rho_b"], vr, v["r2"], H,
                                         alpha, c, ETA2)
        if vr < 0.0:
            mu_ab = H * vr / (v["r2"] + ETA2)
            want = v["m_b"] * (-alpha * c * mu_ab) / ((v["rho_a"] + v["rho_b"]) / 2)
            assert got == approx(want)
            assert got > 0.0
        else:  # receding pairs are not damped
            assert got == 0.0


def test_shifting_weight():
    w_dx = 7.0
    for w_ab in (0.0, 1.0, 7.0, 12.5):
        assert terms.shifting_weight(w_ab, w_dx) == approx(1.0 + 0.2 * (w_ab / w_dx) ** 4)
    assert terms.shifting_weight(w_dx, w_dx) == approx(1.2)


def test_transport_background(rng):
    """Adami et al. (2013) eq. (13): C = pb (V_a^2 + V_b^2) / m_a, positive (the particle is
    pushed away from its neighbour, -C grad_a W_ab points along r_ab) and m_a C_ab = m_b C_ba."""
    pb = 2.5e5
    for _ in range(20):
        v = pair_values(rng)
        vol_a, vol_b = v["m_a"] / v["rho_a"], v["m_b"] / v["rho_b"]
        c = terms.transport_background(v["m_a"], vol_a, vol_b, pb)
        assert c == approx(pb * (vol_a**2 + vol_b**2) / v["m_a"])
        push = -c * v["fr"] * np.array([v["dx"], v["dy"]])
        assert push @ [v["dx"], v["dy"]] > 0.0
        assert v["m_a"] * c == approx(v["m_b"] * terms.transport_background(v["m_b"], vol_b,
                                                                            vol_a, pb))


def test_transport_stress_is_the_tensor_formula(rng):
    """Adami et al. (2013) eq. (8): (V_a^2 + V_b^2) / m_a (A_a + A_b) / 2 . grad_a W_ab with
    the tensor A = rho u (x) (u~ - u) built by numpy, and the pair's momentum conserved:
    m_a a_ab = -m_b a_ba."""
    for _ in range(20):
        v = pair_values(rng)
        vol_a, vol_b = v["m_a"] / v["rho_a"], v["m_b"] / v["rho_b"]
        u_a, u_b, w_a, w_b = rng.normal(size=(4, 2))
        g = v["fr"] * np.array([v["dx"], v["dy"]])
        a_t = v["rho_a"] * np.outer(u_a, w_a)
        b_t = v["rho_b"] * np.outer(u_b, w_b)
        want = (vol_a**2 + vol_b**2) / v["m_a"] * 0.5 * (a_t + b_t) @ g
        got = terms.transport_stress(v["m_a"], vol_a, vol_b, v["rho_a"], v["rho_b"], *u_a,
                                     *w_a, *u_b, *w_b, *g)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
        back = terms.transport_stress(v["m_b"], vol_b, vol_a, v["rho_b"], v["rho_a"], *u_b,
                                      *w_b, *u_a, *w_a, *(-g))
        np.testing.assert_allclose(v["m_a"] * np.array(got), -v["m_b"] * np.array(back),
                                   rtol=1e-13, atol=1e-13 * v["m_a"] * np.abs(want).max())
        # no transport correction, no stress
        assert terms.transport_stress(v["m_a"], vol_a, vol_b, v["rho_a"], v["rho_b"], *u_a,
                                      0.0, 0.0, *u_b, 0.0, 0.0, *g) == (0.0, 0.0)


@jit
def _inlined_transport(x):
    out = np.empty(3)
    out[0] = terms.transport_background(x[0], x[1], x[2], x[3])
    out[1], out[2] = terms.transport_stress(x[0], x[1], x[2], x[4], x[5], x[6], x[7], x[8],
                                            x[9], x[10], x[11], x[12], x[13], x[14], x[15])
    return out


def test_compiled_transport_terms_equal_the_python_ones(rng):
    x = rng.uniform(0.5, 2.0, 16)
    np.testing.assert_allclose(_inlined_transport(x), _inlined_transport.py_func(x),
                               rtol=1e-14)


def test_renormalised_gradient_and_inverse(rng):
    """Bonet & Lok (1999): L^-1 g as a matrix product, the inverse against numpy's, and the
    identity where L is near singular (det < tr^2 / 16)."""
    for _ in range(20):
        lm = np.eye(2) + 0.3 * rng.normal(size=(2, 2))
        g = rng.normal(size=2)
        inv = terms.inverse_renormalisation(*lm.ravel())
        if np.linalg.det(lm) > np.trace(lm) ** 2 / 16:
            np.testing.assert_allclose(np.reshape(inv, (2, 2)), np.linalg.inv(lm), rtol=1e-12,
                                       atol=1e-12)
            np.testing.assert_allclose(terms.renormalised_gradient(*inv, *g),
                                       np.linalg.solve(lm, g), rtol=1e-12, atol=1e-12)
    assert terms.inverse_renormalisation(1.0, 0.0, 0.0, 0.01) == (1.0, 0.0, 0.0, 1.0)
    assert terms.inverse_renormalisation(0.0, 0.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 1.0)


def test_laplacian_moment(rng):
    """n_a's share -V_b (r . grad W) r^2 / (2 (r^2 + eta^2)) >= 0, and the moment of a fine
    lattice is 1 to 3e-3 without eta (Wendland C2, h = 1.5 dx: the lattice sum is a
    quadrature of -(1/2) int r^3 W'(r) dA = int W dA = 1, 0.9974 at this h / dx)."""
    for _ in range(10):
        v = pair_values(rng)
        vol_b = v["m_b"] / v["rho_b"]
        got = terms.laplacian_moment(vol_b, v["rdw"], v["r2"], ETA2)
        assert got == approx(-0.5 * vol_b * v["rdw"] * v["r2"] / (v["r2"] + ETA2))
        assert got >= 0.0
    wend = kernel_ops(REG.get("kernel", "wendland_c2"))
    dx = 0.01
    h = 1.5 * dx
    g = np.arange(-4, 5) * dx
    d = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    r = np.hypot(d[:, 0], d[:, 1])
    r = r[(r > 0) & (r < 2 * h)]
    n_a = sum(terms.laplacian_moment(dx * dx, wend.dwdr(x, h) * x, x * x, 0.0) for x in r)
    assert n_a == pytest.approx(1.0, abs=3e-3)
    with_eta = sum(terms.laplacian_moment(dx * dx, wend.dwdr(x, h) * x, x * x, (0.1 * h) ** 2)
                   for x in r)
    assert 0.98 < with_eta < 0.99  # eta = 0.1 h: 1.5 % low at every resolution


def test_laplacian_terms(rng):
    for _ in range(20):
        v = pair_values(rng)
        c = terms.laplacian_mass(v["m_b"], v["rho_a"], v["rho_b"], v["rdw"], v["r2"], ETA2)
        assert c == approx(8 * v["m_b"] * abs(v["fr"] * v["r2"])
                           / ((v["rho_a"] + v["rho_b"]) ** 2 * (v["r2"] + ETA2)))
        assert c >= 0.0
        vol_a, vol_b = v["m_a"] / v["rho_a"], v["m_b"] / v["rho_b"]
        cv = terms.laplacian_volume(vol_b, v["rho_a"], v["rho_b"], v["rdw"], v["r2"], ETA2)
        assert cv == approx(4 * vol_b * abs(v["rdw"]) / ((v["rho_a"] + v["rho_b"])
                                                          * (v["r2"] + ETA2)))
        # the flux that leaves a enters b: V_a c_ab = V_b c_ba
        back = terms.laplacian_volume(vol_a, v["rho_b"], v["rho_a"], v["rdw"], v["r2"], ETA2)
        assert vol_a * cv == approx(vol_b * back)
        # one density: the same coefficient
        assert terms.laplacian_volume(vol_b, v["rho_b"], v["rho_b"], v["rdw"], v["r2"],
                                      ETA2) == approx(
            terms.laplacian_mass(v["m_b"], v["rho_b"], v["rho_b"], v["rdw"], v["r2"], ETA2))


@pytest.mark.parametrize("forms", [terms.MASS_FORMS, terms.VOLUME_FORMS], ids=["mass", "volume"])
def test_body_reaction_is_the_old_body_formula(rng, forms):
    """The reaction as body_force_loop wrote it before it was built from the terms
    (fluid f, body particle b; dx = r_f - r_b, u = u_f - u_b^visc)."""
    for viscous in (None, forms.viscous):
        reaction = terms.body_reaction(forms.pressure, viscous)
        for _ in range(10):
            v = pair_values(rng)  # a = the fluid particle f, b = the body particle
            m_f, m_b, rho_f, rho_b = v["m_a"], v["m_b"], v["rho_a"], v["rho_b"]
            p_f, p_b, mu_f, fr, r2 = v["p_a"], v["p_b"], v["mu_a"], v["fr"], v["r2"]
            g_b = -fr * np.array([v["dx"], v["dy"]])  # grad_b W_bf
            if forms is terms.MASS_FORMS:
                want = -m_b * m_f * (p_b / rho_b**2 + p_f / rho_f**2) * g_b
                visc = 4 * m_b * 2 * mu_f * fr * r2 / ((rho_f + rho_b) ** 2 * (r2 + ETA2))
            else:
                want = -(m_b / rho_b) * (m_f / rho_f) * (p_b + p_f) * g_b
                visc = m_b / rho_b * 2 * mu_f * fr * r2 / (rho_f * (r2 + ETA2))
            if viscous is not None:
                want = want - m_f * visc * v["u"]
            got = reaction(m_f, m_b, rho_f, rho_b, p_f, p_b, mu_f, fr * v["dx"],
                           fr * v["dy"], v["rdw"], r2, ETA2, *v["u"])
            scale = np.abs(want).max()
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * scale)


@jit
def _inlined(pos, x):
    """Every term called from compiled code (fastmath, inlined)."""
    out = np.empty(14)
    dx, dy, r2 = terms.pair_geometry(pos, 0, 1, 0.0, 0.0)
    out[0] = r2
    out[1] = terms.continuity(x[0], x[1], x[2], x[3], x[4])
    out[2] = terms.density_diffusion(x[0], x[5], x[6], x[3], x[7], x[8], 0.1)
    out[3] = terms.tait_pressure(x[5], 1000.0, x[9], 7.0, 10.0)
    out[4] = terms.tait_density(x[9], 1000.0, 1e5, 7.0, 10.0)
    out[5] = terms.pressure_symmetric(x[0], x[5], x[6], x[9], x[10])
    out[6] = terms.pressure_volume(x[0], x[5], x[6], x[9], x[10])
    out[7] = terms.viscous_mass(x[0], x[5], x[6], x[11], x[12], x[3], r2, x[13])
    out[8] = terms.viscous_volume(x[0], x[5], x[6], x[11], x[12], x[3], r2, x[13])
    out[9] = terms.artificial_viscosity(x[0], x[5], x[6], -x[1], r2, x[7], 0.1, x[8], x[13])
    out[10] = terms.shifting_weight(x[4], x[2])
    out[11] = terms.laplacian_mass(x[0], x[5], x[6], x[3], r2, x[13])
    out[12] = terms.laplacian_volume(x[0], x[5], x[6], x[3], r2, x[13])
    out[13] = dx + dy
    return out


def test_compiled_terms_equal_the_python_ones(rng):
    pos = rng.uniform(0, 0.02, (2, 2))
    x = rng.uniform(0.5, 2.0, 14)
    x[3] = -x[3]
    x[5:7] *= 1000.0
    x[9:11] *= 1e3
    got = _inlined(pos, x)
    py = getattr(_inlined, "py_func", _inlined)(pos, x)
    np.testing.assert_allclose(got, py, rtol=1e-14)


def test_terms_pickle_by_value_and_alike_in_every_process():
    """numba keys a cached loop by pickling what its closure captures: the terms must carry
    their code into that key (an edit of a term recompiles the loops that inline it) and
    pickle to the same bytes in every process (else every process recompiles)."""
    import subprocess
    import sys

    code = ("import hashlib; from numba.core.serialize import dumps; from sphkit.sph import "
            "terms; f = terms.body_reaction(terms.pressure_volume, terms.viscous_volume); "
            "print(hashlib.sha256(dumps((terms.pair_geometry, terms.viscous_mass, f)))"
            ".hexdigest())")
    runs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout for _ in range(2)}
    assert len(runs) == 1
    from numba.core.serialize import dumps

    assert terms.viscous_mass.__code__.co_code in dumps(terms.viscous_mass)


# -- the loops that inline the terms -----------------------------------------------------------
def lattice(n=20, dx=0.01, seed=0):
    """A jittered n x n lattice, the bottom three rows walls, random state."""
    rng = np.random.default_rng(seed)
    g = (np.arange(n) + 0.5) * dx
    pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    pos += rng.uniform(-0.2, 0.2, pos.shape) * dx
    kind = np.zeros(len(pos), dtype=np.int8)
    kind[pos[:, 1] < 3 * dx] = 1
    ps = ParticleSet(pos, kind, np.zeros(len(pos)), np.full(len(pos), 1000 * dx * dx),
                     1000 + rng.uniform(-5, 5, len(pos)))
    ps.vel[:] = rng.normal(size=(len(pos), 2)) * 0.1
    ps.vel[kind == 1] = 0.0
    ps.p[:] = rng.uniform(0, 100, len(pos))
    nl = NeighborList(KERNEL.support * H, 0.003)
    nl.build(ps)
    return ps, nl


def close(a, b, tol=1e-12):
    np.testing.assert_allclose(a, b, rtol=tol, atol=tol * max(np.abs(b).max(), 1e-300))


def naive_pairs(ps):
    i, j = pairs(ps.pos, KERNEL.support * H)
    d = ps.pos[i] - ps.pos[j]
    r2 = np.sum(d * d, axis=1)
    r = np.sqrt(r2)
    dw = np.array([kernel_ops(KERNEL).dwdr(x, H) for x in r])
    return i, j, d, r2, r, dw


def bincount2(i, v, n):
    return np.column_stack([np.bincount(i, v[:, 0], n), np.bincount(i, v[:, 1], n)])


@pytest.mark.parametrize("viscous, alpha, delta, cont", [
    (False, 0.1, 0.1, False), (True, 0.05, 0.1, True)])
def test_wcsph_force_loop(viscous, alpha, delta, cont):
    ps, nl = lattice(seed=3)
    rng = np.random.default_rng(9)
    vwall = rng.normal(size=ps.vel.shape)
    mu = rng.uniform(0.001, 0.01, len(ps))
    material = (ps.pos[:, 0] > 0.12).astype(np.int16)
    acc, drho = np.zeros((len(ps), 2)), np.zeros(len(ps))
    loop = _wcsph_loops.force_loop(KERNEL, viscous, alpha > 0, delta > 0, cont)
    loop(ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu, ps.kind, material, nl.start, nl.index,
         H, 0.0, 0.0, ETA2, alpha, 20.0, delta, 0.0, -9.81, acc, drho, np.zeros((1, 4)),
         np.ones(1))
    a_ref, d_ref = wcsph_forces(KERNEL, ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu,
                                ps.kind, H, alpha, 20.0, delta, np.array([0.0, -9.81]),
                                viscous, cont, material)
    close(acc, a_ref)
    close(drho, d_ref)


def test_wcsph_transport_loop():
    """The transport-velocity pass against its formulas summed by numpy over the pairs
    (walls: w = 0, no rows written but acc_bg = 0)."""
    ps, nl = lattice(seed=4)
    rng = np.random.default_rng(5)
    n = len(ps)
    fluid = ps.kind == 0
    dvel = rng.normal(size=(n, 2)) * 0.01 * fluid[:, None]
    acc0, drho0 = rng.normal(size=(n, 2)), rng.normal(size=n)
    acc, drho, acc_bg = acc0.copy(), drho0.copy(), np.full((n, 2), np.nan)
    pb = 3e4
    _wcsph_loops.transport_loop(KERNEL)(ps.pos, ps.vel, dvel, ps.rho, ps.m, ps.kind,
                                        nl.start, nl.index, H, 0.0, 0.0, pb, acc, drho, acc_bg)
    i, j, d, r2, r, dw = naive_pairs(ps)
    gw = (dw / r)[:, None] * d
    vol = ps.m / ps.rho
    s = (vol[i] ** 2 + vol[j] ** 2) / ps.m[i]
    w = dvel[i] - dvel[j]
    d_ref = ps.rho * np.bincount(i, vol[j] * np.sum(w * gw, axis=1), n)
    a_pair = (0.5 * s)[:, None] * (
        (ps.rho[i] * np.sum(dvel[i] * gw, axis=1))[:, None] * ps.vel[i]
        + (ps.rho[j] * np.sum(dvel[j] * gw, axis=1))[:, None] * ps.vel[j])
    a_ref = bincount2(i, a_pair, n)
    bg_ref = bincount2(i, -(pb * s)[:, None] * gw, n)
    for ref in (d_ref, a_ref, bg_ref):
        ref[~fluid] = 0.0
    close(acc - acc0, a_ref, 1e-10)
    close(drho - drho0, d_ref, 1e-10)
    close(acc_bg, bg_ref)


def test_corrected_continuity_is_exact_for_a_linear_velocity():
    """With the kernel-gradient correction the continuity term of the force loop gives
    drho_a/dt = -rho_a div u exactly (to rounding) for a linear velocity field on a jittered
    lattice, at fluid particles whose support is full; uncorrected it is off by percents."""
    ps, nl = lattice(n=24, seed=7)
    ps.kind[:] = 0
    grad_u = np.array([[0.7, -1.3], [0.4, 0.2]])  # div u = 0.9 1/s
    ps.vel[:] = ps.pos @ grad_u.T
    n = len(ps)
    kinv = np.zeros((n, 4))
    _wcsph_loops.renormalisation_loop(KERNEL)(ps.pos, ps.rho, ps.m, ps.kind, nl.start,
                                              nl.index, H, 0.0, 0.0, ETA2, kinv, np.ones(n))
    inner = np.all((ps.pos > 0.06) & (ps.pos < 0.18), axis=1)
    out = {}
    for corrected in (False, True):
        acc, drho = np.zeros((n, 2)), np.zeros(n)
        _wcsph_loops.force_loop(KERNEL, False, False, False, False, corrected=corrected)(
            ps.pos, ps.vel, ps.vel, ps.rho, ps.p, ps.m, np.zeros(1), ps.kind,
            np.zeros(n, dtype=np.int16), nl.start, nl.index, H, 0.0, 0.0, ETA2, 0.0, 20.0, 0.0,
            0.0, 0.0, acc, drho, kinv, np.ones(1))
        out[corrected] = np.abs(drho / (-ps.rho * 0.9) - 1.0)[inner].max()
    assert out[True] < 1e-10
    assert out[False] > 1e-2


def test_normalised_viscous_term_is_exact_for_a_quadratic_field_on_a_lattice():
    """viscous_normalisation: on a regular lattice (Wendland C2, h = 1.5 dx, eta = 0.1 h)
    the viscous acceleration of u = (y^2, x^2) is nu tr H = (2 nu, 2 nu) to 1e-9 at full-support
    particles; plain (21) is 1.5 % low."""
    kernel = REG.get("kernel", "wendland_c2")
    dx, n1 = 0.01, 24
    h = 1.5 * dx
    g = (np.arange(n1) + 0.5) * dx
    pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    n = len(pos)
    ps = ParticleSet(pos, np.zeros(n, dtype=np.int8), np.zeros(n), np.full(n, 1000 * dx * dx),
                     np.full(n, 1000.0))
    nl = NeighborList(kernel.support * h, 0.003)
    nl.build(ps)  # may reorder the particles
    pos = ps.pos
    ps.vel[:] = np.column_stack([pos[:, 1] ** 2, pos[:, 0] ** 2])
    eta2 = (0.1 * h) ** 2
    kinv, lnorm = np.zeros((n, 4)), np.zeros(n)
    _wcsph_loops.renormalisation_loop(kernel)(ps.pos, ps.rho, ps.m, ps.kind, nl.start,
                                              nl.index, h, 0.0, 0.0, eta2, kinv, lnorm)
    mu = np.full(n, 1e-3)  # nu = 1e-6 m^2/s
    inner = np.all((pos > 3 * h) & (pos < n1 * dx - 3 * h), axis=1)
    out = {}
    for normalised in (False, True):
        acc, drho = np.zeros((n, 2)), np.zeros(n)
        _wcsph_loops.force_loop(kernel, True, False, False, False, normalised=normalised)(
            ps.pos, ps.vel, ps.vel, ps.rho, ps.p, ps.m, mu, ps.kind, np.zeros(n, dtype=np.int16),
            nl.start, nl.index, h, 0.0, 0.0, eta2, 0.0, 20.0, 0.0, 0.0, 0.0, acc, drho, kinv,
            lnorm)
        out[normalised] = acc[inner] / 2e-6 - 1.0
    assert np.abs(out[True]).max() < 1e-9
    assert -0.02 < out[False].mean() < -0.01


def test_tait_loops():
    ps, _ = lattice(seed=5)
    rho0, b, gamma, pb = np.array([1000.0]), np.array([1e5]), 7.0, 50.0
    material = np.zeros(len(ps), dtype=np.int16)
    p = np.zeros(len(ps))
    _wcsph_loops.tait_pressure_loop(ps.rho, p, material, ps.kind, rho0, b, gamma, pb, False)
    fluid = ps.kind == 0
    # (rho / rho0)^7 is 7 roundings near 1, and B (x^7 - 1) keeps their absolute error
    eps = np.finfo(float).eps
    np.testing.assert_allclose(p[fluid], b[0] * ((ps.rho[fluid] / rho0[0]) ** 7 - 1) + pb,
                               rtol=0, atol=8 * eps * b[0])
    assert np.all(p[~fluid] == 0.0)
    rho = np.zeros(len(ps))
    rows = np.flatnonzero(fluid)
    _wcsph_loops.tait_density_loop(rows, rho, p, material, rho0, b, gamma, pb)
    close(rho[rows], ps.rho[rows], 1e-14)


def test_shift_gradient_loop():
    ps, nl = lattice(seed=6)
    rows = np.flatnonzero(ps.kind == 0)
    out = np.zeros((len(rows), 2))
    dx = 0.01
    _wcsph_loops.shift_gradient_loop(KERNEL)(rows, ps.pos, ps.rho, ps.m, nl.start, nl.index,
                                             H, 0.0, 0.0, dx, out)
    i, j, d, _, r, dw = naive_pairs(ps)
    w = kernel_ops(KERNEL).w
    wr = np.array([w(x, H) for x in r])
    f = ps.m[j] / ps.rho[j] * (1 + 0.2 * (wr / w(dx, H)) ** 4) * dw / r
    close(out, bincount2(i, f[:, None] * d, len(ps))[rows])


@pytest.mark.parametrize("multiphase", [False, True], ids=["mass", "volume"])
def test_isph_viscous_loop(multiphase):
    ps, nl = lattice(seed=1)
    rng = np.random.default_rng(2)
    vwall = rng.normal(size=ps.vel.shape)
    mu = rng.uniform(0.001, 0.01, len(ps))
    rows = np.flatnonzero(ps.kind == 0)
    acc = np.zeros((len(ps), 2))
    _isph_loops.viscous_loop(KERNEL, True, True, multiphase)(
        rows, ps.pos, ps.vel, vwall, ps.rho, ps.m, mu, ps.kind, nl.start, nl.index, H, 0.0,
        0.0, ETA2, 0.1, 20.0, acc)
    if not multiphase:
        ref = naive_viscous(KERNEL, ps.pos, ps.vel, vwall, ps.rho, ps.m, mu, ps.kind, H, ETA2,
                            0.1, 20.0, True, True)
    else:
        ref = naive_viscous(KERNEL, ps.pos, ps.vel, vwall, ps.rho, ps.m, mu, ps.kind, H, ETA2,
                            0.1, 20.0, False, True)
        i, j, _, r2, r, dw = naive_pairs(ps)
        wall = ps.kind[j] != 0
        vj = np.where(wall[:, None], vwall[j], ps.vel[j])
        muj = np.where(wall, mu[i], mu[j])
        f = ps.m[j] / ps.rho[j] * (mu[i] + muj) * dw * r / (ps.rho[i] * (r2 + ETA2))
        ref = ref + bincount2(i, f[:, None] * (ps.vel[i] - vj), len(ps))
    close(acc[rows], ref[rows])


def test_isph_continuity_loop():
    ps, nl = lattice(seed=3)
    rows = np.flatnonzero(ps.kind == 0)
    drho = np.zeros(len(ps))
    _isph_loops.continuity_loop(KERNEL)(rows, ps.pos, ps.vel, ps.rho, ps.m, nl.start,
                                        nl.index, H, 0.0, 0.0, drho)
    close(drho[rows], naive_continuity(KERNEL, ps.pos, ps.vel, ps.rho, ps.m, H)[rows])


@pytest.mark.parametrize("multiphase", [False, True], ids=["mass", "volume"])
def test_isph_pressure_gradient_loop(multiphase):
    ps, nl = lattice(seed=8)
    n = len(ps)
    rows = np.flatnonzero(ps.kind == 0)
    none = np.zeros(n, dtype=np.bool_)
    out = np.zeros((n, 2))
    _isph_loops.pressure_gradient_loop(KERNEL, multiphase)(
        rows, none, False, False, none, none, ps.pos, ps.rho, ps.p, ps.m, nl.start, nl.index,
        H, 0.0, 0.0, out)
    if multiphase:
        i, j, d, _, r, dw = naive_pairs(ps)
        c = ps.m[j] / ps.rho[j] * (ps.p[i] + ps.p[j]) / ps.rho[i]
        ref = bincount2(i, (c * dw / r)[:, None] * d, n)
    else:
        ref = pressure_gradient(KERNEL, ps.pos, ps.rho, ps.p, ps.m, none, False, False, none,
                                none, H)
    close(out[rows], ref[rows])


def test_isph_ppe_assembly():
    from sphkit_plugins.schemes._isph_ppe import PressureSystem
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    ps, nl = lattice(seed=4)
    n = len(ps)
    rng = np.random.default_rng(5)
    fluid = np.flatnonzero(ps.kind == 0)
    walls = np.flatnonzero(ps.kind == 1)
    fixed = rng.choice(fluid, size=len(fluid) // 6, replace=False)
    interior = np.setdiff1d(fluid, fixed)
    rowtype = np.zeros(n, dtype=np.int8)
    rowtype[interior] = _isph_loops.LAPLACE_ROW
    rowtype[walls] = _isph_loops.EXTRAPOLATION_ROW
    pfix = np.zeros(n)
    pfix[fixed] = rng.uniform(0, 50, len(fixed))
    rowpart = np.sort(np.concatenate([interior, walls]))
    col = np.full(n, -1, dtype=np.int64)
    col[rowpart] = np.arange(len(rowpart))
    src = rng.normal(size=n) * 1e3
    system = PressureSystem(KERNEL, PPEOptions())
    system.assemble(rowpart, rowtype, col, pfix, src, ps.pos, ps.rho, ps.m, ps.kind,
                    nl.start, nl.index, H, 0.0, 0.0, ETA2, 0.0, -9.81)
    A_ref, b_ref = ppe_system(KERNEL, rowpart, rowtype, col, pfix, src, ps.pos, ps.rho, ps.m,
                              ps.kind, H, ETA2, np.array([0.0, -9.81]))
    close(system.matrix.toarray(), A_ref)
    close(system.rhs, b_ref)


def body_scene():
    """The lattice with its wall strip split: x > 0.1 m is a body (kind 2) of 2000 kg/m3."""
    ps, nl = lattice(seed=7)
    body = (ps.kind == 1) & (ps.pos[:, 0] > 0.1)
    ps.kind[body] = 2
    ps.rho[body] = 2000.0
    ps.m[body] *= 2.0
    return ps, nl, np.flatnonzero(body)


@pytest.mark.parametrize("forms", [terms.MASS_FORMS, terms.VOLUME_FORMS], ids=["mass", "volume"])
def test_body_force_loop(forms):
    ps, nl, rows = body_scene()
    rng = np.random.default_rng(3)
    vwall = rng.normal(size=ps.vel.shape) * 0.1
    mu = rng.uniform(0.001, 0.01, len(ps))
    out = np.zeros((len(rows), 2))
    body_force_loop(KERNEL, forms, True)(rows, ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu,
                                         ps.kind, nl.start, nl.index, H, 0.0, 0.0, ETA2, out)
    # the formula the loop had before the terms (b: body particle, f: fluid; d = r_b - r_f)
    i, j, d, r2, r, dw = naive_pairs(ps)
    sel = (ps.kind[i] == 2) & (ps.kind[j] == 0)
    b, f, d, r2, fr = i[sel], j[sel], d[sel], r2[sel], (dw / r)[sel]
    m, rho, p = ps.m, ps.rho, ps.p
    if forms is terms.MASS_FORMS:
        c = m[b] * m[f] * (p[b] / rho[b] ** 2 + p[f] / rho[f] ** 2)
        g = 4 * m[b] * 2 * mu[f] * fr * r2 / ((rho[f] + rho[b]) ** 2 * (r2 + ETA2))
    else:
        c = m[b] / rho[b] * m[f] / rho[f] * (p[b] + p[f])
        g = m[b] / rho[b] * 2 * mu[f] * fr * r2 / (rho[f] * (r2 + ETA2))
    force = -(c * fr)[:, None] * d - (m[f] * g)[:, None] * (ps.vel[f] - vwall[b])
    close(out, bincount2(b, force, len(ps))[rows])


def test_body_reaction_balances_the_fluid_loops():
    """Momentum: the force the body particles feel from one fluid particle is minus m_f
    times the acceleration the scheme's own loops give that particle (wcsph: the force loop,
    mass forms; isph_three_step with a body: the viscous step minus the projection's
    gradient, volume forms)."""
    ps, _, rows = body_scene()
    rng = np.random.default_rng(4)
    fluid = np.flatnonzero((ps.kind == 0) & (ps.pos[:, 0] > 0.12) & (ps.pos[:, 1] < 0.045))
    for f in rng.choice(fluid, 3, replace=False):
        keep = np.concatenate([[f], rows])
        sub = ParticleSet(ps.pos[keep], ps.kind[keep], np.zeros(len(keep)), ps.m[keep],
                          ps.rho[keep])
        sub.vel[:] = ps.vel[keep]
        sub.p[:] = ps.p[keep]
        vw = rng.normal(size=sub.vel.shape) * 0.1
        mu = rng.uniform(0.001, 0.01, len(sub))
        nl = NeighborList(KERNEL.support * H, 0.003)
        nl.build(sub)
        body = np.flatnonzero(sub.kind == 2)
        fl = np.flatnonzero(sub.kind == 0)
        none = np.zeros(len(sub), dtype=np.bool_)
        for forms in (terms.MASS_FORMS, terms.VOLUME_FORMS):
            out = np.zeros((len(body), 2))
            body_force_loop(KERNEL, forms, True)(body, sub.pos, sub.vel, vw, sub.rho, sub.p,
                                                 sub.m, mu, sub.kind, nl.start, nl.index, H,
                                                 0.0, 0.0, ETA2, out)
            acc = np.zeros((len(sub), 2))
            if forms is terms.MASS_FORMS:
                _wcsph_loops.force_loop(KERNEL, True, False, False, False)(
                    sub.pos, sub.vel, vw, sub.rho, sub.p, sub.m, mu, sub.kind,
                    np.zeros(len(sub), dtype=np.int16), nl.start, nl.index, H, 0.0, 0.0,
                    ETA2, 0.0, 20.0, 0.0, 0.0, 0.0, acc, np.zeros(len(sub)), np.zeros((1, 4)),
                    np.ones(1))
            else:
                grad = np.zeros_like(acc)
                _isph_loops.viscous_loop(KERNEL, True, False, True)(
                    fl, sub.pos, sub.vel, vw, sub.rho, sub.m, mu, sub.kind, nl.start,
                    nl.index, H, 0.0, 0.0, ETA2, 0.0, 20.0, acc)
                _isph_loops.pressure_gradient_loop(KERNEL, True)(
                    fl, none, False, False, none, none, sub.pos, sub.rho, sub.p, sub.m,
                    nl.start, nl.index, H, 0.0, 0.0, grad)
                acc -= grad
            fluid_force = sub.m[fl[0]] * acc[fl[0]]
            assert np.abs(fluid_force).max() > 0
            np.testing.assert_allclose(out.sum(axis=0), -fluid_force, rtol=1e-12,
                                       atol=1e-12 * np.abs(fluid_force).max())


# -- the body stage takes the scheme's terms ---------------------------------------------------
def test_schemes_declare_the_terms_their_loops_inline():
    from sphkit.api.plugins import Needs

    wcsph = REG.get("scheme", "wcsph")
    isph = REG.get("scheme", "isph_three_step")
    needs = Needs(viscous=True, strain_rate=False, multi_material=False, bodies=True,
                  periodic=(False, False), walls=True)
    assert wcsph.body_terms(wcsph.Options(), needs) is _wcsph_loops.MOMENTUM_TERMS
    assert isph.body_terms(isph.Options(), needs) == terms.VOLUME_FORMS
    plain = Needs(viscous=True, strain_rate=False, multi_material=False, bodies=False,
                  periodic=(False, False), walls=True)
    assert isph.body_terms(isph.Options(), plain) == terms.MASS_FORMS
    assert _isph_loops.momentum_terms(True) == terms.VOLUME_FORMS
    assert not hasattr(Scheme, "volume_forms")

    class NoTerms(Scheme):
        name = "no_terms"
        supports_bodies = True

    with pytest.raises(PluginError, match="no_terms.*body_terms"):
        NoTerms.body_terms(None, needs)


def test_a_changed_term_changes_the_body_force():
    """A scheme that declares another pressure term gets the body reaction of that term."""
    ps, nl, rows = body_scene()
    mu = np.full(len(ps), 1e-3)
    base = np.zeros((len(rows), 2))
    doubled = np.zeros((len(rows), 2))
    args = (rows, ps.pos, ps.vel, ps.vel, ps.rho, ps.p, ps.m, mu, ps.kind, nl.start, nl.index,
            H, 0.0, 0.0, ETA2)
    body_force_loop(KERNEL, terms.MASS_FORMS, False)(*args, base)
    body_force_loop(KERNEL, terms.MomentumTerms(_twice_symmetric, terms.viscous_mass), False)(
        *args, doubled)
    close(doubled, 2.0 * base, 1e-14)


from numba.extending import register_jitable  # noqa: E402


@register_jitable
def _twice_symmetric(m_b, rho_a, rho_b, p_a, p_b):
    return 2.0 * terms.pressure_symmetric(m_b, rho_a, rho_b, p_a, p_b)


def test_wcsph_artificial_viscosity_off_at_walls_removes_only_the_wall_pairs():
    """``artificial_walls=False`` changes the force loop's accelerations by exactly the
    Monaghan term of the fluid-wall pairs, -sum_(b wall) m_b Pi_ab grad_a W_ab (numpy over
    the pairs), and leaves the density rates as they are."""
    ps, nl = lattice(seed=3)
    vwall = np.zeros_like(ps.vel)
    mu = np.full(len(ps), 0.001)
    material = np.zeros(len(ps), dtype=np.int16)
    alpha, c0 = 0.1, 20.0
    out = {}
    for walls in (True, False):
        acc, drho = np.zeros((len(ps), 2)), np.zeros(len(ps))
        loop = _wcsph_loops.force_loop(KERNEL, True, True, True, False, artificial_walls=walls)
        loop(ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu, ps.kind, material, nl.start,
             nl.index, H, 0.0, 0.0, ETA2, alpha, c0, 0.1, 0.0, -9.81, acc, drho,
             np.zeros((1, 4)), np.ones(1))
        out[walls] = acc, drho
    i, j, d, r2, r, dw = naive_pairs(ps)
    keep = (ps.kind[i] == 0) & (ps.kind[j] == 1)
    i, j, d, r2, r, dw = i[keep], j[keep], d[keep], r2[keep], r[keep], dw[keep]
    vr = np.sum((ps.vel[i] - ps.vel[j]) * d, axis=1)
    mu_ab = H * np.minimum(vr, 0.0) / (r2 + ETA2)
    c = -ps.m[j] * alpha * c0 * mu_ab / (0.5 * (ps.rho[i] + ps.rho[j]))
    wall_av = bincount2(i, -(c * dw / r)[:, None] * d, len(ps))
    assert np.abs(wall_av).max() > 0  # the lattice has approaching fluid-wall pairs
    close(out[True][0] - out[False][0], wall_av, 1e-9)
    np.testing.assert_array_equal(out[True][1], out[False][1])
