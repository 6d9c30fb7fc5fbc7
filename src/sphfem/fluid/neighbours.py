"""Cell-linked list neighbour search, apart from any physics.

Particles are binned into square cells by a counting sort. A search radius
spans `reach` cells, so the neighbours of a point lie in the
(2 reach + 1)^2 block of cells around it; the cells of one row of that block
are contiguous in cell order. Cells of half the kernel support (h, reach 2)
test about 40 % fewer candidates than cells of 2h (reach 1): measured 33 %
faster on the headline tank with one thread.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class CellGrid:
    """A fixed grid of cells covering the search domain."""

    x0: float
    y0: float
    cell_size: float
    nx: int
    ny: int
    reach: int  # cells spanned by the search radius

    @classmethod
    def covering(cls, xmin, ymin, xmax, ymax, radius, cells_per_radius=2):
        cell_size = radius / cells_per_radius
        nx = max(1, int(np.ceil((xmax - xmin) / cell_size)))
        ny = max(1, int(np.ceil((ymax - ymin) / cell_size)))
        return cls(float(xmin), float(ymin), float(cell_size), nx, ny, int(cells_per_radius))

    @property
    def cells(self):
        """(x0, y0, cell_size, nx, ny): the grid as the compiled cell functions take it."""
        return self.x0, self.y0, self.cell_size, self.nx, self.ny

    @property
    def search(self):
        """`cells` and reach: the grid as the compiled neighbour loops take it."""
        return (*self.cells, self.reach)


@njit(cache=True, inline="always")
def cell_of(x, y, x0, y0, cell_size, nx, ny):
    """(cx, cy) of a point, clamped into the grid."""
    cx = int((x - x0) / cell_size)
    cy = int((y - y0) / cell_size)
    cx = min(max(cx, 0), nx - 1)
    cy = min(max(cy, 0), ny - 1)
    return cx, cy


@njit(cache=True, inline="always")
def stencil(x, y, x0, y0, cell_size, nx, ny, reach):
    """Cell ranges (jx0, jx1, jy0, jy1), inclusive, holding all points within reach cells."""
    cx, cy = cell_of(x, y, x0, y0, cell_size, nx, ny)
    return max(cx - reach, 0), min(cx + reach, nx - 1), max(cy - reach, 0), min(cy + reach, ny - 1)


@njit(cache=True)
def sort_into_cells(pos, x0, y0, cell_size, nx, ny):
    """Counting sort of points into cells.

    Returns (order, cell_start): points order[cell_start[c]:cell_start[c+1]]
    lie in cell c = cy * nx + cx. Stable, hence deterministic.
    """
    n = pos.shape[0]
    ncell = nx * ny
    cell = np.empty(n, dtype=np.int64)
    # one array of ncell + 1: the counts, then each cell's end, then (filled from the
    # back) each cell's start. The grid covers the whole tank, which may hold many more
    # cells than particles (9 per particle in the dam break's mostly empty tank), and
    # copies of it cost more than the sort itself: with two copies, 144 ms a step for
    # 10^6 particles, without them 17 ms (benchmarks/bench_scaling.py)
    cell_start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx, cy = cell_of(pos[i, 0], pos[i, 1], x0, y0, cell_size, nx, ny)
        c = cy * nx + cx
        cell[i] = c
        cell_start[c] += 1
    for c in range(1, ncell):
        cell_start[c] += cell_start[c - 1]
    cell_start[ncell] = n
    order = np.empty(n, dtype=np.int64)
    for i in range(n - 1, -1, -1):  # from the back, so that each cell keeps index order
        c = cell[i]
        cell_start[c] -= 1
        order[cell_start[c]] = i
    return order, cell_start


def brute_force_pairs(pos, radius):
    """All pairs (i < j) closer than radius; O(N^2), for tests only."""
    d = pos[:, None, :] - pos[None, :, :]
    r = np.sqrt((d**2).sum(-1))
    i, j = np.nonzero((r < radius) & (np.arange(len(pos))[:, None] < np.arange(len(pos))))
    return set(zip(i.tolist(), j.tolist(), strict=True))


@njit(cache=True)
def _cell_pairs(sorted_pos, order, cell_start, x0, y0, cell_size, nx, ny, reach, radius):
    n = sorted_pos.shape[0]
    out = []
    r2max = radius * radius
    for k in range(n):
        jx0, jx1, jy0, jy1 = stencil(
            sorted_pos[k, 0], sorted_pos[k, 1], x0, y0, cell_size, nx, ny, reach
        )
        for jy in range(jy0, jy1 + 1):
            for m in range(cell_start[jy * nx + jx0], cell_start[jy * nx + jx1 + 1]):
                if m == k:
                    continue
                dx = sorted_pos[k, 0] - sorted_pos[m, 0]
                dy = sorted_pos[k, 1] - sorted_pos[m, 1]
                if dx * dx + dy * dy < r2max:
                    i, j = order[k], order[m]
                    if i < j:
                        out.append((i, j))
    return out


@njit(cache=True)
def closest_pair(sorted_pos, order, n_fluid, cell_start, x0, y0, cell_size, nx, ny, reach):
    """The smallest distance between two of the points order < n_fluid (the fluid
    particles, not their ghosts) within the search radius of each other; inf if no
    two are. Two particles far closer than the spacing are a pair the kernel no longer
    holds apart (the tensile or pairing instability)."""
    best = np.inf
    for k in range(sorted_pos.shape[0]):
        if order[k] >= n_fluid:
            continue
        jx0, jx1, jy0, jy1 = stencil(
            sorted_pos[k, 0], sorted_pos[k, 1], x0, y0, cell_size, nx, ny, reach
        )
        for jy in range(jy0, jy1 + 1):
            for m in range(cell_start[jy * nx + jx0], cell_start[jy * nx + jx1 + 1]):
                if m > k and order[m] < n_fluid:
                    dx = sorted_pos[k, 0] - sorted_pos[m, 0]
                    dy = sorted_pos[k, 1] - sorted_pos[m, 1]
                    best = min(best, dx * dx + dy * dy)
    return np.sqrt(best) if best <= (reach * cell_size) ** 2 else np.inf


def cell_list_pairs(pos, grid: CellGrid, radius):
    """All pairs (i < j) closer than radius found through the cell list (tests)."""
    order, start = sort_into_cells(pos, *grid.cells)
    pairs = _cell_pairs(
        pos[order],
        order,
        start,
        *grid.search,
        radius,
    )
    return {(int(i), int(j)) for i, j in pairs}
