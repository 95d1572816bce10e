"""Shared layout of the landslide scenes: a 45-degree-type slope from the shoreline down to a
flat bed, water at rest above it, walls under the slope, the bed and the far end."""

import math

import numpy as np

from sphkit.scenes.lattice import distance_to_polygon, fill_polygon, inside_polygon, lattice

# Coordinates: still-water level y = depth, flat bed y = 0, the slope meets the still-water
# level at x = 0 and the bed at x = depth / tan(angle); the channel ends at x = length.


def bed_profile(depth: float, angle: float, length: float, beach: float) -> np.ndarray:
    """Vertices (m) of the solid under the slope and bed, clockwise from the beach top."""
    run = depth / math.tan(math.radians(angle))
    top = depth + beach
    x_beach = -beach / math.tan(math.radians(angle))
    return np.array([[x_beach, top], [run, 0.0], [length, 0.0], [length, top]])


def layout(depth: float, angle: float, length: float, dx: float, layers: int,
           beach: float = 0.6):
    """(water, walls) lattice points: water below still level above the bed; wall rows
    under the slope and bed and at the far end (x = length)."""
    t = layers * dx
    run = depth / math.tan(math.radians(angle))
    x_beach = -beach / math.tan(math.radians(angle))
    top = depth + beach
    solid = np.array([[x_beach - t, top], [x_beach, top], [run, 0.0], [length, 0.0],
                      [length, top], [length + t, top], [length + t, -t], [x_beach - t, -t]])
    pts = fill_polygon(solid, dx)
    surface = np.array([[x_beach, top], [run, 0.0], [length, 0.0], [length, top]])
    d = distance_to_polygon(pts, np.vstack([surface, surface[::-1]]))
    # lattice points on the slope line (every one at 45 degrees) are wall: decided by the
    # distance to the line, not by the even-odd tests of fill_polygon / inside_polygon, whose
    # answer there is rounding luck (it left random one-particle holes along the slope).
    # Wall, not water: with water on the line the Heinrich prism's first fluid row sat a
    # spacing closer to the slope and its WCSPH run at dx = 0.02 m blew up at t = 0.25 s.
    water = lattice(x_beach, 0.0, length, depth, dx)
    line = on_slope(water, depth, angle, x_beach, run, dx)
    walls = pts[d < t]
    if len(walls):
        from scipy.spatial import cKDTree

        gap, _ = cKDTree(walls).query(water[line])
        walls = np.vstack([walls, water[line][gap > 0.5 * dx]])
    fluid_region = np.array([[x_beach, top], [run, 0.0], [length, 0.0], [length, top]])
    above = inside_polygon(water, np.vstack([fluid_region[:2], [[length, 0.0]],
                                             [[length, depth + 1.0]], [[x_beach, depth + 1.0]]]))
    water = water[above & ~line]
    # keep water a lattice step away from wall particles
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(walls).query(water)
    water = water[dist > 0.75 * dx]
    return water, walls


def on_slope(points: np.ndarray, depth: float, angle: float, x0: float, x1: float,
             dx: float) -> np.ndarray:
    """Points within 1e-6 dx of the slope line y = depth - x tan(angle), x0 <= x <= x1."""
    a = math.radians(angle)
    off = (points[:, 1] - (depth - points[:, 0] * math.tan(a))) * math.cos(a)
    return (np.abs(off) < 1e-6 * dx) & (points[:, 0] >= x0 - 1e-9) & (points[:, 0] <= x1 + 1e-9)


def triangle_on_slope(depth: float, angle: float, leg: float, top: float) -> np.ndarray:
    """Vertices of a right triangle whose hypotenuse lies on the slope and whose upper leg is
    horizontal at height ``top`` (m), for a slope of ``angle``; leg lengths are ``leg`` along
    x and ``leg * tan(angle)`` along y (isosceles at 45 degrees)."""
    tan = math.tan(math.radians(angle))
    x_top = (depth - top) / tan  # slope point at height top
    return np.array([[x_top, top], [x_top + leg, top], [x_top + leg, top - leg * tan]])
