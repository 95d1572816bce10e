"""Jitted wall loops (arrays and scalars only)."""

import functools
import math

from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops
from sphkit.sph.neighbors import min_image


@functools.cache
def adami_loop(kernel, no_slip):
    """Wall pressure and viscous velocity extrapolated from the fluid (Adami et al. 2012):
    p_w = (sum_f p_f W_wf + g . sum_f rho_f r_wf W_wf) / sum_f W_wf,
    v_w = 2 v_prescribed - sum_f v_f W_wf / sum_f W_wf (no-slip) or the average (free-slip),
    v_prescribed = ``vpres`` (m/s, per particle: the wall's own velocity plus its prescribed
    surface velocity).
    A wall also takes the material of its nearest fluid particle (for the equation of state).
    """
    ops = kernel_ops(kernel)
    w = ops.w
    support = ops.support

    @jit(parallel=True)
    def adami(walls, pos, vel, vpres, rho, p, kind, material, start, index, h, px, py, gx,
              gy, vwall):
        rc = support * h
        for t in prange(walls.shape[0]):
            i = walls[t]
            sw = 0.0
            sp = 0.0
            srx = 0.0
            sry = 0.0
            svx = 0.0
            svy = 0.0
            wmax = 0.0
            mat = material[i]
            for k in range(start[i], start[i + 1]):
                j = index[k]
                if kind[j] != 0:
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
                if wij > wmax:
                    wmax = wij
                    mat = material[j]
            if sw > 0.0:
                p[i] = (sp + gx * srx + gy * sry) / sw
                if no_slip:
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
