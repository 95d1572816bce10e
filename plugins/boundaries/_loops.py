"""Jitted wall loops (arrays and scalars only)."""

import functools
import math

from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops
from sphkit.sph.neighbors import min_image

#: the largest d_w / d_c of the linear no-slip extrapolation (:func:`adami_loop`): a fluid
#: centroid this close to the wall surface, relative to the wall particle's depth, is taken
#: at the limit instead of amplifying its velocity further
MAX_DEPTH_RATIO = 5.0


@functools.cache
def adami_loop(kernel, no_slip, linear=False, by_material=False):
    """Wall pressure and viscous velocity extrapolated from the fluid (Adami et al. 2012):
    p_w = (sum_f p_f W_wf + g . sum_f rho_f r_wf W_wf) / sum_f W_wf,
    v_w = 2 v_prescribed - sum_f v_f W_wf / sum_f W_wf (no-slip) or the average (free-slip),
    v_prescribed = ``vpres`` (m/s, per particle: the wall's own velocity plus its prescribed
    surface velocity).

    ``linear`` (no-slip only): v_w = v_p - (d_w / d_c) (u_bar - v_p), the velocity on the line
    through v_p at the wall surface and the Shepard average u_bar at the fluid's kernel
    centroid r_c, d_w = ``depth`` (m, the wall particle's distance below the surface; <= 0:
    unknown, Adami's formula) and d_c = |r_c - r_w| - d_w the centroid's distance above it
    (the extrapolation of Morris et al. 1997, J. Comput. Phys. 136:214-226, applied to the
    Shepard average), so a linear shear is continued exactly into the wall; d_w / d_c is
    capped at MAX_DEPTH_RATIO. Adami's formula is the case d_w / d_c = 1.

    A wall also takes the material of its nearest fluid particle (for the equation of state).
    ``by_material``: the sums run over the fluid particles of that material only, so a wall
    next to air over water continues the air's pressure, not the water's hydrostatic
    pressure extrapolated upwards (a pass more over the neighbours to find the material).
    """
    ops = kernel_ops(kernel)
    w = ops.w
    support = ops.support
    cap = MAX_DEPTH_RATIO

    @jit(parallel=True)
    def adami(walls, pos, vel, vpres, rho, p, kind, material, start, index, h, px, py, gx,
              gy, vwall, depth):
        rc = support * h
        for t in prange(walls.shape[0]):
            i = walls[t]
            sw = 0.0
            sp = 0.0
            srx = 0.0
            sry = 0.0
            svx = 0.0
            svy = 0.0
            scx = 0.0
            scy = 0.0
            wmax = 0.0
            mat = material[i]
            if by_material:  # the nearest fluid particle's material first
                d2min = math.inf
                for k in range(start[i], start[i + 1]):
                    j = index[k]
                    if kind[j] != 0:
                        continue
                    dx = min_image(pos[i, 0] - pos[j, 0], px)
                    dy = min_image(pos[i, 1] - pos[j, 1], py)
                    if dx * dx + dy * dy < d2min:
                        d2min = dx * dx + dy * dy
                        mat = material[j]
            own = mat
            for k in range(start[i], start[i + 1]):
                j = index[k]
                if kind[j] != 0 or (by_material and material[j] != own):
                    continue
                dx = min_image(pos[i, 0] - pos[j, 0], px)
                dy = min_image(pos[i, 1] - pos[j, 1], py)
                r = math.sqrt(dx * dx + dy * dy)
                if r >= rc:
                    continue
                wij = w(r, h)
                sw += wij
                sp += p[j] * wij
                srx += rho[j] * dx * wij
                sry += rho[j] * dy * wij
                svx += vel[j, 0] * wij
                svy += vel[j, 1] * wij
                scx += dx * wij
                scy += dy * wij
                if wij > wmax:
                    wmax = wij
                    mat = material[j]
            if sw > 0.0:
                p[i] = (sp + gx * srx + gy * sry) / sw
                if no_slip and linear and depth[i] > 0.0:
                    dc = math.sqrt(scx * scx + scy * scy) / sw - depth[i]
                    ratio = cap if dc * cap <= depth[i] else depth[i] / dc
                    vwall[i, 0] = vpres[i, 0] - ratio * (svx / sw - vpres[i, 0])
                    vwall[i, 1] = vpres[i, 1] - ratio * (svy / sw - vpres[i, 1])
                elif no_slip:
                    vwall[i, 0] = 2.0 * vpres[i, 0] - svx / sw
                    vwall[i, 1] = 2.0 * vpres[i, 1] - svy / sw
                else:
                    vwall[i, 0] = svx / sw
                    vwall[i, 1] = svy / sw
                material[i] = mat
            else:
                p[i] = 0.0
                vwall[i, 0] = vpres[i, 0]
                vwall[i, 1] = vpres[i, 1]

    return adami


@functools.cache
def nearest_fluid_loop():
    """``nearest(rows, pos, kind, start, index, px, py, out)``: the distance (m) from each
    particle of ``rows`` to its nearest fluid neighbour in the neighbour list, or -1 if it
    has none."""

    @jit(parallel=True)
    def nearest(rows, pos, kind, start, index, px, py, out):
        for t in prange(rows.shape[0]):
            i = rows[t]
            best = -1.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                if kind[j] != 0:
                    continue
                dx = min_image(pos[i, 0] - pos[j, 0], px)
                dy = min_image(pos[i, 1] - pos[j, 1], py)
                r = math.sqrt(dx * dx + dy * dy)
                if best < 0.0 or r < best:
                    best = r
            out[t] = best

    return nearest
