"""The pairwise WCSPH rate equations (docs/method.md section 2), in one pass.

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
shifting     dr_i     = -S h^2 sum_j [1 + R (W_ij / W(dx))^4] Vbar_ij grad_i W_ij  (per step)
             (delta+-SPH, Sun et al. 2017, with S = 4 CFL Ma; Vbar_ij = 2 m_j/(rho_i + rho_j),
             rather than their m_j/rho_j, so that m_i dr_i of a pair cancels): the
             Fickian term moves particles down their concentration gradient, the second
             (Monaghan 2000's anti-clumping weight) repels pairs closer than dx. Where the
             kernel is cut (a free surface, a solid's face: div r_i = -sum_j V_j
             r_ij.grad_i W_ij below SURFACE_DIV_R) or a neighbour's was at the last step,
             the part of dr along the normal is removed (Lind et al. 2012's (I - n n) dr),
             so that no particle is shifted out of the water or into a face, except the
             pair term: a pair closer than d = PAIR_DISTANCE dx is moved apart along its
             line by PAIR_RELAX (d - r_ij) m_j/(m_i + m_j) (a position-based form of the
             pair collision of Jandaghian, Krimi & Shakibaeinia 2021; the kernel's
             gradient, and with it the sum above, vanishes as r_ij -> 0). The normal:
             -grad C at a cut particle, else towards its cut neighbours. |dr| is capped at
             SHIFT_CAP h.

A pair whose line of sight crosses a blocking segment (a thin solid, see
`sphfem.fluid.blockers`) is skipped in all sums; a particle tries its own list
of the segments within 2h, on the pairs whose clearances allow a crossing. Body
forces (gravity, frame forces) are added by the caller.
"""

import math

import numpy as np
from numba import njit, prange

from sphfem.fluid.blockers import segment_clear_of_box, segments_cross
from sphfem.fluid.kernel import dwdr_of, w_of
from sphfem.fluid.neighbours import stencil

# div r = 2 in 2D where the kernel's support is full (2.03 on a lattice at h = 1.33 dx);
# 1.28 on a free surface's first row, 1.89 on its second
SURFACE_DIV_R = 1.5
SHIFT_CAP = 0.1  # the largest shift in one step, in h
# Pairs closer than PAIR_DISTANCE dx are moved apart along their line by PAIR_RELAX of
# the lack each step, even where the shift is projected. Not up to dx: the contact holds
# a face's layer dx/2 from the next, and a push of it into the face, which the contact
# undoes as a velocity, made a resting column on a plate gain 455 J/m.
PAIR_DISTANCE = 0.25
PAIR_RELAX = 0.25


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
    kernel,
    shift_coef,
    shift_r,
    w_dx,
    pair_distance,
    divr_prev,
    blk_seg,
    blk_begin,
    blk_end,
    blk_list,
    clearance,
    acc,
    drho,
    xsph,
    shift,
    divr,
):
    """Accumulate the rates of the fluid particles.

    The particle arrays (pos ... dyn) are in cell order; order[k] is the
    original index of sorted particle k, and original indices < n_fluid are
    fluid particles, the rest ghosts. Sorted particle k may be cut off by the blocking
    segments blk_list[blk_begin[k]:blk_end[k]] (rows of blk_seg); clearance[k] is
    its distance to them (`blockers.particle_blockers`). acc, drho, xsph, shift and divr
    (div r, for the next step's divr_prev, sorted as pos) are written at the original
    fluid indices; shift_coef = S h^2, 0 for no shifting; pair_distance = PAIR_DISTANCE dx.
    Every particle gathers from its own neighbours, so the result does not depend on the
    thread count.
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
        gcx = 0.0  # grad C = sum_j V_j grad_i W_ij
        gcy = 0.0
        shx = 0.0  # the same with the anti-clumping weight
        shy = 0.0
        px = 0.0  # the close pairs' term
        py = 0.0
        dvr = 0.0  # div r
        tx = 0.0  # towards neighbours that were cut at the last step
        ty = 0.0
        cut_near = False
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
                f = dwdr_of(kernel, r, h) / r  # grad_i W = f * r_ij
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
                wij = w_of(kernel, r, h)
                sfac = mj * inv_rhobar * wij
                sx -= sfac * du
                sy -= sfac * dw
                if delta_coef > 0.0:
                    # r_ji . grad_i W / |r|^2 = -f
                    dr += delta_coef * 2.0 * (dyn[m] - di) * (-f) * mj / rhoj
                if shift_coef > 0.0:
                    vf = mj * inv_rhobar * f
                    gcx += vf * dx
                    gcy += vf * dy
                    wr = wij / w_dx
                    wr2 = wr * wr
                    vf *= 1.0 + shift_r * wr2 * wr2
                    shx += vf * dx
                    shy += vf * dy
                    if r < pair_distance:
                        # a pair closer than pair_distance: moved apart along its line by
                        # PAIR_RELAX of the lack, shared by mass (not projected, so a pair
                        # along a face's normal parts too)
                        lack = (pair_distance - r) / r * mj / (mass[k] + mj)
                        px += lack * dx
                        py += lack * dy
                    dvr -= mj / rhoj * f * r2
                    if divr_prev[m] < SURFACE_DIV_R:
                        cut_near = True
                        tx -= wij * dx
                        ty -= wij * dy
        if shift_coef > 0.0:
            shx *= -shift_coef
            shy *= -shift_coef
            ox, oy = 0.0, 0.0
            if dvr < SURFACE_DIV_R:
                ox, oy = -gcx, -gcy
            elif cut_near:
                ox, oy = tx, ty
            nn = math.sqrt(ox * ox + oy * oy)
            if nn > 0.0:
                # the whole normal part: keeping its inward half (a particle may move into
                # the water) ratchets surface particles inwards, and a resting column on a
                # plate sank 5.4 mm/s so
                out = (shx * ox + shy * oy) / nn
                shx -= out * ox / nn
                shy -= out * oy / nn
            shx += PAIR_RELAX * px
            shy += PAIR_RELAX * py
            size = math.sqrt(shx * shx + shy * shy)
            if size > SHIFT_CAP * h:
                shx *= SHIFT_CAP * h / size
                shy *= SHIFT_CAP * h / size
            shift[i, 0] = shx
            shift[i, 1] = shy
            divr[i] = dvr
        acc[i, 0] = ax
        acc[i, 1] = ay
        drho[i] = dr
        xsph[i, 0] = eps_xsph * sx
        xsph[i, 1] = eps_xsph * sy


def allocate_rates(n):
    """Arrays that pair_rates fills for n fluid particles: acc, drho, xsph, shift, divr
    (shift 0 and div r 2, the full kernel's, when shifting is off)."""
    return np.zeros((n, 2)), np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2)), np.full(n, 2.0)
