"""The WCSPH scheme: walls + neighbour search + equations, combined.

`FluidScheme.field` builds the particle field of one instant (fluid plus
mirror ghosts, sorted into cells); `FluidScheme.rates` evaluates the rate
equations on it. Body forces and time integration belong to the caller.
"""

from dataclasses import dataclass

import numpy as np

from sphfem.fluid.eos import density_from_pressure, pressure_and_sound, tait_pressure
from sphfem.fluid.equations import allocate_rates, pair_rates
from sphfem.fluid.kernel import SUPPORT
from sphfem.fluid.neighbours import CellGrid, sort_into_cells
from sphfem.fluid.probes import pressure_at, surface_at
from sphfem.fluid.walls import mirror_ghosts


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


@dataclass
class ParticleField:
    """Fluid particles and their ghosts at one instant, sorted into cells."""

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

    @property
    def volume(self):
        return self.mass / self.rho


class FluidScheme:
    def __init__(self, params: FluidParameters):
        self.p = params
        reach = SUPPORT * params.h
        self.grid = CellGrid.covering(
            -reach, -reach, params.tank_length + reach, params.tank_height + reach, reach
        )

    def field(self, pos, vel, rho, mass, body=(0.0, 0.0)) -> ParticleField:
        """Add the mirror ghosts and sort everything into cells.

        `body` is the uniform body force, used only by delta-SPH to subtract
        the hydrostatic density rho0 (b . r) / c0^2 before diffusing.
        """
        p, g = self.p, self.grid
        gpos, gvel, src, _ = mirror_ghosts(
            pos, vel, p.tank_length, p.tank_height, p.lid, SUPPORT * p.h
        )
        all_pos = np.concatenate([pos, gpos])
        order, cell_start = sort_into_cells(all_pos, g.x0, g.y0, g.cell_size, g.nx, g.ny)
        # Ghost pressure: the source's pressure continued with the hydrostatic
        # gradient grad P = rho b across the wall (the free-slip wall's
        # dynamic condition dP/dn = rho b.n), not a plain copy.
        b = np.asarray(body, dtype=float)
        src_p = tait_pressure(rho[src], p.rho0, p.c0)
        ghost_rho = density_from_pressure(src_p + rho[src] * ((gpos - pos[src]) @ b), p.rho0, p.c0)
        all_rho = np.concatenate([rho, ghost_rho])[order]
        pres, sound = pressure_and_sound(all_rho, p.rho0, p.c0)
        if p.delta_sph > 0.0:
            d = rho - p.rho0 * (pos @ np.asarray(body)) / p.c0**2
            dyn = np.concatenate([d, d[src]])[order]
        else:
            dyn = np.zeros(len(order))
        return ParticleField(
            pos=all_pos[order],
            vel=np.concatenate([vel, gvel])[order],
            rho=all_rho,
            pres=pres,
            sound=sound,
            mass=np.concatenate([mass, mass[src]])[order],
            dyn=dyn,
            order=order,
            cell_start=cell_start,
            n_fluid=len(pos),
            n_ghost=len(gpos),
        )

    def rates(self, f: ParticleField):
        """(acc, drho/dt, XSPH velocity correction) of the fluid particles, body forces excluded."""
        p, g = self.p, self.grid
        acc, drho, xsph = allocate_rates(f.n_fluid)
        pair_rates(
            f.pos,
            f.vel,
            f.rho,
            f.pres,
            f.mass,
            f.sound,
            f.dyn,
            f.order,
            f.n_fluid,
            f.cell_start,
            g.x0,
            g.y0,
            g.cell_size,
            g.nx,
            g.ny,
            p.h,
            p.alpha,
            p.beta,
            p.eta2,
            p.xsph,
            p.delta_sph * p.h * p.c0,
            acc,
            drho,
            xsph,
        )
        return acc, drho, xsph

    def pressure(self, f: ParticleField, points):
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
            g.x0,
            g.y0,
            g.cell_size,
            g.nx,
            g.ny,
            self.p.h,
        )

    def surface(self, f: ParticleField, xs):
        g = self.grid
        xs = np.asarray(xs, dtype=float).ravel()
        return surface_at(
            xs,
            self.p.tank_height,
            0.25 * self.p.dx,
            f.pos,
            f.volume,
            f.cell_start,
            g.x0,
            g.y0,
            g.cell_size,
            g.nx,
            g.ny,
            self.p.h,
        )
