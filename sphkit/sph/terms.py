"""Every physical term of sphkit's schemes, written once, as a scalar function of one pair.

Each function is ``register_jitable``: plain Python when called from Python (tests, the
reference formulas), and inlined by numba into the jitted loop that calls it, so a fused
loop stays one pass over the pair list while its formulas live here. A loop factory that
receives a term (a scheme's choice of form) inlines the term it is given, which is how the
body stage sums the reaction of exactly the terms a scheme's fluid equations use.

Conventions (2D, SI; masses per metre of width, kg/m; densities kg/m^3; viscosities Pa s):

* a is the particle whose row is written, b its neighbour; r_ab = r_a - r_b;
  grad_a W_ab = dW/dr r_ab / r (1/m^3), written ``(gwx, gwy)``; ``fr`` = dW/dr / r (<= 0,
  1/m^4); ``rdw`` = r_ab . grad_a W_ab = r dW/dr (<= 0, 1/m^2); ``r2`` = |r_ab|^2 (m^2);
  u_ab = u_a - u_b (m/s); V_b = m_b / rho_b (m^2 in 2D per m of width).
* A pressure-like term returns C (m^4 s^-2 per m^3, so that C grad_a W_ab is m/s^2): the
  pair's acceleration of a is -C grad_a W_ab. A viscous term returns K (1/s): the pair's
  acceleration of a is K u_ab. A continuity-like term returns its share of
  (1/rho_a) drho_a/dt (1/s).

Equation numbers (n) refer to REFERENCE.md, the reference paper's equations.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, NamedTuple

from numba import cloudpickle
from numba.extending import register_jitable

from sphkit.sph import neighbors

# numba keys its on-disk cache of a loop by the loop's own source file and by pickling the
# values its closure captures (globals are not part of the key). A function of an importable
# module pickles as a reference (its name), so a loop that inlines a term would keep its
# cached machine code after the term's formula changed here. Pickled by value, the terms a
# loop factory captures carry their code into the key; loop factories therefore capture the
# terms they use as local names (closure cells), never read them as module globals.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

# the plain function behind the jitted helper: a term pickled by value pickles what it calls,
# and a numba dispatcher pickles with a per-process id (the key would change in every process)
_min_image = register_jitable(getattr(neighbors.min_image, "py_func", neighbors.min_image))


# -- the neighbour walk ------------------------------------------------------------------------
@register_jitable
def pair_geometry(pos, a, b, px, py):
    """(dx, dy, r2) of r_ab = r_a - r_b for rows a, b of the (n, 2) positions ``pos`` (m),
    each component the shortest image along an axis of period ``px`` / ``py`` (0: not
    periodic); r2 = dx^2 + dy^2 (m^2)."""
    dx = _min_image(pos[a, 0] - pos[b, 0], px)
    dy = _min_image(pos[a, 1] - pos[b, 1], py)
    return dx, dy, dx * dx + dy * dy


# -- density -----------------------------------------------------------------------------------
@register_jitable
def continuity(vol_b, uxab, uyab, gwx, gwy):
    """Share of b in (1/rho_a) drho_a/dt = sum_b V_b u_ab . grad_a W_ab (1/s), the
    continuity equation in the form of Monaghan (1992) with V_b = m_b / rho_b
    (REFERENCE.md (31)-(32); exact for several densities, Colagrossi & Landrini 2003)."""
    return vol_b * (uxab * gwx + uyab * gwy)


@register_jitable
def density_diffusion(vol_b, rho_a, rho_b, fr, h, c0, delta):
    """Share of b in (1/rho_a) drho_a/dt of the delta-SPH density diffusion of Molteni &
    Colagrossi (2009), Comput. Phys. Commun. 180:861-872, eq. (8) (1/s):

    D_a = delta h c0 sum_b 2 (rho_b - rho_a) (r_ba . grad_a W_ab) / |r_ab|^2 V_b,

    with (r_ba . grad_a W_ab) / |r_ab|^2 = -fr; returns D_a's term over rho_a. ``delta``
    dimensionless (0.1 usual), ``h`` m, ``c0`` the sound speed m/s."""
    return delta * h * c0 * 2.0 * (rho_b - rho_a) * (-fr) * vol_b / rho_a


@register_jitable
def tait_pressure(rho, rho0, b, gamma, pb):
    """Tait equation of state p = B ((rho / rho0)^gamma - 1) + pb (Pa; Monaghan 1994,
    J. Comput. Phys. 110:399-406, eq. 3.1), B = rho0 c0^2 / gamma (Pa), ``pb`` a background
    pressure (Pa). gamma = 7 is evaluated by products, as exactly as the power."""
    x = rho / rho0
    if gamma == 7.0:
        x2 = x * x
        xg = x2 * x2 * x2 * x
    else:
        xg = x**gamma
    return b * (xg - 1.0) + pb


@register_jitable
def tait_density(p, rho0, b, gamma, pb):
    """Inverse of :func:`tait_pressure`: rho = rho0 ((p - pb) / B + 1)^(1 / gamma)
    (kg/m^3), with the base clipped at 0.01 (a tension below -0.99 B gives 0.01^(1/gamma)
    rho0 instead of no density at all)."""
    base = (p - pb) / b + 1.0
    if base < 0.01:
        base = 0.01
    return rho0 * base ** (1.0 / gamma)


# -- momentum ----------------------------------------------------------------------------------
@register_jitable
def pressure_quotient_mass(p, rho):
    """q = p / rho^2 (Pa m^6 / kg^2): the per-particle factor of :func:`pressure_symmetric`,
    which a loop computes once per particle instead of once per pair."""
    return p / (rho * rho)


@register_jitable
def pressure_symmetric_q(m_b, rho_a, rho_b, q_a, q_b):
    """:func:`pressure_symmetric` from the per-particle quotients q = p / rho^2 of
    :func:`pressure_quotient_mass`: C = m_b (q_a + q_b)."""
    return m_b * (q_a + q_b)


@register_jitable
def pressure_symmetric(m_b, rho_a, rho_b, p_a, p_b):
    """C = m_b (p_a / rho_a^2 + p_b / rho_b^2): the pressure gradient (grad p / rho)_a =
    sum_b C grad_a W_ab in the symmetric form of REFERENCE.md (12) and (40) (Monaghan 1992),
    which conserves momentum pairwise for any masses."""
    return pressure_symmetric_q(m_b, rho_a, rho_b, pressure_quotient_mass(p_a, rho_a),
                                pressure_quotient_mass(p_b, rho_b))


@register_jitable
def pressure_quotient_volume(p, rho):
    """q = p (Pa): the per-particle factor of :func:`pressure_volume` (the pressure itself)."""
    return p


@register_jitable
def pressure_volume_q(m_b, rho_a, rho_b, q_a, q_b):
    """:func:`pressure_volume` from the per-particle factors q = p of
    :func:`pressure_quotient_volume`: C = V_b (q_a + q_b) / rho_a."""
    return m_b / rho_b * (q_a + q_b) / rho_a


@register_jitable
def pressure_volume(m_b, rho_a, rho_b, p_a, p_b):
    """C = V_b (p_a + p_b) / rho_a, V_b = m_b / rho_b: the pressure gradient in the volume
    form (Colagrossi & Landrini 2003, J. Comput. Phys. 191:448-475) for several densities:
    equal to :func:`pressure_symmetric` for a uniform density and as conservative
    (m_a C_ab = m_b C_ba), and exact for a linear pressure across a density jump."""
    return pressure_volume_q(m_b, rho_a, rho_b, pressure_quotient_volume(p_a, rho_a),
                             pressure_quotient_volume(p_b, rho_b))


@register_jitable
def pressure_weighted_q(m_b, rho_a, rho_b, q_a, q_b):
    """:func:`pressure_weighted` from the per-particle factors q = p of
    :func:`pressure_quotient_volume`: C = 2 V_b p~_ab / rho_a."""
    return 2.0 * m_b / rho_b * (rho_b * q_a + rho_a * q_b) / ((rho_a + rho_b) * rho_a)


@register_jitable
def pressure_weighted(m_b, rho_a, rho_b, p_a, p_b):
    """C = 2 V_b p~_ab / rho_a with the density-weighted pair pressure p~_ab = (rho_b p_a +
    rho_a p_b) / (rho_a + rho_b), V_b = m_b / rho_b: the pressure gradient of the
    multiphase formulation of Adami, Hu & Adams (2013), J. Comput. Phys. 241:292-307,
    eq. (7), -(1/m_a) sum_b (V_a^2 + V_b^2) p~_ab grad_a W_ab, written for V_a = V_b (its
    value on a lattice; m_a C_ab = m_b C_ba still holds, so momentum is conserved pairwise).
    Across a large density jump p~_ab is the light particle's pressure, so the hydrostatic
    gradient of the heavy phase, which the kernel would smear over the light particles
    next to it (1000 times larger per unit mass in air over water), does not push them.
    Equal to :func:`pressure_volume` for a uniform density."""
    return pressure_weighted_q(m_b, rho_a, rho_b, pressure_quotient_volume(p_a, rho_a),
                               pressure_quotient_volume(p_b, rho_b))


@register_jitable
def viscous_harmonic(m_b, rho_a, rho_b, mu_a, mu_b, rdw, r2, eta2):
    """K = 2 V_b mu~_ab (r_ab . grad_a W_ab) / (rho_a (r_ab^2 + eta^2)) (1/s) with the
    harmonic mean mu~_ab = 2 mu_a mu_b / (mu_a + mu_b) (Adami, Hu & Adams 2013, eq. 9; Hu &
    Adams 2006), V_b = m_b / rho_b: the volume form of (21) with the viscosity of a pair
    that keeps the shear stress continuous across an interface of two viscosities (the
    arithmetic mean of :func:`viscous_volume` gives a light, thin fluid next to water
    half the water's viscosity). Equal to :func:`viscous_volume` for one viscosity; 0 if
    both viscosities are 0."""
    s = mu_a + mu_b
    if s <= 0.0:
        return 0.0
    return 4.0 * m_b / rho_b * mu_a * mu_b / s * rdw / ((r2 + eta2) * rho_a)


@register_jitable
def viscous_mass(m_b, rho_a, rho_b, mu_a, mu_b, rdw, r2, eta2):
    """K = 4 m_b (mu_a + mu_b) (r_ab . grad_a W_ab) / ((rho_a + rho_b)^2 (r_ab^2 + eta^2))
    (1/s): the viscous acceleration ((1/rho) div tau)_a = sum_b K u_ab of Morris et al.
    (1997) in the form of Shao & Lo (2003), REFERENCE.md (21); ``eta2`` = (0.1 h)^2 (m^2)
    keeps the pair finite at r -> 0."""
    rs = rho_a + rho_b
    return 4.0 * m_b * (mu_a + mu_b) * rdw / (rs * rs * (r2 + eta2))


@register_jitable
def viscous_volume(m_b, rho_a, rho_b, mu_a, mu_b, rdw, r2, eta2):
    """K = V_b (mu_a + mu_b) (r_ab . grad_a W_ab) / (rho_a (r_ab^2 + eta^2)) (1/s), V_b =
    m_b / rho_b: the volume form of (21) for several densities. Equal to
    :func:`viscous_mass` for a uniform density; across a density jump (21) scales the shear
    stress by 4 rho_a rho_b / (rho_a + rho_b)^2 and unequally on the two sides, while this
    form keeps the stress mu du/dn and m_a K_ab = m_b K_ba."""
    return m_b / rho_b * (mu_a + mu_b) * rdw / ((r2 + eta2) * rho_a)


@register_jitable
def artificial_viscosity(m_b, rho_a, rho_b, vr, r2, h, alpha, c, eta2):
    """C = m_b Pi_ab, Monaghan's (1992) artificial viscosity (Annu. Rev. Astron. Astrophys.
    30:543-574, eq. 4.2 without the quadratic term), REFERENCE.md (12):

    Pi_ab = -alpha c mu_ab / ((rho_a + rho_b) / 2), mu_ab = h min(u_ab . r_ab, 0) /
    (r_ab^2 + eta^2),

    so only approaching pairs (``vr`` = u_ab . r_ab < 0, m^2/s) are damped; ``alpha``
    dimensionless, ``c`` a sound speed (m/s), ``h`` m. The pair's acceleration of a is
    -C grad_a W_ab, like the pressure's."""
    mu_ab = h * min(vr, 0.0) / (r2 + eta2)
    return -m_b * alpha * c * mu_ab / (0.5 * (rho_a + rho_b))


# -- particle shifting -------------------------------------------------------------------------
@register_jitable
def shifting_weight(w_ab, w_dx):
    """1 + R (W_ab / W(dx))^n with R = 0.2, n = 4: the weight of b in the concentration
    gradient grad C_a = sum_b V_b (1 + R (W_ab / W(dx))^n) grad_a W_ab of Lind et al. (2012),
    J. Comput. Phys. 231:1499-1523, eq. (16) (dimensionless; ``w_ab`` = W(r_ab) and
    ``w_dx`` = W(dx), the kernel at one particle spacing, both 1/m^2)."""
    q = w_ab / w_dx
    return 1.0 + 0.2 * q * q * q * q


# -- kernel-gradient correction ----------------------------------------------------------------
@register_jitable
def renormalised_gradient(i00, i01, i10, i11, gwx, gwy):
    """(L_a^-1 grad_a W_ab): the kernel gradient corrected by the inverse ``(i00, i01; i10,
    i11)`` of the renormalisation matrix L_a = sum_b V_b (r_b - r_a) (x) grad_a W_ab of Bonet &
    Lok (1999), Comput. Methods Appl. Mech. Engrg. 180:97-115, eq. (37), so that
    sum_b V_b (f_b - f_a) L_a^-1 grad_a W_ab is exact for a linear f on any particle
    arrangement (1/m^3)."""
    return i00 * gwx + i01 * gwy, i10 * gwx + i11 * gwy


@register_jitable
def inverse_renormalisation(l00, l01, l10, l11):
    """The inverse of the renormalisation matrix L (Bonet & Lok 1999) as (i00, i01, i10,
    i11), or the identity where L is near singular (det L < (tr L)^2 / 16: a support too thin,
    as at a free surface, to invert it), which leaves the gradient uncorrected there."""
    det = l00 * l11 - l01 * l10
    tr = l00 + l11
    if det > 0.0625 * tr * tr:
        return l11 / det, -l01 / det, -l10 / det, l00 / det
    return 1.0, 0.0, 0.0, 1.0


@register_jitable
def laplacian_moment(vol_b, rdw, r2, eta2):
    """Share of b in n_a = -(1/2) sum_b V_b (r_ab . grad_a W_ab) r_ab^2 / (r_ab^2 + eta^2)
    (dimensionless): the second moment that the viscous terms (:func:`viscous_mass`) give a
    quadratic field, u_a - u_b = -grad u . r_ab - r_ab . H . r_ab / 2 with an isotropic
    arrangement, so that sum_b K u_ab = nu n_a tr H. It is 1 in the continuum; on a lattice
    at h = 1.5 dx (Wendland C2) n_a = 0.997 without eta and 0.985 with eta = 0.1 h, at every
    resolution, and dividing the viscous term by it (a scalar renormalisation of the
    Laplacian in the spirit of Bonet & Lok 1999; Fatehi & Manzari 2011, Comput. Math. Appl.
    61:482-498) removes the resolution-independent bias of eta and of the lattice sum.
    ``rdw`` 1/m^2, ``r2`` and ``eta2`` m^2, ``vol_b`` m^2."""
    return -0.5 * vol_b * rdw * r2 / (r2 + eta2)


# -- transport velocity ------------------------------------------------------------------------
@register_jitable
def transport_background(m_a, vol_a, vol_b, pb):
    """C = pb (V_a^2 + V_b^2) / m_a (m^4 s^-2 per m^3): the background-pressure acceleration
    of the transport velocity of Adami, Hu & Adams (2013), J. Comput. Phys. 241:292-307,
    eq. (13): d(u~ - u)_a/dt = -sum_b C grad_a W_ab, which moves particles from crowded to
    sparse places. ``pb`` the background pressure (Pa), ``vol_a``, ``vol_b`` = m / rho
    (m^2 per m of width), ``m_a`` kg/m. Pairwise conservative: m_a C_ab = m_b C_ba."""
    return pb * (vol_a * vol_a + vol_b * vol_b) / m_a


@register_jitable
def transport_stress(m_a, vol_a, vol_b, rho_a, rho_b, ux_a, uy_a, wx_a, wy_a, ux_b, uy_b,
                     wx_b, wy_b, gwx, gwy):
    """(ax, ay), the share of b in the acceleration of a (m/s^2) from the extra stress
    A = rho u (x) (u~ - u) of the transport-velocity formulation (Adami, Hu & Adams 2013,
    eq. 8): (1/m_a) (V_a^2 + V_b^2) (A_a + A_b)/2 . grad_a W_ab, with
    (A . grad W)_k = rho u_k (u~ - u) . grad W. ``(wx, wy)`` = u~ - u (m/s) of each particle,
    ``(ux, uy)`` its velocity (m/s), ``(gwx, gwy)`` = grad_a W_ab (1/m^3)."""
    s = 0.5 * (vol_a * vol_a + vol_b * vol_b) / m_a
    ca = s * rho_a * (wx_a * gwx + wy_a * gwy)
    cb = s * rho_b * (wx_b * gwx + wy_b * gwy)
    return ca * ux_a + cb * ux_b, ca * uy_a + cb * uy_b


# -- pressure Poisson equation -----------------------------------------------------------------
@register_jitable
def laplacian_mass(m_b, rho_a, rho_b, rdw, r2, eta2):
    """c_ab = 8 m_b |r_ab . grad_a W_ab| / ((rho_a + rho_b)^2 (r_ab^2 + eta^2)) >= 0
    (m^3 kg^-1 per m^2 of W): the Shao & Lo (2003) Laplacian, REFERENCE.md (38),
    -div(grad p / rho)_a = sum_b c_ab (p_a - p_b)."""
    rs = rho_a + rho_b
    return -8.0 * m_b * rdw / (rs * rs * (r2 + eta2))


@register_jitable
def laplacian_volume(vol_b, rho_a, rho_b, rdw, r2, eta2):
    """c_ab = 4 V_b |r_ab . grad_a W_ab| / ((rho_a + rho_b) (r_ab^2 + eta^2)) >= 0: the
    volume form of (38) for several densities, the flux form of div(grad p / rho) with the
    harmonic mean 2 / (rho_a + rho_b) of 1 / rho on the pair, so V_a c_ab = V_b c_ba. Equal
    to :func:`laplacian_mass` for a uniform density. ``vol_b`` = m_b / rho_b (m^2)."""
    return -4.0 * vol_b * rdw / ((rho_a + rho_b) * (r2 + eta2))


# -- rigid bodies ------------------------------------------------------------------------------
class MomentumTerms(NamedTuple):
    """The pressure and viscous pair terms of a scheme's momentum equation, in the
    signatures of :func:`pressure_symmetric` and :func:`viscous_mass`, and the pressure term
    split for loops: ``pressure(m_b, rho_a, rho_b, p_a, p_b)`` equals
    ``pressure_q(m_b, rho_a, rho_b, quotient(p_a, rho_a), quotient(p_b, rho_b))`` bit for
    bit, so a pair loop computes ``quotient`` once per particle and ``pressure_q`` per pair
    (a division per pair less for the mass forms). The split is optional (None): the body
    stage needs only ``pressure`` and ``viscous``."""

    pressure: Callable[..., Any]
    viscous: Callable[..., Any]
    quotient: Callable[..., Any] | None = None
    pressure_q: Callable[..., Any] | None = None


#: the mass forms: REFERENCE.md (12)/(40) and (21)
MASS_FORMS = MomentumTerms(pressure_symmetric, viscous_mass, pressure_quotient_mass,
                           pressure_symmetric_q)
#: the volume (V = m / rho) forms, for several densities
VOLUME_FORMS = MomentumTerms(pressure_volume, viscous_volume, pressure_quotient_volume,
                             pressure_volume_q)
#: the density-weighted pressure and harmonic-mean viscosity (Adami, Hu & Adams 2013), for
#: density ratios where the volume forms push the light phase (air over water)
WEIGHTED_FORMS = MomentumTerms(pressure_weighted, viscous_harmonic, pressure_quotient_volume,
                               pressure_weighted_q)


@functools.cache
def body_reaction(pressure: Callable[..., Any], viscous: Callable[..., Any] | None):
    """The force on body particle b from fluid particle f (N per m of width), as an inlinable
    function ``reaction(m_f, m_b, rho_f, rho_b, p_f, p_b, mu_f, gwx, gwy, rdw, r2, eta2,
    uxfb, uyfb) -> (fx, fy)``.

    It is the reaction -m_f a_f of the acceleration a_f = -C grad_f W_fb + K u_fb that the
    terms ``pressure`` (C) and ``viscous`` (K; None: no viscous term) give fluid particle f
    from b, so momentum is conserved pairwise with the fluid equations exactly as written.
    ``(gwx, gwy)`` = grad_f W_fb, ``rdw`` = r_fb . grad_f W_fb, u_fb = u_f - u_b^visc; the
    body particle takes mu_b = mu_f, as wall neighbours do in the fluid's viscous term.
    """

    if viscous is None:
        @register_jitable
        def reaction(m_f, m_b, rho_f, rho_b, p_f, p_b, mu_f, gwx, gwy, rdw, r2, eta2, uxfb,
                     uyfb):
            c = pressure(m_b, rho_f, rho_b, p_f, p_b)
            return m_f * c * gwx, m_f * c * gwy
    else:
        @register_jitable
        def reaction(m_f, m_b, rho_f, rho_b, p_f, p_b, mu_f, gwx, gwy, rdw, r2, eta2, uxfb,
                     uyfb):
            c = pressure(m_b, rho_f, rho_b, p_f, p_b)
            k = viscous(m_b, rho_f, rho_b, mu_f, mu_f, rdw, r2, eta2)
            return m_f * (c * gwx - k * uxfb), m_f * (c * gwy - k * uyfb)

    return reaction
