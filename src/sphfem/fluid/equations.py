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
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from sphfem.fluid.blockers import segment_clear_of_box, segments_cross
from sphfem.fluid.kernel import dwdr_of, w_of
from sphfem.fluid.neighbours import stencil
from sphfem.fluid.pair_terms import (
    anti_clumping,
    artificial_viscosity,
    concentration_weight,
    continuity,
    density_diffusion,
    divergence_of_position,
    momentum,
    pair_lack,
    xsph_weight,
)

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


class PairParameters(NamedTuple):
    """The scheme's constants as the pair loop takes them."""

    h: float
    alpha: float  # artificial viscosity
    beta: float
    eta2h2: float  # eta^2 h^2
    xsph: float  # XSPH's epsilon
    delta_coef: float  # delta-SPH's delta h c0 (0: off)
    kernel: int  # sphfem.fluid.kernel.KERNELS
    shift_coef: float  # the shifting's S h^2 (0: no shifting)
    shift_r: float  # R, its anti-clumping weight
    w_dx: float  # W(dx)
    pair_distance: float  # PAIR_DISTANCE dx


class Blocking(NamedTuple):
    """The segments that may cut the pairs of each sorted particle k: rows
    list[begin[k]:end[k]] of seg (ax, ay, bx, by), at distance clearance[k] from it
    (`blockers.particle_blockers`)."""

    seg: np.ndarray
    begin: np.ndarray
    end: np.ndarray
    list: np.ndarray
    clearance: np.ndarray


class Rates(NamedTuple):
    """What pair_rates writes, at the fluid particles' original indices."""

    acc: np.ndarray  # dv/dt, body forces excluded
    drho: np.ndarray  # drho/dt
    xsph: np.ndarray  # the XSPH velocity correction
    shift: np.ndarray  # the step's displacement by shifting (0 without)
    divr: np.ndarray  # div r (the next step's surface test; 2 without shifting)


@njit(cache=True, inline="always")
def blocked_pair(xi, yi, xj, yj, blocking, k, m):
    """True when a segment of particle k's blocking list crosses the pair's line of sight
    (only tried where the two clearances allow a crossing: a segment cutting the pair is
    d_i from i and d_j from j along it; touching by a hair counts)."""
    b0, b1 = blocking.begin[k], blocking.end[k]
    if b1 <= b0:
        return False
    dx, dy = xi - xj, yi - yj
    if blocking.clearance[k] + blocking.clearance[m] > (1.0 + 1e-9) * math.sqrt(dx * dx + dy * dy):
        return False
    seg = blocking.seg
    # the pair's box, to pass over segments clear of it cheaply
    pxlo, pxhi = min(xi, xj), max(xi, xj)
    pylo, pyhi = min(yi, yj), max(yi, yj)
    for q in range(b0, b1):
        sg = blocking.list[q]
        if segment_clear_of_box(seg, sg, pxlo, pxhi, pylo, pyhi):
            continue
        if segments_cross(xi, yi, xj, yj, seg[sg, 0], seg[sg, 1], seg[sg, 2], seg[sg, 3]):
            return True
    return False


@njit(cache=True, parallel=True, fastmath=True)
def pair_rates(f, grid, prm, blocking, out):
    """Accumulate the rates of the fluid particles of the field f (solver.ParticleField:
    arrays in cell order; f.order[k] is the original index of sorted particle k, and
    original indices < f.n_fluid are fluid particles, the rest ghosts) into out (Rates),
    with the cell grid's search tuple `grid`, the constants prm (PairParameters) and
    the blocking segments (Blocking). Every particle gathers from its own neighbours,
    so the result does not depend on the thread count.
    """
    x0, y0, cell_size, nx, ny, reach = grid
    pos, vel, rho, pres, mass, sound, dyn = f.pos, f.vel, f.rho, f.pres, f.mass, f.sound, f.dyn
    order, cell_start, divr_prev, n_fluid = f.order, f.cell_start, f.divr_prev, f.n_fluid
    # the outputs unpacked before the parallel loop: written through the tuple's fields
    # inside it, Numba's parallel loop left them unwritten
    acc, drho, xsph, shift, divr = out
    h, kernel, xsph_eps = prm.h, prm.kernel, prm.xsph
    shifting = prm.shift_coef > 0.0
    n = pos.shape[0]
    r2max = 4.0 * h * h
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
                if blocked_pair(xi, yi, pos[m, 0], pos[m, 1], blocking, k, m):
                    continue
                r = math.sqrt(r2)
                fr = dwdr_of(kernel, r, h) / r  # grad_i W = fr * r_ij
                du = ui - vel[m, 0]
                dw = wi - vel[m, 1]
                mj = mass[m]
                rhoj = rho[m]
                vdotr = du * dx + dw * dy
                dr += continuity(mj, vdotr, fr)
                inv_rhobar = 2.0 / (rhoi + rhoj)
                cbar = 0.5 * (ci + sound[m])
                visc = artificial_viscosity(
                    vdotr, r2, h, prm.eta2h2, prm.alpha, prm.beta, cbar, inv_rhobar
                )
                coef = momentum(mj, pi_rho2, pres[m], rhoj, visc, fr)
                ax += coef * dx
                ay += coef * dy
                wij = w_of(kernel, r, h)
                sfac = xsph_weight(mj, inv_rhobar, wij)
                sx -= sfac * du
                sy -= sfac * dw
                if prm.delta_coef > 0.0:
                    dr += density_diffusion(prm.delta_coef, di, dyn[m], fr, mj, rhoj)
                if shifting:
                    vf = concentration_weight(mj, inv_rhobar, fr)
                    gcx += vf * dx
                    gcy += vf * dy
                    vf *= anti_clumping(wij, prm.w_dx, prm.shift_r)
                    shx += vf * dx
                    shy += vf * dy
                    if r < prm.pair_distance:
                        # moved apart along the pair's line (not projected, so a pair
                        # along a face's normal parts too)
                        lack = pair_lack(prm.pair_distance, r, mass[k], mj)
                        px += lack * dx
                        py += lack * dy
                    dvr += divergence_of_position(mj, rhoj, fr, r2)
                    if divr_prev[m] < SURFACE_DIV_R:
                        cut_near = True
                        tx -= wij * dx
                        ty -= wij * dy
        if shifting:
            shx *= -prm.shift_coef
            shy *= -prm.shift_coef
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
                normal_part = (shx * ox + shy * oy) / nn
                shx -= normal_part * ox / nn
                shy -= normal_part * oy / nn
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
        xsph[i, 0] = xsph_eps * sx
        xsph[i, 1] = xsph_eps * sy


def allocate_rates(n) -> Rates:
    """The arrays pair_rates fills for n fluid particles (shift 0 and div r 2, the full
    kernel's, when shifting is off)."""
    return Rates(np.zeros((n, 2)), np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2)), np.full(n, 2.0))
