"""Line segments that block SPH interactions (docs/method.md section 2, solids in the water).

A thin solid (the 3 mm baffle, while the kernel reaches 2h = 4 mm) must not let
particles on its two sides interact: a pair whose line of sight crosses one of
the solid's boundary segments is skipped. The fluid only sees segments here,
not the solid that owns them.

Segments are listed per cell of the neighbour grid: cell c lists every segment
whose bounding box meets the block of cells a particle in c searches, so a
pair (i, j) with i in c can only be cut by a segment of c's list. From those
lists each particle near a solid gets its own: the segments within the search
radius of it, and its clearance d, the distance to
the nearest segment. A segment that cuts the pair (i, j) has a point on the line
of sight at d_i or more from i and d_j or more from j, so only pairs with
d_i + d_j <= r_ij need the segment tests: in a layer of water along a face, the
pairs of its first row and those that reach across.
"""

import math

import numpy as np
from numba import njit

from sphfem.geometry import bin_segments_in, segment_window


@njit(cache=True)
def segments_cross(p1x, p1y, p2x, p2y, q1x, q1y, q2x, q2y):
    """Do the segments p1-p2 and q1-q2 intersect (touching counts)?"""
    d1 = (q2x - q1x) * (p1y - q1y) - (q2y - q1y) * (p1x - q1x)
    d2 = (q2x - q1x) * (p2y - q1y) - (q2y - q1y) * (p2x - q1x)
    d3 = (p2x - p1x) * (q1y - p1y) - (p2y - p1y) * (q1x - p1x)
    d4 = (p2x - p1x) * (q2y - p1y) - (p2y - p1y) * (q2x - p1x)
    return d1 * d2 <= 0.0 and d3 * d4 <= 0.0 and not (d1 == 0.0 and d2 == 0.0)


@njit(cache=True, inline="always")
def segment_clear_of_box(seg, k, lox, hix, loy, hiy):
    """Does segment k of seg (rows ax, ay, bx, by) lie clear of the box [lox, hix] x
    [loy, hiy] (then it cannot cross a segment inside the box)?"""
    return (
        max(seg[k, 0], seg[k, 2]) < lox
        or min(seg[k, 0], seg[k, 2]) > hix
        or max(seg[k, 1], seg[k, 3]) < loy
        or min(seg[k, 1], seg[k, 3]) > hiy
    )


@njit(cache=True, inline="always")
def _grid_cell(w, window, nx):
    """The cell of the nx-wide grid that is cell w of the block `window` (i_off, j_off,
    wnx, wny), both numbered row by row."""
    i_off, j_off, wnx, _ = window
    return (w // wnx + j_off) * nx + w % wnx + i_off


@njit(cache=True)
def particle_blockers(pos, cell_start, nx, seg, seg_list, seg_start, window, radius):
    """Per point (sorted into the nx-wide grid's cells, cell_start as the neighbour
    search has it): the segments within `radius` of it, list[begin[k]:end[k]], and its
    clearance, the distance to the nearest segment of its cell's list (inf where that
    list is empty). seg_list, seg_start are the lists of the block of cells `window`
    (i_off, j_off, wnx, wny) of `bin_blockers`; points outside it have none. A cell's
    list holds every segment within radius of its points, so the clearance is exact
    below radius and at least radius above it, as the test d_i + d_j <= r_ij of pairs
    shorter than radius needs."""
    n = pos.shape[0]
    wnx, wny = window[2], window[3]
    clearance = np.full(n, np.inf)
    begin = np.zeros(n, dtype=np.int64)
    end = np.zeros(n, dtype=np.int64)
    inv_len2 = np.empty(seg.shape[0])  # 1 / |b - a|^2: no division per distance
    for s in range(seg.shape[0]):
        e2 = (seg[s, 2] - seg[s, 0]) ** 2 + (seg[s, 3] - seg[s, 1]) ** 2
        inv_len2[s] = 1.0 / e2 if e2 > 0.0 else 0.0
    size = 0  # room for every listed segment of every point in a listed cell
    for w in range(wnx * wny):
        c = _grid_cell(w, window, nx)
        size += (cell_start[c + 1] - cell_start[c]) * (seg_start[w + 1] - seg_start[w])
    near = np.empty(size, dtype=np.int64)
    r2 = radius * radius
    m = 0
    for w in range(wnx * wny):
        if seg_start[w + 1] == seg_start[w]:
            continue
        c = _grid_cell(w, window, nx)
        for k in range(cell_start[c], cell_start[c + 1]):
            px, py = pos[k, 0], pos[k, 1]
            begin[k] = m
            best = np.inf
            for q in range(seg_start[w], seg_start[w + 1]):
                s = seg_list[q]
                ax, ay = seg[s, 0], seg[s, 1]
                ex, ey = seg[s, 2] - ax, seg[s, 3] - ay
                t = min(max(((px - ax) * ex + (py - ay) * ey) * inv_len2[s], 0.0), 1.0)
                d2 = (ax + t * ex - px) ** 2 + (ay + t * ey - py) ** 2
                best = min(best, d2)
                if d2 < r2:
                    near[m] = s
                    m += 1
            end[k] = m
            clearance[k] = math.sqrt(best)
    return begin, end, near, clearance


def bin_blockers(seg, x0, y0, cell_size, nx, ny, reach):
    """Segments per cell of the neighbour grid (see the module docstring), over the block
    of cells that lists any: (segment list, start, window (i_off, j_off, wnx, wny)). The
    whole grid's lists cost 25 us a step on the baffle's tank (16,275 cells, 328 listed),
    most of it passing over the empty cells."""
    window = segment_window(seg, x0, y0, cell_size, nx, ny, reach)
    seg_list, seg_start = bin_segments_in(seg, x0, y0, cell_size, reach, *window)
    return seg_list, seg_start, window


def no_blockers(n):
    """The empty blocker set of n points: segments, per-point (begin, end, list),
    clearance."""
    zero = np.zeros(n, dtype=np.int64)
    return np.zeros((0, 4)), zero, zero, np.zeros(0, dtype=np.int64), np.full(n, np.inf)
