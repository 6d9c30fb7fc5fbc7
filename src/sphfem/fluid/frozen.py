"""Dual time stepping's acoustic rates: the pair terms over frozen pairs (docs/method.md,
section 2, "Dual time stepping").

An advection step's pair loop keeps the pairs it sums (half stencil, within 2h, not of
two ghosts, not cut off by a solid) with each pair's geometry at that instant: r_ij,
|r_ij|^2, f = (dW/dr)/|r_ij| and W_ij (`frozen_pairs`; equations.pair_rates records
them as it takes them, so that the pairs are found once). The acoustic steps that
follow take continuity, momentum with Monaghan's viscosity, XSPH and delta-SPH
over those pairs with the particles' present velocity, density and pressure
(`acoustic_rates`): the neighbours are not searched and the kernel is not evaluated; the
shift is the advection step's (`sphfem.fluid.stepper`). At the advection step's own
instant the acoustic rates are the pair loop's without shifting.

The acoustic loop is the pair loop's: each pair's terms go to both its particles, the
threads take the same alternate bands of columns of cells (the field's, frozen with the
pairs), so the rates are the same bit for bit with any thread count.
"""

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from sphfem.compiled import FASTMATH
from sphfem.fluid.equations import (
    GEOMETRY,
    GF,
    GR2,
    GW,
    GX,
    GY,
    R_DIVR,
    R_MASS,
    R_P_RHO2,
    R_RHO,
    R_SOUND,
    R_U,
    R_VOL,
    R_W,
    RECORD,
    band_groups,
    band_width,
    write_record,
)
from sphfem.fluid.neighbours import cell_of, stencil
from sphfem.fluid.pair_terms import (
    artificial_viscosity,
    continuity,
    density_diffusion,
    momentum,
    xsph_weight,
)


class FrozenPairs(NamedTuple):
    """The pairs of an advection step: pairs start[k]:end[k] are (k, other[q]) of sorted
    particle k, with geometry[q] (equations.GX ... GW); `width`, the pair loop's band
    width at that instant."""

    start: np.ndarray
    end: np.ndarray
    other: np.ndarray
    geometry: np.ndarray
    width: int

    @property
    def count(self) -> int:
        """How many pairs there are."""
        return int(np.sum(self.end - self.start))


@njit(cache=True, parallel=True)
def _half_stencil_room(pos, cell_start, grid):
    """Each sorted particle's candidates in its half stencil (the pair loop's: the rest of
    its own row of cells, the rows above), which bound its pairs."""
    x0, y0, cell_size, nx, ny, reach = grid
    n = pos.shape[0]
    room = np.zeros(n + 1, dtype=np.int64)
    for k in prange(n):
        jx0, jx1, _, jy1 = stencil(pos[k, 0], pos[k, 1], x0, y0, cell_size, nx, ny, reach)
        cy = cell_of(pos[k, 0], pos[k, 1], x0, y0, cell_size, nx, ny)[1]
        c = 0
        for jy in range(cy, jy1 + 1):
            m0 = k + 1 if jy == cy else cell_start[jy * nx + jx0]
            c += max(cell_start[jy * nx + jx1 + 1] - m0, 0)
        room[k + 1] = c
    return room


class PairBuffers:
    """The arrays an advection step records its pairs into, kept from one advection step
    to the next and grown when short: some 17 MB for the paper's tank, which, allocated
    afresh, the memory's first touch would make cost more than the recording."""

    def __init__(self):
        self.other = np.empty(0, dtype=np.int64)
        self.geometry = np.empty((0, GEOMETRY))

    def take(self, size):
        """(other, geometry) with room for `size` pairs."""
        if len(self.other) < size:
            size = int(1.25 * size)
            self.other, self.geometry = np.empty(size, dtype=np.int64), np.empty((size, GEOMETRY))
        return self.other, self.geometry


def pair_record(f, grid, buffers: PairBuffers | None = None):
    """What the pair loop records the field f's pairs into (equations.pair_rates):
    (room, start, end, other, geometry), room the running sum of each sorted particle's
    candidates in its half stencil, which bound its pairs; `buffers`: arrays to reuse
    (fresh ones without)."""
    room = np.cumsum(_half_stencil_room(f.pos, f.cell_start, grid))
    other, geometry = (buffers or PairBuffers()).take(int(room[-1]))
    n = len(f.pos)
    return room, np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), other, geometry


def frozen(f, grid, record) -> FrozenPairs:
    """The frozen pairs of the field f once the pair loop has filled `record`
    (pair_record), with the loop's band width then."""
    x = f.pos[:, 0]
    # the pair loop's bands (equations.pair_rates_of), which keep its threads apart
    width = band_width(x.min(initial=np.inf), x.max(initial=-np.inf), grid[2], grid[5], len(x))
    return FrozenPairs(*record[1:], int(width))


def frozen_pairs(scheme, f, blocking, buffers: PairBuffers | None = None):
    """(rates, pairs): the rates of the field f (scheme: solver.FluidScheme; blocking:
    its lists for f) and its pairs as the pair loop sums them (half stencil, within 2h,
    not of two ghosts, not cut off by a solid), recorded by the loop itself."""
    grid = scheme.grid.search
    record = pair_record(f, grid, buffers)
    rates = scheme.rates(f, blocking=blocking, record=record)
    return rates, frozen(f, grid, record)


# A particle's acoustic sums, one row of 8 doubles, a cache line (drho, acc x, y, XSPH x, y;
# three unused), and what its pairs read of it in another, the pair loop's record
# (equations.write_record) with delta-SPH's dyn last, rather than rows of 5 and six
# arrays: the loop took 0.86-0.94 of the time, the rates bit for bit the same
ACOUSTIC_SUMS = 8
R_DYN = R_DIVR  # the record's last place: the pair loop's div r, this loop's dyn


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def _acoustic_rates(pairs_start, pairs_end, other, geometry, width, pos, vel, rho, pres, mass,
                    sound, dyn, order, n_fluid, cell_start, nx, ny, h, eta2h2, alpha, beta,
                    xsph_eps, delta_coef, acc, drho, xsph, groups):  # fmt: skip
    n = pos.shape[0]
    sums = np.empty((n, ACOUSTIC_SUMS))
    rec = np.empty((n, RECORD))
    for k in prange(n):
        sums[k, :] = 0.0
        write_record(rec, k, vel, mass, rho, pres, sound, dyn[k])
    diffusing = delta_coef > 0.0
    for phase in range(2):
        runs = band_groups(cell_start, nx, ny, width, phase, groups)
        for g in prange(groups):
            for qb in range(runs[g], runs[g + 1]):
                bx0 = (phase + 2 * qb) * width
                bx1 = min(bx0 + width, nx) - 1
                for cy in range(ny):
                    for k in range(cell_start[cy * nx + bx0], cell_start[cy * nx + bx1 + 1]):
                        ui, wi, mi, rhoi = rec[k, R_U], rec[k, R_W], rec[k, R_MASS], rec[k, R_RHO]
                        pk, ci = rec[k, R_P_RHO2], rec[k, R_SOUND]
                        di, vi = rec[k, R_DYN], rec[k, R_VOL]
                        dr = ax = ay = sx = sy = 0.0
                        for q in range(pairs_start[k], pairs_end[k]):
                            j = other[q]
                            dx, dy, r2 = geometry[q, GX], geometry[q, GY], geometry[q, GR2]
                            fr, w = geometry[q, GF], geometry[q, GW]
                            du, dw = ui - rec[j, R_U], wi - rec[j, R_W]
                            mj, pj = rec[j, R_MASS], rec[j, R_P_RHO2]
                            vdotr = du * dx + dw * dy
                            inv_rhobar = 2.0 / (rhoi + rec[j, R_RHO])
                            cbar = 0.5 * (ci + rec[j, R_SOUND])
                            visc = artificial_viscosity(
                                vdotr, r2, h, eta2h2, alpha, beta, cbar, inv_rhobar
                            )
                            coef_i = momentum(mj, pk, pj, visc, fr)
                            coef_j = momentum(mi, pj, pk, visc, fr)
                            drho_i = continuity(mj, vdotr, fr)
                            drho_j = continuity(mi, vdotr, fr)
                            if diffusing:
                                dj = rec[j, R_DYN]
                                drho_i += density_diffusion(delta_coef, di, dj, fr, rec[j, R_VOL])
                                drho_j += density_diffusion(delta_coef, dj, di, fr, vi)
                            si = xsph_weight(mj, inv_rhobar, w)
                            sj = xsph_weight(mi, inv_rhobar, w)
                            dr += drho_i
                            ax += coef_i * dx
                            ay += coef_i * dy
                            sx -= si * du
                            sy -= si * dw
                            sums[j, 0] += drho_j
                            sums[j, 1] -= coef_j * dx
                            sums[j, 2] -= coef_j * dy
                            sums[j, 3] += sj * du
                            sums[j, 4] += sj * dw
                        sums[k, 0] += dr
                        sums[k, 1] += ax
                        sums[k, 2] += ay
                        sums[k, 3] += sx
                        sums[k, 4] += sy
    for k in prange(n):
        i = order[k]
        if i < n_fluid:
            drho[i] = sums[k, 0]
            acc[i, 0] = sums[k, 1]
            acc[i, 1] = sums[k, 2]
            xsph[i, 0] = xsph_eps * sums[k, 3]
            xsph[i, 1] = xsph_eps * sums[k, 4]


def acoustic_rates(f, pairs: FrozenPairs, grid, prm, threads):
    """(acc, drho, XSPH) of the fluid particles, at their original indices, over the
    frozen pairs with the field f's present values (its cell order and cell starts those
    of the pairs' advection step); body forces excluded."""
    n = f.n_fluid
    acc, drho, xsph = np.empty((n, 2)), np.empty(n), np.empty((n, 2))
    _acoustic_rates(
        pairs.start, pairs.end, pairs.other, pairs.geometry, pairs.width, f.pos, f.vel, f.rho,
        f.pres, f.mass, f.sound, f.dyn, f.order, f.n_fluid, f.cell_start, grid[3], grid[4],
        prm.h, prm.eta2h2, prm.alpha, prm.beta, prm.xsph, prm.delta_coef, acc, drho, xsph,
        threads,
    )  # fmt: skip
    return acc, drho, xsph
