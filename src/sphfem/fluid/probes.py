"""Measurements of the particle field at fixed points of the tank frame.

* Pressure at a point: a linear moving-least-squares fit over the fluid
  particles within 2h. A linear fit reproduces the hydrostatic profile
  exactly, so a probe on a wall reads the wall pressure, not the pressure
  half a spacing inside (which a plain kernel average would give: mirror
  ghosts copy their source's pressure).
* Free-surface elevation at x: the height where the kernel colour function
  C(x, y) = sum_j V_j W(x - r_j) (ghosts included) first falls below 1/2,
  scanning up from the bottom; 1/2 is its value on a flat free surface.

Both weigh with the cubic spline (kernel.kernel_w) whatever kernel the scheme takes,
so that runs with different kernels are measured alike.

Near a solid: the pressure fit takes the particles as the SPH pairs do, none
across the solid (the blocking segments of `blockers.py`), so a probe beside a
3 mm baffle reads its own side's water, not a mix of both sides. There the colour
cannot tell whether the point is wet: the solid holds no particles, so beside a
wet face the colour is that of a free surface. A point within 2h of a solid is wet
when a particle it sees lies within h of it. Where a
solid stands on a surface probe's vertical line, the scan starts h above the
solid's top there (inside the solid the colour is low, and the scan would stop at
once); if the colour is already below 1/2 there (the solid stands out of the
water), the probe reads 0.
"""

import math

import numpy as np
from numba import njit

from sphfem.fluid.blockers import segment_clear_of_box
from sphfem.fluid.kernel import kernel_w
from sphfem.fluid.neighbours import stencil


@njit(cache=True)
def segments_near(px, py, seg, reach):
    """Indices of the segments (rows ax, ay, bx, by) whose bounding box comes within
    `reach` of the point: only those can cut a line of sight from it to a neighbour."""
    out = np.empty(seg.shape[0], dtype=np.int64)
    m = 0
    for k in range(seg.shape[0]):
        if not segment_clear_of_box(seg, k, px - reach, px + reach, py - reach, py + reach):
            out[m] = k
            m += 1
    return out[:m]


@njit(cache=True)
def sight_blocked(px, py, qx, qy, seg, near):
    """Does one of the segments `near` (rows of seg) cut the line from the probe point p
    to the particle q? Strictly: p and q on opposite sides of the segment's line, the
    segment's ends not both on one side of the sight line. A probe may sit on a face (the
    pressure on a baffle): the face it sits on does not hide its own side's water."""
    for k in near:
        ax, ay, bx, by = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
        d1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        d2 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
        d3 = (qx - px) * (ay - py) - (qy - py) * (ax - px)
        d4 = (qx - px) * (by - py) - (qy - py) * (bx - px)
        if d1 * d2 < 0.0 and d3 * d4 <= 0.0:
            return True
    return False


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
def _nearest_seen(px, py, pos, order, n_fluid, cell_start, x0, y0, cell_size, nx, ny, reach, seg,
                  near):  # fmt: skip
    """Distance from the point to the nearest fluid particle it sees (inf if none)."""
    jx0, jx1, jy0, jy1 = stencil(px, py, x0, y0, cell_size, nx, ny, reach)
    best = np.inf
    for jy in range(jy0, jy1 + 1):
        for m in range(cell_start[jy * nx + jx0], cell_start[jy * nx + jx1 + 1]):
            if order[m] >= n_fluid:
                continue
            r = math.sqrt((px - pos[m, 0]) ** 2 + (py - pos[m, 1]) ** 2)
            if r < best and not sight_blocked(px, py, pos[m, 0], pos[m, 1], seg, near):
                best = r
    return best


@njit(cache=True)
def pressure_at(
    points, pos, vol, pres, order, n_fluid, cell_start, x0, y0, cell_size, nx, ny, reach, h,
    seg,
):  # fmt: skip
    """Pressure at each point (0 where the point is dry, colour < 1/2); `seg`: the
    blocking segments (n, 4), none seen across."""
    out = np.zeros(points.shape[0])
    for q in range(points.shape[0]):
        px, py = points[q, 0], points[q, 1]
        near = segments_near(px, py, seg, reach)
        if len(near) == 0:
            if _colour(px, py, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h) < 0.5:
                continue
        elif _nearest_seen(px, py, pos, order, n_fluid, cell_start, x0, y0, cell_size, nx, ny,
                           reach, seg, near) > h:  # fmt: skip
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
                if len(near) and sight_blocked(px, py, pos[m, 0], pos[m, 1], seg, near):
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
def surface_at(xs, start, top, step, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h):
    """Free-surface elevation at each x: scan from y = start (0, or above a solid there)
    up to `top` in `step`."""
    out = np.empty(xs.size)
    for q in range(xs.size):
        x, y_first = xs[q], start[q]
        nsteps = int((top - y_first) / step) + 1
        prev = _colour(x, y_first, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h)
        out[q] = top
        if prev < 0.5:
            out[q] = 0.0
            continue
        for k in range(1, nsteps + 1):
            y = y_first + k * step
            cur = _colour(x, y, pos, vol, cell_start, x0, y0, cell_size, nx, ny, reach, h)
            if cur < 0.5:
                out[q] = y - step * (0.5 - cur) / (prev - cur)
                break
            prev = cur
    return out


def scan_start(xs, seg, h):
    """Where each surface scan starts: 0, or h above the highest point where the vertical
    line x meets a segment (rows ax, ay, bx, by of a solid's boundary)."""
    start = np.zeros(len(xs))
    if len(seg) == 0:
        return start
    ax, ay, bx, by = seg.T
    upright = bx == ax
    run = np.where(upright, 1.0, bx - ax)
    for q, x in enumerate(xs):
        meets = (np.minimum(ax, bx) <= x) & (x <= np.maximum(ax, bx))
        if meets.any():
            y = np.where(upright, np.maximum(ay, by), ay + (x - ax) / run * (by - ay))
            start[q] = y[meets].max() + h
    return start
