"""The WCSPH scheme: walls + neighbour search + equations, combined.

`FluidScheme.field` builds the particle field of one instant (fluid plus
mirror ghosts, sorted into cells); `FluidScheme.rates` evaluates the rate
equations on it. Body forces and time integration belong to the caller.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from sphfem.fluid.blockers import bin_blockers, no_blockers, particle_blockers
from sphfem.fluid.eos import density_of, less_hydrostatic, pressure_of, sound_of, tait_b
from sphfem.fluid.equations import (
    PAIR_DISTANCE,
    Blocking,
    PairParameters,
    Rates,
    allocate_rates,
    pair_rates,
)
from sphfem.fluid.kernel import CUBIC_SPLINE, SUPPORT, w_of
from sphfem.fluid.neighbours import CellGrid, closest_pair, sort_into_cells
from sphfem.fluid.probes import pressure_at, scan_start, surface_at
from sphfem.fluid.walls import ghost_pressure, mirror_ghosts, mirrored_velocity


@dataclass(frozen=True)
class FluidParameters:
    dx: float
    h: float
    rho0: float
    c0: float
    alpha: float
    beta: float
    eta2: float
    xsph: float
    delta_sph: float
    tank_length: float
    tank_height: float
    lid: bool
    kernel: int = CUBIC_SPLINE  # sphfem.fluid.kernel.KERNELS
    shift: float = 0.0  # S of the particle shifting (equations.py), 0 = none
    shift_r: float = 0.2  # R, its anti-clumping weight


class Ghosts(NamedTuple):
    """How a field's ghosts were made: every particle's position in original order
    (fluid, then ghosts), each ghost's source particle and the walls it mirrors
    (walls.LEFT ... TOP bits)."""

    all_pos: np.ndarray
    src: np.ndarray
    flags: np.ndarray


class ParticleField(NamedTuple):
    """Fluid particles and their ghosts at one instant, sorted into cells (a named tuple:
    the compiled pair loop takes it whole)."""

    pos: np.ndarray
    vel: np.ndarray
    rho: np.ndarray
    pres: np.ndarray
    sound: np.ndarray
    mass: np.ndarray
    dyn: np.ndarray
    order: np.ndarray
    cell_start: np.ndarray
    n_fluid: int
    n_ghost: int
    divr_prev: np.ndarray  # the last step's div r, sorted (2, the full kernel's, unshifted)

    @property
    def volume(self):
        return self.mass / self.rho


@njit(cache=True, parallel=True)
def _gather_positions(all_pos, mass, src, order, n):
    """The particles' positions and masses in cell order (a ghost's mass its source's):
    what a field keeps while dual time stepping's acoustic steps refresh its values."""
    n_all = order.shape[0]
    spos = np.empty((n_all, 2))
    smass = np.empty(n_all)
    for k in prange(n_all):
        i = order[k]
        spos[k, 0] = all_pos[i, 0]
        spos[k, 1] = all_pos[i, 1]
        smass[k] = mass[i] if i < n else mass[src[i - n]]
    return spos, smass


@njit(cache=True, parallel=True)
def _gather_values(all_pos, order, n, src, flags, vel, rho, bx, by, rho0, c0, b, with_dyn):
    """The fluid and ghost particles' velocity, density, pressure, sound speed and
    delta-SPH's dyn in cell order, from the n fluid particles' velocity and density (a
    ghost's from its source src, at the positions all_pos, fluid then ghosts).

    A ghost's velocity is its source's reflected across the walls it mirrors
    (walls.mirrored_velocity), the free-slip wall. Its pressure is its source's continued with
    the hydrostatic gradient grad P = rho b across the wall, P_g = P_s + rho_s b.(r_g -
    r_s): the wall's dynamic condition dP/dn = rho b.n, rather than a plain copy of P_s
    (which makes dP/dn = 0 at the wall and leaves a row-to-row pressure zigzag in a
    resting tank). Its density follows from the Tait equation. For delta-SPH, dyn = rho -
    rho0 (b.r)/c0^2 is the density less its hydrostatic part; a ghost carries its
    source's.
    """
    n_all = order.shape[0]
    svel = np.empty((n_all, 2))
    srho = np.empty(n_all)
    spres = np.empty(n_all)
    ssound = np.empty(n_all)
    sdyn = np.zeros(n_all)
    for k in prange(n_all):
        i = order[k]
        if i < n:
            s = i
            svel[k, 0], svel[k, 1] = vel[i, 0], vel[i, 1]
            r = rho[i]
            p = pressure_of(r, rho0, b)
        else:
            s = src[i - n]
            svel[k, 0], svel[k, 1] = mirrored_velocity(vel[s, 0], vel[s, 1], flags[i - n])
            gx, gy, sx, sy = all_pos[i, 0], all_pos[i, 1], all_pos[s, 0], all_pos[s, 1]
            p = ghost_pressure(pressure_of(rho[s], rho0, b), rho[s], gx, gy, sx, sy, bx, by)
            r = density_of(p, rho0, b)
        srho[k] = r
        spres[k] = p
        ssound[k] = sound_of(r, rho0, c0)
        if with_dyn:
            sdyn[k] = less_hydrostatic(rho[s], all_pos[s, 0], all_pos[s, 1], bx, by, rho0, c0)
    return svel, srho, spres, ssound, sdyn


@njit(cache=True)
def mirror_images(seg, length, height, lid):
    """Segments (n, 4) followed by their images across x = 0, x = length, y = 0 and (with
    a lid) y = height, and across two walls at a corner (corner ghosts are reflected
    twice: so are these images)."""
    xs = np.array([np.nan, 0.0, length])  # nan: not reflected
    ys = np.array([np.nan, 0.0, height]) if lid else np.array([np.nan, 0.0])
    n = seg.shape[0]
    out = np.empty((n * xs.shape[0] * ys.shape[0], 4))
    k = 0
    for px in xs:
        for py in ys:
            for s in range(n):
                for e in (0, 2):
                    out[k, e] = seg[s, e] if np.isnan(px) else 2.0 * px - seg[s, e]
                    y = seg[s, e + 1]
                    out[k, e + 1] = y if np.isnan(py) else 2.0 * py - y
                k += 1
    return out


class FluidScheme:
    def __init__(self, params: FluidParameters):
        self.p = params
        reach = SUPPORT * params.h
        self.grid = CellGrid.covering(
            -reach, -reach, params.tank_length + reach, params.tank_height + reach, reach
        )
        self._no_blockers = no_blockers(0)
        p = params
        self.pair_parameters = PairParameters(
            h=float(p.h),
            alpha=float(p.alpha),
            beta=float(p.beta),
            eta2h2=float(p.eta2 * p.h * p.h),
            xsph=float(p.xsph),
            delta_coef=float(p.delta_sph * p.h * p.c0),
            kernel=int(p.kernel),
            shift_coef=float(p.shift * p.h * p.h),
            shift_r=float(p.shift_r),
            w_dx=float(w_of(p.kernel, p.dx, p.h)),
            pair_distance=float(PAIR_DISTANCE * p.dx),
        )

    def field(self, pos, vel, rho, mass, body=(0.0, 0.0), divr=None) -> ParticleField:
        """Add the mirror ghosts and sort everything into cells.

        `body` is the uniform body force, used only by delta-SPH to subtract
        the hydrostatic density rho0 (b . r) / c0^2 before diffusing. `divr`: each
        particle's div r at the last step, for the shifting's surface treatment (a
        ghost takes its source's; None: 2, the full kernel's).
        """
        return self.field_and_ghosts(pos, vel, rho, mass, body, divr)[0]

    def field_and_ghosts(self, pos, vel, rho, mass, body=(0.0, 0.0), divr=None):
        """(field, ghosts): the field as `field` makes it, and its ghosts as `refreshed`
        takes them (Ghosts: every particle's position in original order, each ghost's
        source and the walls it mirrors)."""
        p, g = self.p, self.grid
        gpos, src, flags = mirror_ghosts(pos, p.tank_length, p.tank_height, p.lid, SUPPORT * p.h)
        all_pos = np.concatenate([pos, gpos])
        order, cell_start = sort_into_cells(all_pos, *g.cells)
        ghosts = Ghosts(all_pos, src, flags)
        spos, smass = _gather_positions(all_pos, mass, src, order, len(pos))
        svel, srho, spres, ssound, sdyn = self._values(order, len(pos), ghosts, vel, rho, body)
        fld = ParticleField(
            pos=spos,
            vel=svel,
            rho=srho,
            pres=spres,
            sound=ssound,
            mass=smass,
            dyn=sdyn,
            order=order,
            cell_start=cell_start,
            n_fluid=len(pos),
            n_ghost=len(gpos),
            # gathered only for the shifting, the one reader (a step's hot path otherwise)
            divr_prev=(
                np.concatenate([divr, divr[src]])[order]
                if divr is not None and p.shift > 0.0
                else np.full(len(all_pos), 2.0)
            ),
        )
        return fld, ghosts

    def refreshed(self, f: ParticleField, ghosts: "Ghosts", vel, rho, body=(0.0, 0.0)):
        """The field f, its positions, cell order and masses kept (frozen), with the
        values of the fluid particles' velocity and density `vel`, `rho` (in the
        original order f was made from) and its ghosts' from theirs (dual time
        stepping's acoustic steps)."""
        svel, srho, spres, ssound, sdyn = self._values(f.order, f.n_fluid, ghosts, vel, rho, body)
        return f._replace(vel=svel, rho=srho, pres=spres, sound=ssound, dyn=sdyn)

    def _values(self, order, n, ghosts, vel, rho, body):
        """The particles' values in cell order (_gather_values)."""
        p = self.p
        return _gather_values(
            ghosts.all_pos, order, n, ghosts.src, ghosts.flags, vel, rho, float(body[0]),
            float(body[1]), p.rho0, p.c0, tait_b(p.rho0, p.c0), p.delta_sph > 0.0,
        )  # fmt: skip

    def cell_order(self, pos):
        """A permutation that sorts fluid particles by cell (row by row)."""
        g = self.grid
        return sort_into_cells(pos, *g.cells)[0]

    def rates(self, f: ParticleField, blockers=None, blocking=None, record=None) -> Rates:
        """The rates of the fluid particles (equations.Rates), body forces excluded; the
        shift is the step's displacement by particle shifting (0 without). `blockers`:
        (n, 4) segments (ax, ay, bx, by) no pair may see across; `blocking`: their lists
        per particle (`blocking`), if the caller has them; `record`: where the pair loop
        keeps the pairs it sums (frozen.pair_record)."""
        out = allocate_rates(f.n_fluid)
        if blocking is None:
            blocking = self.blocking(f, blockers)
        pair_rates(f, self.grid.search, self.pair_parameters, blocking, out, record)
        return out

    def blocking(self, f: ParticleField, blockers=None) -> Blocking:
        """Each sorted particle's list of the segments (and their mirror images) that may
        cut its pairs (equations.Blocking)."""
        g = self.grid
        if blockers is None or len(blockers) == 0:
            n = len(f.pos)
            if len(self._no_blockers[4]) < n:  # with room: the ghost count changes each step
                self._no_blockers = no_blockers(2 * n)
            seg, begin, end, lists, far = self._no_blockers
            return Blocking(seg, begin[:n], end[:n], lists, far[:n])
        seg = self._with_mirror_images(np.asarray(blockers, dtype=float))
        seg_list, seg_start, window = bin_blockers(seg, *g.search)
        return Blocking(
            seg,
            *particle_blockers(
                f.pos, f.cell_start, g.nx, seg, seg_list, seg_start, window, SUPPORT * self.p.h
            ),
        )

    def _with_mirror_images(self, seg):
        """Blocking segments and their images across the tank walls: a ghost particle is
        a mirror image, so it must be blocked by the mirror image of the solid (a baffle
        standing on the floor continues below it)."""
        p = self.p
        return mirror_images(np.ascontiguousarray(seg), p.tank_length, p.tank_height, p.lid)

    def closest_pair(self, f: ParticleField) -> float:
        """The smallest distance between two fluid particles (inf beyond 2h)."""
        return float(closest_pair(f.pos, f.order, f.n_fluid, f.cell_start, *self.grid.search))

    def pressure(self, f: ParticleField, points, blockers=None):
        """Pressure at each point (probes.pressure_at); `blockers`: as in `rates`."""
        g = self.grid
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        return pressure_at(
            pts,
            f.pos,
            f.volume,
            f.pres,
            f.order,
            f.n_fluid,
            f.cell_start,
            *g.search,
            self.p.h,
            self._blocking(blockers),
        )

    def surface(self, f: ParticleField, xs, blockers=None):
        """Free-surface elevation at each x (probes.surface_at); `blockers`: as in `rates`:
        where one meets the vertical line x, the scan starts above it."""
        g = self.grid
        xs = np.asarray(xs, dtype=float).ravel()
        return surface_at(
            xs,
            scan_start(xs, self._blocking(blockers), self.p.h),
            self.p.tank_height,
            0.25 * self.p.dx,
            f.pos,
            f.volume,
            f.cell_start,
            *g.search,
            self.p.h,
        )

    @staticmethod
    def _blocking(blockers):
        """The segments a probe may not see across, (n, 4). The probes fit fluid particles
        only, never ghosts, so the solids' mirror images (outside the tank) are not needed:
        no line between two points in the tank crosses them."""
        if blockers is None or len(blockers) == 0:
            return np.zeros((0, 4))
        return np.ascontiguousarray(blockers, dtype=float)
