"""The second coupling option: the solid seen by SPH as a moving wall of particles.

The paper couples by contact alone: the water near a solid has no neighbours
across its face, and the contact stops it. Here, as an option ([coupling]
method = "wall_particles"), the solid's wet faces carry layers of wall particles
(Adami, Hu & Adams 2012, J. Comput. Phys. 231, generalised wall boundary):

- each wall particle sits at a fixed depth below a point (segment, eta) of a
  contact face and moves with it: position anchor - depth n, velocity
  (1 - eta) v_F + eta v_S;
- its pressure is extrapolated from the water in front of its face,
  P_w = [sum_f P_f W_wf + (b - a_w) . sum_f rho_f (r_w - r_f) W_wf] / sum_f W_wf
  (b the body force of the tank frame, a_w the wall's acceleration), its
  density from the equation of state (negative pressures clipped to 0);
- water and wall particles interact through the momentum (pressure and
  artificial viscosity with the wall's velocity) and continuity sums, but only
  with water in front of the wall particle's face ((r_f - anchor) . n >= 0), so
  the two sides of a thin baffle do not see each other;
- the reaction of those forces, F_w = -sum_f m_f a_fw, goes to the face's two
  nodes by (1 - eta, eta): the water's pressure integrated onto the FE nodes.

The contact of docs/method.md section 4 is kept as the guard against penetration.
The searches run on the water near the solid (its box grown by 2h), each particle
looking at the other set's particles in the 3 x 3 cells of side 2h around it: a few
hundred water particles against a few hundred wall particles, of which about a dozen
are within reach of each (the direct loops over all pairs cost twice as much in the
paper's tank at dx = 1.5 mm: benchmarks/bench_wall_particles.py).
"""

import math

import numpy as np
from numba import njit, prange

from sphfem.fluid.eos import density_from_pressure, sound_speed, tait_pressure
from sphfem.fluid.kernel import dwdr_of, w_of
from sphfem.fluid.neighbours import sort_into_cells, stencil
from sphfem.fluid.pair_terms import artificial_viscosity, continuity, momentum
from sphfem.geometry import points_near


class WallParticles:
    """Wall particles of one solid: fixed (segment, eta, depth), moved by its faces."""

    def __init__(self, nodes, faces, thickness, dx, h):
        """faces: the contact segments (n, 2) of the solid's boundary ring (node pairs);
        layers at depths (l + 1/2) dx down to the kernel's reach 2h, but not past the
        solid's thickness (at least one)."""
        layers = max(1, min(math.ceil(2.0 * h / dx), int(thickness / dx + 1e-9)))
        seg, eta, depth, length = [], [], [], []
        for k, (a, b) in enumerate(faces):
            ln = float(np.hypot(*(nodes[b] - nodes[a])))
            n_pts = max(1, round(ln / dx))
            for j in range(n_pts):
                for layer in range(layers):
                    seg.append(k)
                    eta.append((j + 0.5) / n_pts)
                    depth.append((layer + 0.5) * dx)
                    length.append(ln / n_pts)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.seg = np.array(seg, dtype=np.int64)
        self.eta = np.array(eta)
        self.depth = np.array(depth)
        self.volume = np.array(length) * dx  # per unit width

    def kinematics(self, x, v, a):
        """(position, anchor, outward normal, velocity, acceleration) of each wall
        particle for nodal positions, velocities, accelerations (n_nodes, 2)."""
        return wall_kinematics(x, v, a, self.faces, self.seg, self.eta, self.depth)

    def nodal_load(self, force, n_nodes):
        """Full-dof load (2 n_nodes,) of the wall particles' forces (k, 2)."""
        out = np.zeros((n_nodes, 2))
        w = self.eta[:, None]
        np.add.at(out, self.faces[self.seg, 0], (1.0 - w) * force)
        np.add.at(out, self.faces[self.seg, 1], w * force)
        return out.ravel()


@njit(cache=True)
def wall_kinematics(x, v, a, faces, seg, eta, depth):
    """WallParticles.kinematics: wall particle k sits depth[k] below the point eta[k]
    of face seg[k] (nodes F, S), whose outward normal is its edge S - F turned right;
    it moves as that point does."""
    n = seg.shape[0]
    pos, anchor, normal = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    vel, acc = np.empty((n, 2)), np.empty((n, 2))
    for k in range(n):
        f, s = faces[seg[k], 0], faces[seg[k], 1]
        ex, ey = x[s, 0] - x[f, 0], x[s, 1] - x[f, 1]
        length = math.hypot(ex, ey)
        normal[k, 0], normal[k, 1] = ey / length, -ex / length
        w = eta[k]
        for d in range(2):
            anchor[k, d] = x[f, d] + w * (x[s, d] - x[f, d])
            pos[k, d] = anchor[k, d] - depth[k] * normal[k, d]
            vel[k, d] = (1.0 - w) * v[f, d] + w * v[s, d]
            acc[k, d] = (1.0 - w) * a[f, d] + w * a[s, d]
    return pos, anchor, normal, vel, acc


def water_wall_forces(walls, x, v, a, pos, vel, rho, mass, body_force, p):
    """The water-wall terms for nodal positions, velocities, accelerations x, v, a of the
    solid, the water (pos, vel, rho, mass), the tank frame's body force and the fluid
    parameters p (rho0, c0, h, alpha, beta, eta2, kernel). Returns (indices of the water near
    the walls, their acc and drho terms, each wall particle's reaction force)."""
    h = p.h
    wpos, anchor, normal, wvel, wacc = walls.kinematics(x, v, a)
    near = points_near(pos, wpos, 2 * h)
    fpos, frho = pos[near], rho[near]
    fpres = tait_pressure(frho, p.rho0, p.c0)
    wpres = wall_pressure(wpos, anchor, normal, wacc, fpos, frho, fpres, *body_force, h, p.kernel)
    wrho = density_from_pressure(wpres, p.rho0, p.c0)
    da, dr = np.zeros((len(near), 2)), np.zeros(len(near))
    wforce = np.zeros((len(wpos), 2))
    wall_rates(
        fpos, vel[near], frho, fpres, sound_speed(frho, p.rho0, p.c0), mass[near],
        wpos, wvel, wrho, wpres, p.rho0 * walls.volume, anchor, normal,
        p.c0, h, p.alpha, p.beta, p.eta2, p.kernel, da, dr, wforce,
    )  # fmt: skip
    return near, da, dr, wforce


@njit(cache=True, inline="always")
def in_front(px, py, anchor, normal, b):
    return (px - anchor[b, 0]) * normal[b, 0] + (py - anchor[b, 1]) * normal[b, 1] >= 0.0


@njit(cache=True)
def reach_cells(points, others, h):
    """Cells of side 2h over the box of both (non-empty) point sets, `points` sorted
    into them: (order, cell_start, x0, y0, nx, ny). Every point of `points` within 2h of
    a point of `others` lies in the 3 x 3 cells around that point's cell (its stencil of
    reach 1)."""
    size = 2.0 * h
    x0 = min(points[:, 0].min(), others[:, 0].min())
    y0 = min(points[:, 1].min(), others[:, 1].min())
    x1 = max(points[:, 0].max(), others[:, 0].max())
    y1 = max(points[:, 1].max(), others[:, 1].max())
    nx = int((x1 - x0) / size) + 1
    ny = int((y1 - y0) / size) + 1
    order, start = sort_into_cells(points, x0, y0, size, nx, ny)
    return order, start, x0, y0, nx, ny


@njit(cache=True, parallel=True)
def wall_pressure(wpos, anchor, normal, wacc, fpos, frho, fpres, bx, by, h, kernel):
    """Adami's extrapolated pressure of each wall particle (0 with no water in reach)."""
    nw = wpos.shape[0]
    out = np.zeros(nw)
    if fpos.shape[0] == 0:
        return out
    r2max = 4.0 * h * h
    order, start, x0, y0, nx, ny = reach_cells(fpos, wpos, h)
    for b in prange(nw):
        sw = 0.0
        sp = 0.0
        srx = 0.0
        sry = 0.0
        jx0, jx1, jy0, jy1 = stencil(wpos[b, 0], wpos[b, 1], x0, y0, 2.0 * h, nx, ny, 1)
        for jy in range(jy0, jy1 + 1):
            for m in range(start[jy * nx + jx0], start[jy * nx + jx1 + 1]):
                f = order[m]
                dx = wpos[b, 0] - fpos[f, 0]
                dy = wpos[b, 1] - fpos[f, 1]
                r2 = dx * dx + dy * dy
                if r2 >= r2max or not in_front(fpos[f, 0], fpos[f, 1], anchor, normal, b):
                    continue
                w = w_of(kernel, math.sqrt(r2), h)
                sw += w
                sp += fpres[f] * w
                srx += frho[f] * dx * w
                sry += frho[f] * dy * w
        if sw > 0.0:
            # clipped at 0: a wall does not pull on the water (and the equation of
            # state's inverse needs P > -B, which a fast-receding wall could cross)
            out[b] = max((sp + (bx - wacc[b, 0]) * srx + (by - wacc[b, 1]) * sry) / sw, 0.0)
    return out


@njit(cache=True, inline="always")
def pair_coefficient(
    dx, dy, du, dw, rho_f, p_f, c_f, rho_w, p_w, c0, m_other, h, alpha, beta, eta2, kernel
):
    """(momentum coefficient, continuity term) of a water-wall pair, the fluid's pair terms
    (sphfem.fluid.pair_terms) with the wall's sound speed c0: a_f += coef * (dx, dy),
    drho_f += cont, with (dx, dy) = r_f - r_w."""
    r2 = dx * dx + dy * dy
    r = math.sqrt(r2)
    f = dwdr_of(kernel, r, h) / r
    vdotr = du * dx + dw * dy
    visc = artificial_viscosity(
        vdotr, r2, h, eta2 * h * h, alpha, beta, 0.5 * (c_f + c0), 2.0 / (rho_f + rho_w)
    )
    coef = momentum(m_other, p_f / (rho_f * rho_f), p_w / (rho_w * rho_w), visc, f)
    return coef, continuity(m_other, vdotr, f)


@njit(cache=True, inline="always")
def water_wall_terms(
    f, b, fpos, fvel, frho, fpres, fsound, wpos, wvel, wrho, wpres, wmass, anchor, normal,
    c0, h, alpha, beta, eta2, kernel,
):  # fmt: skip
    """(in reach, momentum coefficient, continuity term, dx, dy) of water particle f and
    wall particle b. Flat arguments: packed in tuples, Numba ran this 20x slower."""
    dx = fpos[f, 0] - wpos[b, 0]
    dy = fpos[f, 1] - wpos[b, 1]
    r2 = dx * dx + dy * dy
    if r2 >= 4.0 * h * h or r2 == 0.0 or not in_front(fpos[f, 0], fpos[f, 1], anchor, normal, b):
        return False, 0.0, 0.0, dx, dy
    coef, cont = pair_coefficient(
        dx, dy, fvel[f, 0] - wvel[b, 0], fvel[f, 1] - wvel[b, 1], frho[f], fpres[f],
        fsound[f], wrho[b], wpres[b], c0, wmass[b], h, alpha, beta, eta2, kernel,
    )  # fmt: skip
    return True, coef, cont, dx, dy


@njit(cache=True, parallel=True)
def wall_rates(
    fpos, fvel, frho, fpres, fsound, fmass,
    wpos, wvel, wrho, wpres, wmass, anchor, normal,
    c0, h, alpha, beta, eta2, kernel, acc, drho, wforce,
):  # fmt: skip
    """Add the wall particles' pressure, viscosity and continuity terms to the water's
    acc and drho (rows of fpos), and write each wall particle's reaction wforce."""
    nf, nw = fpos.shape[0], wpos.shape[0]
    if nf == 0 or nw == 0:
        return
    size = 2.0 * h
    w_order, w_start, x0, y0, nx, ny = reach_cells(wpos, fpos, h)
    for f in prange(nf):
        jx0, jx1, jy0, jy1 = stencil(fpos[f, 0], fpos[f, 1], x0, y0, size, nx, ny, 1)
        for jy in range(jy0, jy1 + 1):
            for m in range(w_start[jy * nx + jx0], w_start[jy * nx + jx1 + 1]):
                near, coef, cont, dx, dy = water_wall_terms(
                    f, w_order[m], fpos, fvel, frho, fpres, fsound, wpos, wvel, wrho, wpres,
                    wmass, anchor, normal, c0, h, alpha, beta, eta2, kernel,
                )  # fmt: skip
                if near:
                    acc[f, 0] += coef * dx
                    acc[f, 1] += coef * dy
                    drho[f] += cont
    f_order, f_start, x0, y0, nx, ny = reach_cells(fpos, wpos, h)
    for b in prange(nw):
        fx = 0.0
        fy = 0.0
        jx0, jx1, jy0, jy1 = stencil(wpos[b, 0], wpos[b, 1], x0, y0, size, nx, ny, 1)
        for jy in range(jy0, jy1 + 1):
            for m in range(f_start[jy * nx + jx0], f_start[jy * nx + jx1 + 1]):
                f = f_order[m]
                near, coef, _, dx, dy = water_wall_terms(
                    f, b, fpos, fvel, frho, fpres, fsound, wpos, wvel, wrho, wpres, wmass,
                    anchor, normal, c0, h, alpha, beta, eta2, kernel,
                )  # fmt: skip
                if near:
                    fx -= fmass[f] * coef * dx
                    fy -= fmass[f] * coef * dy
        wforce[b, 0] = fx
        wforce[b, 1] = fy
