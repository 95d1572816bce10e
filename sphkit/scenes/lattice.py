"""Particle layouts from geometric primitives (rectangles, polygons, walls around a box).

Every layout is a square lattice of spacing dx aligned so that particle centres sit at
half-spacings from the origin: a block [0, a] x [0, b] gets centres (i + 1/2) dx, and wall
rows continue the same lattice outward, so wall and fluid particles sit dx apart across a
wall surface.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from sphkit.api.errors import ConfigError, LatticeRoundingWarning

#: a length within this fraction of a spacing of a whole number of spacings counts as whole
#: (a dx written to 6 digits, e.g. 0.0121667 m for 0.146 m / 12, is 3e-5 spacings off)
WHOLE_TOLERANCE = 1e-3

MAX_POINTS = 10**8
"""Most lattice points one layout may have (1.6 GB of positions): a dx or a geometry that
asks for more is a ConfigError before anything is allocated."""


def _g(value: float) -> str:
    return f"{value:.10g}"


def rounding_message(what: str, length: float, dx: float) -> str | None:
    """None if ``length`` (m) is a whole number of spacings ``dx`` (m) to
    :data:`WHOLE_TOLERANCE`, else a sentence naming ``what``, the length the lattice lays
    and the nearest valid values of ``what`` and of dx."""
    n = length / dx
    if not math.isfinite(n):  # an infinite length is refused where it is laid out
        return None
    k = max(int(round(n)), 1)
    if abs(n - k) <= WHOLE_TOLERANCE:
        return None
    lo, hi = max(math.floor(n), 1), max(math.ceil(n), 1)
    near = sorted({lo * dx, hi * dx})
    valid = " or ".join(f"{what} = {_g(v)}" for v in near)
    return (f"{what} = {_g(length)} m is not a whole number of particle spacings dx = "
            f"{_g(dx)} m ({n:.6g} spacings): the lattice lays {k} spacings ({_g(k * dx)} m); "
            f"the nearest valid values are {valid} m, or dx = {_g(length / k)} m")


def whole_spacings(length: float, dx: float, what: str, *, strict: bool = False) -> int:
    """The number of lattice spacings ``dx`` (m) that ``length`` (m) spans, rounded to the
    nearest whole number (at least 1). If ``length`` is not whole to :data:`WHOLE_TOLERANCE`:
    with ``strict`` a ValueError (the caller's validator turns it into a ConfigError naming
    the option), else a :class:`~sphkit.api.errors.LatticeRoundingWarning`; both name
    ``what`` (the option, e.g. ``tank_length``), the length laid and the nearest valid
    values. A warning filter that makes the warning an error (``warnings.simplefilter(
    "error", LatticeRoundingWarning)``, ``python -W error::UserWarning``) gets the
    ValueError too, so the config error names the option."""
    message = rounding_message(what, length, dx)
    if message is not None:
        if strict:
            raise ValueError(message)
        try:
            warnings.warn(message, LatticeRoundingWarning, stacklevel=2)
        except LatticeRoundingWarning:
            raise ValueError(message) from None
    n = length / dx
    return max(int(round(n)), 1) if math.isfinite(n) else 1


def lattice(x0: float, y0: float, x1: float, y1: float, dx: float) -> np.ndarray:
    """Centres (n, 2) of the cells of spacing dx that tile [x0, x1] x [y0, y1], in m."""
    if dx <= 0:
        raise ConfigError(f"dx = {dx!r}: must be > 0 (initial particle spacing, m)")
    fx, fy = (x1 - x0) / dx, (y1 - y0) / dx
    count = max(fx, 1.0) * max(fy, 1.0)
    if not count <= MAX_POINTS:  # NaN and inf included
        many = f"about {count:.3g}" if np.isfinite(count) else "an overflowing number of"
        raise ConfigError(
            f"dx = {dx:g} m over a {x1 - x0:g} x {y1 - y0:g} m region lays {many} "
            f"particles, more than "
            f"{MAX_POINTS:.0e} (sphkit.scenes.lattice.MAX_POINTS): raise dx or make the "
            "geometry smaller")
    nx = int(round(fx))
    ny = int(round(fy))
    if nx <= 0 or ny <= 0:
        return np.zeros((0, 2))
    xs = x0 + (np.arange(nx) + 0.5) * dx
    ys = y0 + (np.arange(ny) + 0.5) * dx
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel()])


def inside_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Boolean mask of points strictly inside a simple polygon (even-odd rule), vectorised."""
    v = np.asarray(vertices, dtype=float)
    x, y = points[:, 0][:, None], points[:, 1][:, None]
    x0, y0 = v[:, 0][None, :], v[:, 1][None, :]
    x1, y1 = np.roll(v[:, 0], -1)[None, :], np.roll(v[:, 1], -1)[None, :]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(crosses & (x < xint), axis=1) % 2 == 1


def distance_to_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance (m) from each point to the nearest edge of a closed polygon."""
    v = np.asarray(vertices, dtype=float)
    a = v[None, :, :]
    b = np.roll(v, -1, axis=0)[None, :, :]
    p = points[:, None, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-300),
                0.0, 1.0)
    nearest = a + t[..., None] * ab
    return np.sqrt(np.min(np.sum((p - nearest) ** 2, axis=2), axis=1))


def fill_polygon(vertices: np.ndarray, dx: float, origin: tuple[float, float] = (0.0, 0.0)
                 ) -> np.ndarray:
    """Lattice points (aligned to ``origin``) inside a polygon given by its vertices (m)."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ConfigError(f"polygon needs at least 3 (x, y) vertices; got {v.tolist()!r}")
    lo = np.floor((v.min(axis=0) - origin) / dx) * dx + origin
    hi = np.ceil((v.max(axis=0) - origin) / dx) * dx + origin
    pts = lattice(lo[0], lo[1], hi[0], hi[1], dx)
    return pts[inside_polygon(pts, v)]


def box_walls(x0: float, y0: float, x1: float, y1: float, dx: float, layers: int,
              sides: tuple[str, ...] = ("left", "bottom", "right")) -> np.ndarray:
    """Wall particles in ``layers`` rows outside the box [x0, x1] x [y0, y1] on the given
    sides ("left", "right", "bottom", "top"), corners filled where two sides meet."""
    t = layers * dx
    ext_x0 = x0 - t if "left" in sides else x0
    ext_x1 = x1 + t if "right" in sides else x1
    ext_y0 = y0 - t if "bottom" in sides else y0
    ext_y1 = y1 + t if "top" in sides else y1
    pts = lattice(ext_x0, ext_y0, ext_x1, ext_y1, dx)
    eps = 1e-9 * dx
    inner = ((pts[:, 0] > x0 + eps) & (pts[:, 0] < x1 - eps)
             & (pts[:, 1] > y0 + eps) & (pts[:, 1] < y1 - eps))
    return pts[~inner]


def remove_overlaps(points: np.ndarray, others: np.ndarray, dx: float) -> np.ndarray:
    """Points farther than dx/2 from every point of ``others``."""
    if len(points) == 0 or len(others) == 0:
        return points
    from scipy.spatial import cKDTree

    d, _ = cKDTree(others).query(points, k=1)
    return points[d > 0.5 * dx]
