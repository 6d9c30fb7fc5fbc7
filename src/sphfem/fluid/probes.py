"""Measurements of the particle field at fixed points of the tank frame.

* Pressure at a point: a linear moving-least-squares fit over the fluid
  particles within 2h. A linear fit reproduces the hydrostatic profile
  exactly, so a probe on a wall reads the wall pressure, not the pressure
  half a spacing inside (which a plain kernel average would give: mirror
  ghosts copy their source's pressure).
* Free-surface elevation at x: the height where the kernel colour function
  C(x, y) = sum_j V_j W(x - r_j) (ghosts included) first falls below 1/2,
  scanning up from the bottom; 1/2 is its value on a flat free surface.
"""

import math

import numpy as np
from numba import njit

from sphfem.fluid.kernel import kernel_w
from sphfem.fluid.neighbours import stencil


@njit(cache=True)
def _colour(px, py, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h):
    jx0, jx1, jy0, jy1 = stencil(px, py, x0, y0, cell_size, nx, ny, reach)
    s = 0.0
    for jy in range(jy0, jy1 + 1):
        for m in range(cell_start[jy * nx + jx0], cell_start[jy * nx + jx1 + 1]):
            r = math.sqrt((px - pos[m, 0]) ** 2 + (py - pos[m, 1]) ** 2)
            s += vol[m] * kernel_w(r, h)
    return s


@njit(cache=True)
def pressure_at(
    points, pos, vol, pres, order, n_fluid, cell_start, x0, y0, cell_size, nx, ny, reach, h
):
    """Pressure at each point (0 where the point is dry, colour < 1/2)."""
    out = np.zeros(points.shape[0])
    for q in range(points.shape[0]):
        px, py = points[q, 0], points[q, 1]
        if _colour(px, py, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h) < 0.5:
            continue
        a = np.zeros((3, 3))
        b = np.zeros(3)
        jx0, jx1, jy0, jy1 = stencil(px, py, x0, y0, cell_size, nx, ny, reach)
        for jy in range(jy0, jy1 + 1):
            for m in range(cell_start[jy * nx + jx0], cell_start[jy * nx + jx1 + 1]):
                if order[m] >= n_fluid:
                    continue
                dx = pos[m, 0] - px
                dy = pos[m, 1] - py
                w = vol[m] * kernel_w(math.sqrt(dx * dx + dy * dy), h)
                if w == 0.0:
                    continue
                basis = (1.0, dx / h, dy / h)
                for i in range(3):
                    b[i] += w * basis[i] * pres[m]
                    for j in range(3):
                        a[i, j] += w * basis[i] * basis[j]
        if a[0, 0] == 0.0:
            continue
        # a well-posed linear fit needs the particles to span both directions
        if abs(np.linalg.det(a)) > 1e-6 * a[0, 0] ** 3:
            out[q] = np.linalg.solve(a, b)[0]
        else:
            out[q] = b[0] / a[0, 0]
    return out


@njit(cache=True)
def surface_at(xs, top, step, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h):
    """Free-surface elevation at each x (scan from y = 0 up to `top` in `step`)."""
    out = np.empty(xs.size)
    nsteps = int(top / step) + 1
    for q in range(xs.size):
        x = xs[q]
        prev = _colour(x, 0.0, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h)
        out[q] = top
        if prev < 0.5:
            out[q] = 0.0
            continue
        for k in range(1, nsteps + 1):
            y = k * step
            cur = _colour(x, y, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h)
            if cur < 0.5:
                out[q] = y - step * (0.5 - cur) / (prev - cur)
                break
            prev = cur
    return out
