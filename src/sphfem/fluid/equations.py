"""The pairwise WCSPH rate equations (METHOD.md section 2), in one pass.

For each fluid particle i and neighbour j (fluid or ghost), with
r_ij = r_i - r_j, v_ij = v_i - v_j and grad W = dW/dr r_ij/|r_ij|:

continuity   drho_i/dt = sum_j m_j v_ij . grad_i W_ij
             (+ delta-SPH: delta h c0 sum_j 2 (d_j - d_i) (r_ji . grad_i W_ij)/|r_ij|^2 m_j/rho_j,
              d = rho - rho_hydrostatic, Molteni & Colagrossi 2009 with the
              hydrostatic correction of Fourtakas et al. 2019)
momentum     dv_i/dt  = -sum_j m_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i W_ij
             Pi_ij = (-alpha cbar mu + beta mu^2)/rhobar when v_ij.r_ij < 0,
             mu = h v_ij.r_ij / (r_ij^2 + eta2 h^2)
XSPH         dr_i/dt  = v_i + eps sum_j m_j/rhobar (v_j - v_i) W_ij

A pair whose line of sight crosses a blocking segment (a thin solid, see
`sphfem.fluid.blockers`) is skipped in all sums; a particle tries its own list
of the segments within 2h, on the pairs whose clearances allow a crossing. Body
forces (gravity, frame forces) are added by the caller.
"""

import math

import numpy as np
from numba import njit, prange

from sphfem.fluid.blockers import segment_clear_of_box, segments_cross
from sphfem.fluid.kernel import kernel_dwdr, kernel_w
from sphfem.fluid.neighbours import stencil


@njit(cache=True, parallel=True, fastmath=True)
def pair_rates(
    pos,
    vel,
    rho,
    pres,
    mass,
    sound,
    dyn,
    order,
    n_fluid,
    cell_start,
    x0,
    y0,
    cell_size,
    nx,
    ny,
    reach,
    h,
    alpha,
    beta,
    eta2,
    eps_xsph,
    delta_coef,
    blk_seg,
    blk_begin,
    blk_end,
    blk_list,
    clearance,
    acc,
    drho,
    xsph,
):
    """Accumulate the rates of the fluid particles.

    The particle arrays (pos ... dyn) are in cell order; order[k] is the
    original index of sorted particle k, and original indices < n_fluid are
    fluid particles, the rest ghosts. Sorted particle k may be cut off by the blocking
    segments blk_list[blk_begin[k]:blk_end[k]] (rows of blk_seg); clearance[k] is
    its distance to them (`blockers.particle_blockers`). acc, drho and xsph are written at the
    original fluid indices. Every particle gathers from its own neighbours,
    so the result does not depend on the thread count.
    """
    n = pos.shape[0]
    r2max = 4.0 * h * h
    eta2h2 = eta2 * h * h
    touching = 1.0 + 1e-9  # so that a touching pair, d_i + d_j = r_ij, is tried
    for k in prange(n):
        i = order[k]
        if i >= n_fluid:
            continue
        xi, yi = pos[k, 0], pos[k, 1]
        ui, wi = vel[k, 0], vel[k, 1]
        rhoi = rho[k]
        pi_rho2 = pres[k] / (rhoi * rhoi)
        ci = sound[k]
        di = dyn[k]
        ax = 0.0
        ay = 0.0
        dr = 0.0
        sx = 0.0
        sy = 0.0
        jx0, jx1, jy0, jy1 = stencil(xi, yi, x0, y0, cell_size, nx, ny, reach)
        # blocking segments that could cut a pair of this particle (usually none)
        b0, b1 = blk_begin[k], blk_end[k]
        clear_i = clearance[k]
        for jy in range(jy0, jy1 + 1):
            # the cells of a stencil row are contiguous in cell order
            for m in range(cell_start[jy * nx + jx0], cell_start[jy * nx + jx1 + 1]):
                if m == k:
                    continue
                dx = xi - pos[m, 0]
                dy = yi - pos[m, 1]
                r2 = dx * dx + dy * dy
                if r2 >= r2max or r2 == 0.0:
                    continue
                # a segment cutting the pair is d_i from i and d_j from j along it
                if b1 > b0 and clear_i + clearance[m] <= touching * math.sqrt(r2):
                    blocked = False
                    # the pair's box, to pass over segments clear of it cheaply
                    pxlo, pxhi = min(xi, pos[m, 0]), max(xi, pos[m, 0])
                    pylo, pyhi = min(yi, pos[m, 1]), max(yi, pos[m, 1])
                    for q in range(b0, b1):
                        sg = blk_list[q]
                        if segment_clear_of_box(blk_seg, sg, pxlo, pxhi, pylo, pyhi):
                            continue
                        if segments_cross(
                            xi,
                            yi,
                            pos[m, 0],
                            pos[m, 1],
                            blk_seg[sg, 0],
                            blk_seg[sg, 1],
                            blk_seg[sg, 2],
                            blk_seg[sg, 3],
                        ):
                            blocked = True
                            break
                    if blocked:
                        continue
                r = math.sqrt(r2)
                f = kernel_dwdr(r, h) / r  # grad_i W = f * r_ij
                du = ui - vel[m, 0]
                dw = wi - vel[m, 1]
                mj = mass[m]
                rhoj = rho[m]
                vdotr = du * dx + dw * dy
                dr += mj * vdotr * f
                # Pi_ij acts on approaching pairs only; min() instead of a branch,
                # which a disordered flow would mispredict half of the time
                mu = h * min(vdotr, 0.0) / (r2 + eta2h2)
                inv_rhobar = 2.0 / (rhoi + rhoj)
                cbar = 0.5 * (ci + sound[m])
                visc = (-alpha * cbar * mu + beta * mu * mu) * inv_rhobar
                coef = -mj * (pi_rho2 + pres[m] / (rhoj * rhoj) + visc) * f
                ax += coef * dx
                ay += coef * dy
                wij = kernel_w(r, h)
                sfac = mj * inv_rhobar * wij
                sx -= sfac * du
                sy -= sfac * dw
                if delta_coef > 0.0:
                    # r_ji . grad_i W / |r|^2 = -f
                    dr += delta_coef * 2.0 * (dyn[m] - di) * (-f) * mj / rhoj
        acc[i, 0] = ax
        acc[i, 1] = ay
        drho[i] = dr
        xsph[i, 0] = eps_xsph * sx
        xsph[i, 1] = eps_xsph * sy


def allocate_rates(n):
    """Arrays that pair_rates fills for n fluid particles."""
    return np.zeros((n, 2)), np.zeros(n), np.zeros((n, 2))
