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

How the loop runs (docs/performance.md): each pair is taken once, and its terms go to
both particles (each is the other's with i and j swapped, r_ji = -r_ij, v_ji = -v_ij):
a particle finds the pairs of its half stencil, the rest of its own row of cells and
the rows above (cells are numbered row by row). It gathers their indices (within 2h)
into its thread's scratch, writing every candidate and keeping it by advancing a
count, with no branch on the distance for the flow's disorder to mispredict; then
copies what the terms read of them side by side, sums over them in one branch-free
loop that the compiler vectorises (four pairs at once with AVX2), and adds each
second particle's terms to its sums. Threads take bands of columns of cells, the even
bands at once, then the odd, so that no two add to the same particle at once, and every
particle's sums are added in the same order whatever the thread count: the rates are
the same bit for bit with any number of threads. The loop is compiled for each kernel,
with or without shifting and delta-SPH: a switch read at run time kept it from
vectorising. Quotients of one particle (P/rho^2, m/rho) are taken once a particle, not
once a pair.

A pair whose line of sight crosses a blocking segment (a thin solid, see
`sphfem.fluid.blockers`) is skipped in all sums; a particle tries its own list
of the segments within 2h, on the pairs whose clearances allow a crossing. Body
forces (gravity, frame forces) are added by the caller.
"""

import functools
import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from sphfem.compiled import FASTMATH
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


# The pairs a particle gathers at once (about 12 in its half stencil within 2h at
# h = 1.33 dx); a particle with more sums them in batches.
BATCH = 96
# A thread's scratch, a row each of what the pair terms read of one batch of pairs, and
# the kernel's f = (dW/dr)/|r_ij| and W_ij that a recording loop keeps (below)
DX, DY, R2, DU, DW, MASS, RHO, P_RHO2, SOUND, DYN, VOL, DIVR, FR, WIJ = range(14)
SCRATCH_ROWS = 14
# A recorded pair's geometry, one row a pair: r_ij (x, y), |r_ij|^2, f, W_ij
GX, GY, GR2, GF, GW = range(5)
GEOMETRY = 5
# A particle's record, one row of RECORD a particle, as its neighbours read it
R_U, R_W, R_MASS, R_RHO, R_P_RHO2, R_SOUND, R_VOL, R_DIVR = range(8)
RECORD = 8


@njit(cache=True, inline="always")
def write_record(rec, k, vel, mass, rho, pres, sound, last):
    """Particle k's row of `rec` (R_U ... R_VOL), with the quotients P / rho^2 and m / rho
    taken once a particle, and `last` in its last place (the pair loop's div r at the
    last step; dual time stepping's acoustic loop keeps delta-SPH's dyn there)."""
    rec[k, R_U] = vel[k, 0]
    rec[k, R_W] = vel[k, 1]
    rec[k, R_MASS] = mass[k]
    rec[k, R_RHO] = rho[k]
    rec[k, R_P_RHO2] = pres[k] / (rho[k] * rho[k])
    rec[k, R_SOUND] = sound[k]
    rec[k, R_VOL] = mass[k] / rho[k]
    rec[k, R_DIVR] = last


# The widest band of columns of cells the pair loop's threads take (see pair_rates_of)
MAX_BAND = 16
# A particle's sums, one row of SUMS a particle: drho, acc, XSPH, grad C, the shifting,
# div r, the count of its neighbours cut at the last step, the sum towards them, and the
# close pairs' push
SUMS = 15
S_DRHO, S_AX, S_AY, S_SX, S_SY, S_GX, S_GY, S_HX, S_HY, S_DIVR, S_CUT, S_TX, S_TY, S_QX, S_QY = (
    range(SUMS)
)


@njit(cache=True, inline="always")
def pair_both(kernel, h, prm, shifting, diffusing, recording, nb, q, mi, rhoi, pi_rho2, ci, di,
              vi, cut_i, back):  # fmt: skip
    """Pair q's contributions to both its particles: to i, the particle whose half
    stencil found the pair, the tuple (drho, acc x, y, XSPH x, y, grad C x, y, the
    shifting's x, y, div r, whether j was cut at the last step (its div r below
    SURFACE_DIV_R), towards j then x, y, whether the pair is closer than the pair
    distance); to j, into column q of `back` (rows S_DRHO to S_TY), the same terms with i
    and j swapped, so that the kernel, its gradient, the divisions and the viscosity are
    taken once a pair. No branches, so that the loop over a batch vectorises; the
    per-particle quotients (P_j/rho_j^2, m_j/rho_j) come with the neighbour, as a
    division costs what ten multiplications do. `recording`: f and W_ij go to rows FR and
    WIJ of the scratch, for the batch's record."""
    dx, dy, r2, du, dw = nb[DX, q], nb[DY, q], nb[R2, q], nb[DU, q], nb[DW, q]
    mj, rhoj = nb[MASS, q], nb[RHO, q]
    r = math.sqrt(r2)
    fr = dwdr_of(kernel, r, h) / r  # grad_i W = fr * r_ij = -grad_j W
    vdotr = du * dx + dw * dy  # v_ji . r_ji too
    inv_rhobar = 2.0 / (rhoi + rhoj)
    cbar = 0.5 * (ci + nb[SOUND, q])
    visc = artificial_viscosity(vdotr, r2, h, prm.eta2h2, prm.alpha, prm.beta, cbar, inv_rhobar)
    wij = w_of(kernel, r, h)
    if recording:  # a constant of the compilation
        nb[FR, q] = fr
        nb[WIJ, q] = wij
    # momentum's coefficient of r_ij for i, of r_ji = -r_ij for j
    coef_i = momentum(mj, pi_rho2, nb[P_RHO2, q], visc, fr)
    coef_j = momentum(mi, nb[P_RHO2, q], pi_rho2, visc, fr)
    drho_i = continuity(mj, vdotr, fr)
    drho_j = continuity(mi, vdotr, fr)
    if diffusing:  # a constant of the compilation, as is shifting
        dj = nb[DYN, q]
        drho_i += density_diffusion(prm.delta_coef, di, dj, fr, nb[VOL, q])
        drho_j += density_diffusion(prm.delta_coef, dj, di, fr, vi)
    sfac_i = xsph_weight(mj, inv_rhobar, wij)
    sfac_j = xsph_weight(mi, inv_rhobar, wij)
    back[S_DRHO, q] = drho_j
    back[S_AX, q] = -coef_j * dx
    back[S_AY, q] = -coef_j * dy
    back[S_SX, q] = sfac_j * du
    back[S_SY, q] = sfac_j * dw
    gx = gy = shx = shy = dvr = was_cut = tx = ty = close = 0.0
    if shifting:
        vf_i = concentration_weight(mj, inv_rhobar, fr)
        vf_j = concentration_weight(mi, inv_rhobar, fr)
        gx = vf_i * dx
        gy = vf_i * dy
        clump = anti_clumping(wij, prm.w_dx, prm.shift_r)
        shx = clump * gx
        shy = clump * gy
        dvr = divergence_of_position(nb[VOL, q], fr, r2)
        was_cut = 1.0 if nb[DIVR, q] < SURFACE_DIV_R else 0.0
        tx = -was_cut * wij * dx
        ty = -was_cut * wij * dy
        close = 1.0 if r < prm.pair_distance else 0.0
        back[S_GX, q] = -vf_j * dx
        back[S_GY, q] = -vf_j * dy
        back[S_HX, q] = -clump * vf_j * dx
        back[S_HY, q] = -clump * vf_j * dy
        back[S_DIVR, q] = divergence_of_position(vi, fr, r2)
        back[S_CUT, q] = cut_i
        back[S_TX, q] = cut_i * wij * dx
        back[S_TY, q] = cut_i * wij * dy
    return (
        drho_i, coef_i * dx, coef_i * dy, -sfac_i * du, -sfac_i * dw, gx, gy, shx, shy, dvr,
        was_cut, tx, ty, close,
    )  # fmt: skip


@njit(cache=True, inline="always")
def add_pair_batch(kernel, h, prm, shifting, diffusing, recording, nb, back, index, count, f,
                   rec, k, sums, record, at):  # fmt: skip
    """The first `count` pairs (k, index[q]) of the scratch: copies what the terms read of
    the second particles beside them, so that the loop over them reads unit-stride and
    vectorises, sums the terms, and adds k's to its row of `sums` and each second
    particle's to its own (sums: one row of SUMS a sorted particle). The close pairs'
    push, rare, runs as a loop of its own only where a batch held such a pair, which
    keeps its divisions out of the vectorised loop. `recording`: the batch's pairs, their
    second particles and geometry, go to rows at:at + count of `record` (other,
    geometry)."""
    ui, wi = rec[k, R_U], rec[k, R_W]
    xi, yi = f.pos[k, 0], f.pos[k, 1]
    for q in range(count):
        j = index[q]
        dx = xi - f.pos[j, 0]
        dy = yi - f.pos[j, 1]
        nb[DX, q] = dx
        nb[DY, q] = dy
        nb[R2, q] = dx * dx + dy * dy
        nb[DU, q] = ui - rec[j, R_U]
        nb[DW, q] = wi - rec[j, R_W]
        nb[MASS, q] = rec[j, R_MASS]
        nb[RHO, q] = rec[j, R_RHO]
        nb[P_RHO2, q] = rec[j, R_P_RHO2]
        nb[SOUND, q] = rec[j, R_SOUND]
        if diffusing:  # constants of the compilation
            nb[DYN, q] = f.dyn[j]
        if shifting or diffusing:
            nb[VOL, q] = rec[j, R_VOL]
        if shifting:
            nb[DIVR, q] = rec[j, R_DIVR]
    mi, rhoi, pi_rho2, ci = rec[k, R_MASS], rec[k, R_RHO], rec[k, R_P_RHO2], rec[k, R_SOUND]
    di, vi = f.dyn[k], rec[k, R_VOL]
    cut_i = 1.0 if rec[k, R_DIVR] < SURFACE_DIV_R else 0.0
    dr = ax = ay = sx = sy = gcx = gcy = shx = shy = dvr = cut = tx = ty = close = 0.0
    for q in range(count):
        t = pair_both(kernel, h, prm, shifting, diffusing, recording, nb, q, mi, rhoi, pi_rho2,
                      ci, di, vi, cut_i, back)  # fmt: skip
        dr += t[0]
        ax += t[1]
        ay += t[2]
        sx += t[3]
        sy += t[4]
        gcx += t[5]
        gcy += t[6]
        shx += t[7]
        shy += t[8]
        dvr += t[9]
        cut += t[10]
        tx += t[11]
        ty += t[12]
        close += t[13]
    n_back = S_QX if shifting else S_GX  # the push (S_QX, S_QY) is added below
    for q in range(count):
        j = index[q]
        for s in range(n_back):
            sums[j, s] += back[s, q]
    if close > 0.0:
        d2 = prm.pair_distance * prm.pair_distance
        for q in range(count):
            if nb[R2, q] < d2:
                r = math.sqrt(nb[R2, q])
                mj = nb[MASS, q]
                lack_i = pair_lack(prm.pair_distance, r, mi, mj)
                lack_j = pair_lack(prm.pair_distance, r, mj, mi)
                sums[k, S_QX] += lack_i * nb[DX, q]
                sums[k, S_QY] += lack_i * nb[DY, q]
                sums[index[q], S_QX] -= lack_j * nb[DX, q]
                sums[index[q], S_QY] -= lack_j * nb[DY, q]
    for s, v in enumerate((dr, ax, ay, sx, sy, gcx, gcy, shx, shy, dvr, cut, tx, ty)):
        if s < n_back:
            sums[k, s] += v
    if recording:
        other, geometry = record
        for q in range(count):
            other[at + q] = index[q]
            geometry[at + q, GX] = nb[DX, q]
            geometry[at + q, GY] = nb[DY, q]
            geometry[at + q, GR2] = nb[R2, q]
            geometry[at + q, GF] = nb[FR, q]
            geometry[at + q, GW] = nb[WIJ, q]


@njit(cache=True, inline="always")
def band_width(x_lo, x_hi, cell_size, reach, n):
    """The columns of cells in a band of the pair loop (pair_rates_of) for n particles
    spanning x_lo to x_hi: at least 2 reach, and up to MAX_BAND where they span many."""
    columns = int((x_hi - x_lo) / cell_size) + 1 if n > 0 else 0
    return min(max(MAX_BAND, 2 * reach), max(2 * reach, columns // 32))


@njit(cache=True)
def band_groups(cell_start, nx, ny, width, phase, groups):
    """The bands phase, phase + 2, ... of `width` columns of cells (of an nx by ny grid,
    cell_start as the cell sort gives it) in `groups` runs of neighbouring bands with
    about as many particles each: run g holds the bands phase + 2 q for q in
    runs[g]:runs[g + 1]."""
    n_bands = (nx + width - 1) // width
    count = (n_bands - phase + 1) // 2
    weight = np.zeros(count, dtype=np.int64)
    for q in range(count):
        bx0 = (phase + 2 * q) * width
        bx1 = min(bx0 + width, nx) - 1
        for cy in range(ny):
            weight[q] += cell_start[cy * nx + bx1 + 1] - cell_start[cy * nx + bx0]
    total = weight.sum()
    runs = np.full(groups + 1, count, dtype=np.int64)
    runs[0] = 0
    before, g = 0, 1  # the particles of the bands before q
    for q in range(count):
        while g < groups and before * groups >= g * total:
            runs[g] = q
            g += 1
        before += weight[q]
    return runs


@njit(cache=True)
def record_regions(cell_start, nx, ny, width, phase, runs, room, base):
    """Where each run of bands of a phase (band_groups' runs) records its pairs: run g
    from row out[g], its particles' room (room: the running sum of each sorted
    particle's) side by side, the first from row `base`."""
    groups = runs.shape[0] - 1
    out = np.empty(groups + 1, dtype=np.int64)
    out[0] = base
    for g in range(groups):
        total = 0
        for q in range(runs[g], runs[g + 1]):
            bx0 = (phase + 2 * q) * width
            bx1 = min(bx0 + width, nx) - 1
            for cy in range(ny):
                total += room[cell_start[cy * nx + bx1 + 1]] - room[cell_start[cy * nx + bx0]]
        out[g + 1] = out[g] + total
    return out


@functools.cache
def pair_rates_of(kernel, shifting, diffusing, recording=False):
    """pair_rates compiled for one kernel (kernel.CUBIC_SPLINE or WENDLAND_C2), with or
    without particle shifting and delta-SPH's diffusion, each a constant of its
    compilation (compiled when first asked for): read from the parameters at run time,
    any of the three kept the compiler from vectorising the sums over pairs. With
    `recording`, the loop also keeps every pair it sums (dual time stepping's frozen
    pairs, sphfem.fluid.frozen)."""
    KERNEL, SHIFTING, DIFFUSING, RECORDING = kernel, shifting, diffusing, recording

    @njit(cache=True, parallel=True, fastmath=FASTMATH)
    def pair_rates(f, grid, prm, blocking, out, groups, record):
        """Accumulate the rates of the fluid particles of the field f (solver.ParticleField:
        arrays in cell order; f.order[k] is the original index of sorted particle k, and
        original indices < f.n_fluid are fluid particles, the rest ghosts) into out
        (Rates), with the cell grid's search tuple `grid`, the constants prm
        (PairParameters) and the blocking segments (Blocking), the threads taking
        `groups` runs of bands (below). A pair of two ghosts is skipped; a ghost's own
        sums are dropped.

        The particles are taken in bands of at least 2 reach columns of cells (below),
        the even bands at once, then the odd, each thread a run of neighbouring bands
        (band_groups): a band
        adds to the sums of its own columns and of reach columns either side, so two
        bands at once never add to the same particle, and each particle's sums are added
        in the same order whatever the thread count.

        When recording, `record` is (room, start, end, other, geometry): sorted particle
        k's pairs (k, other[q]) go to rows q = start[k]:end[k] of other and geometry (GX
        ... GW, their r_ij, |r_ij|^2, f and W_ij as the sums took them), in the order
        the sums take them. Each thread writes its particles' side by side, in the order
        it takes them, from a region of its own that has room for every candidate of
        their half stencils (room: the running sum of each particle's,
        frozen.pair_record), so that the acoustic loop, which takes them in the same
        order, reads them as a stream. Not recording, it is not read."""
        x0, y0, cell_size, nx, ny, reach = grid
        pos, vel, rho, pres, mass, sound = f.pos, f.vel, f.rho, f.pres, f.mass, f.sound
        order, cell_start, divr_prev, n_fluid = f.order, f.cell_start, f.divr_prev, f.n_fluid
        # the outputs unpacked before the parallel loop: written through the tuple's fields
        # inside it, Numba's parallel loop left them unwritten
        acc, drho, xsph, shift, divr = out
        h, xsph_eps = prm.h, prm.xsph
        kernel, shifting, diffusing, recording = KERNEL, SHIFTING, DIFFUSING, RECORDING
        room, rec_start, rec_end, rec_other, rec_geometry = record
        kept = (rec_other, rec_geometry)
        base = 0  # the first row of a phase's records
        r2max = 4.0 * h * h
        n = pos.shape[0]
        # what a particle's neighbours read of it, in one row of 8 doubles (a cache line) a
        # particle, with the quotients P / rho^2 and m / rho once a particle, not once a
        # pair; delta-SPH's dyn, read only when diffusing, stays in the field
        rec = np.empty((n, RECORD))
        # each particle's sums, zeroed in the parallel loop rather than by np.zeros;
        # without shifting, only drho, acc and XSPH (a third of the memory to sweep)
        sums = np.empty((n, SUMS if shifting else S_GX))
        x_lo, x_hi = np.inf, -np.inf  # the particles' extent in x, for the bands below
        for k in prange(n):
            sums[k, :] = 0.0
            x_lo = min(x_lo, pos[k, 0])
            x_hi = max(x_hi, pos[k, 0])
            write_record(rec, k, vel, mass, rho, pres, sound, divr_prev[k])
        # bands of at least 2 reach columns; wider where the water spans many (32 bands
        # across it, up to MAX_BAND columns), so that a band's rows are long enough for the
        # memory's prefetch: with 4 columns, 10^6 particles of the dam break cost 358 ns
        # a particle-step, with 16, 312. The width depends on the particles alone, not on
        # the thread count, and so do the rates
        width = band_width(x_lo, x_hi, cell_size, reach, n)
        # the bands of a phase in `groups` runs of neighbouring bands, one a thread, each
        # with about as many particles: as many bands a thread left one of two threads
        # idle in the dam break, whose water fills an eighth of the tank's width
        for phase in range(2):
            runs = band_groups(cell_start, nx, ny, width, phase, groups)
            regions = runs  # not read unless recording
            if recording:
                regions = record_regions(cell_start, nx, ny, width, phase, runs, room, base)
                base = regions[groups]
            for g in prange(groups):
                at_g = regions[g] if recording else 0  # the thread's next record
                nb = np.empty((SCRATCH_ROWS, BATCH))
                back = np.empty((SUMS, BATCH))
                index = np.empty(BATCH, dtype=np.int64)
                for q in range(runs[g], runs[g + 1]):
                    bx0 = (phase + 2 * q) * width
                    bx1 = min(bx0 + width, nx) - 1
                    for cy in range(ny):
                        for k in range(cell_start[cy * nx + bx0], cell_start[cy * nx + bx1 + 1]):
                            xi, yi = pos[k, 0], pos[k, 1]
                            fluid_k = order[k] < n_fluid
                            jx0, jx1, _, jy1 = stencil(xi, yi, x0, y0, cell_size, nx, ny, reach)
                            blocked_somewhere = blocking.end[k] > blocking.begin[k]
                            at = at_g
                            # the rest of its own row, then the rows above: each pair once
                            # (cells are numbered row by row), a batch at a time. One call
                            # of add_pair_batch, whose body is inlined: a second one for
                            # the last batch doubled the loop's compilation
                            jy, m, m_end = cy, k + 1, cell_start[cy * nx + jx1 + 1]
                            while True:
                                count = 0
                                while count < BATCH:
                                    if m == m_end:
                                        jy += 1
                                        if jy > jy1:
                                            break
                                        m = cell_start[jy * nx + jx0]
                                        m_end = cell_start[jy * nx + jx1 + 1]
                                        continue
                                    # gathered into the scratch: the pairs within 2h, not
                                    # coincident, not of two ghosts, not cut off by a solid.
                                    # A candidate is written whether it is one or not, and
                                    # kept by advancing the count: no branch for the flow's
                                    # disorder to mispredict
                                    dx = xi - pos[m, 0]
                                    dy = yi - pos[m, 1]
                                    r2 = dx * dx + dy * dy
                                    index[count] = m
                                    fluid_m = order[m] < n_fluid
                                    keep = (r2 < r2max) & (r2 > 0.0) & (fluid_k | fluid_m)
                                    if blocked_somewhere and keep:
                                        keep = not blocked_pair(xi, yi, pos[m, 0], pos[m, 1],
                                                                blocking, k, m)  # fmt: skip
                                    count += keep
                                    m += 1
                                add_pair_batch(kernel, h, prm, shifting, diffusing, recording,
                                               nb, back, index, count, f, rec, k, sums, kept,
                                               at)  # fmt: skip
                                at += count
                                if jy > jy1:
                                    break
                            if recording:
                                rec_start[k] = at_g
                                rec_end[k] = at
                                at_g = at
        for k in prange(n):
            i = order[k]
            if i >= n_fluid:
                continue
            if shifting:
                shx = -prm.shift_coef * sums[k, S_HX]
                shy = -prm.shift_coef * sums[k, S_HY]
                dvr = sums[k, S_DIVR]
                ox, oy = 0.0, 0.0
                if dvr < SURFACE_DIV_R:
                    ox, oy = -sums[k, S_GX], -sums[k, S_GY]
                elif sums[k, S_CUT] > 0.0:
                    ox, oy = sums[k, S_TX], sums[k, S_TY]
                nn = math.sqrt(ox * ox + oy * oy)
                if nn > 0.0:
                    # the whole normal part: keeping its inward half (a particle may
                    # move into the water) ratchets surface particles inwards, and a
                    # resting column on a plate sank 5.4 mm/s so
                    normal_part = (shx * ox + shy * oy) / nn
                    shx -= normal_part * ox / nn
                    shy -= normal_part * oy / nn
                # the close pairs' push after the projection, not projected, so that a
                # pair along a face's normal parts too
                shx += PAIR_RELAX * sums[k, S_QX]
                shy += PAIR_RELAX * sums[k, S_QY]
                size = math.sqrt(shx * shx + shy * shy)
                if size > SHIFT_CAP * h:
                    shx *= SHIFT_CAP * h / size
                    shy *= SHIFT_CAP * h / size
                shift[i, 0] = shx
                shift[i, 1] = shy
                divr[i] = dvr
            acc[i, 0] = sums[k, S_AX]
            acc[i, 1] = sums[k, S_AY]
            drho[i] = sums[k, S_DRHO]
            xsph[i, 0] = xsph_eps * sums[k, S_SX]
            xsph[i, 1] = xsph_eps * sums[k, S_SY]

    return pair_rates


# what a loop that does not record is handed for its record (it reads none of it)
NO_RECORD = (
    np.zeros(1, dtype=np.int64),
    np.zeros(1, dtype=np.int64),
    np.zeros(1, dtype=np.int64),
    np.zeros(1, dtype=np.int64),
    np.zeros((1, GEOMETRY)),
)


def pair_rates(f, grid, prm, blocking, out, record=None):
    """The rates of the fluid particles into out: the compiled loop (pair_rates_of) of
    the parameters' kernel, shifting and diffusion; with `record` (room, start, end,
    other, geometry: frozen.pair_record), keeping the pairs it sums there."""
    recording = record is not None
    pair_rates_of(int(prm.kernel), prm.shift_coef > 0.0, prm.delta_coef > 0.0, recording)(
        f, grid, prm, blocking, out, numba.get_num_threads(), record if recording else NO_RECORD
    )


def allocate_rates(n) -> Rates:
    """The arrays pair_rates fills for n fluid particles: acc, drho and XSPH left
    unset, as it writes every fluid particle's; shift 0 and div r 2, the full kernel's,
    which it writes only when shifting."""
    return Rates(np.empty((n, 2)), np.empty(n), np.empty((n, 2)), np.zeros((n, 2)), np.full(n, 2.0))
