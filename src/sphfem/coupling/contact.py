"""Detection of invading particles against a solid's boundary (docs/method.md section 4).

The boundary is a closed counter-clockwise chain of segments (F, S) of the
solid's current nodes. Segments are binned into square cells of side
`radius`, each listed in every cell within one cell of its bounding box; a
particle looks only at its own cell's list, which holds every segment within
radius of it, each once (visiting the 3 x 3 cells around it instead met most
segments two or three times), so the search costs O(particles near the
solid), not particles x segments.

A particle is inside when it lies on the inner side of its nearest boundary
feature: the nearest point c on the nearest segment, and the sign of
(p - c) . n with n the segment's outward normal, or, where c is a shared
vertex, the mean of the two normals there (the pseudo-normal, which makes the
sign right at corners). Invaders deeper than `radius` below the surface are
not seen: the caller chooses radius above the largest step displacement.
"""

import math

import numpy as np
from numba import njit

from sphfem.fluid.blockers import segment_clear_of_box, segments_cross
from sphfem.geometry import bin_segments, segment_ends


@njit(cache=True)
def find_invaders(pos, x, seg, radius, keep=None, gap=0.0, clearance=None):
    """Particles of `pos` inside the polygon (x[seg]) or outside it by less than `gap`,
    and those of `keep` (a mask, if given) that are outside but within radius of it.
    With `clearance` (an array (n,)), each particle's distance to the surface goes into
    it: 0 inside, at most radius outside (radius where no segment is nearer).

    The chain may be open (faces lying on a tank wall left out by the caller): an end
    vertex then uses its one segment's normal.

    Returns (particle, segment, eta, normal (k, 2), invasion (k, 2)): invasion O is the
    vector from the particle to the nearest surface point, eta in [0, 1] the position of
    that point along segment (F, S), normal the segment's outward unit normal (so
    n . O > 0 inside, < 0 for a kept particle outside). With gap > 0 an outside
    particle's normal is the direction from that point to it instead: the same on a
    face, and radial off a vertex, where the surface held `gap` away is a circle.
    """
    n_seg = seg.shape[0]
    # segment normals and vertex pseudo-normals (each node is the S of one segment and
    # the F of the next in a closed chain)
    nrm = np.empty((n_seg, 2))
    for k in range(n_seg):
        dx = x[seg[k, 1], 0] - x[seg[k, 0], 0]
        dy = x[seg[k, 1], 1] - x[seg[k, 0], 1]
        length = math.hypot(dx, dy)
        nrm[k, 0] = dy / length
        nrm[k, 1] = -dx / length
    # the segments ending (prev) and starting (next) where segment k starts and ends
    ending_at = -np.ones(x.shape[0], dtype=np.int64)
    starting_at = -np.ones(x.shape[0], dtype=np.int64)
    for m in range(n_seg):
        ending_at[seg[m, 1]] = m
        starting_at[seg[m, 0]] = m
    prev = np.empty(n_seg, dtype=np.int64)
    nxt = np.empty(n_seg, dtype=np.int64)
    for k in range(n_seg):
        prev[k] = ending_at[seg[k, 0]]
        nxt[k] = starting_at[seg[k, 1]]
    xmin, xmax = x[:, 0].min() - radius, x[:, 0].max() + radius
    ymin, ymax = x[:, 1].min() - radius, x[:, 1].max() + radius
    nx = max(1, int((xmax - xmin) / radius) + 1)
    ny = max(1, int((ymax - ymin) / radius) + 1)
    seg_xy = segment_ends(x, seg)
    seg_list, start = bin_segments(seg_xy, xmin, ymin, radius, nx, ny, 1)
    out_p, out_s, out_eta = [], [], []
    out_n, out_o = [], []
    for i in range(pos.shape[0]):
        px, py = pos[i, 0], pos[i, 1]
        if clearance is not None:
            clearance[i] = radius
        if px < xmin or px > xmax or py < ymin or py > ymax:
            continue
        ci = int((px - xmin) / radius)
        cj = int((py - ymin) / radius)
        best = -1
        best_d2 = radius * radius
        best_eta = 0.0
        c = min(cj, ny - 1) * nx + min(ci, nx - 1)
        for q in range(start[c], start[c + 1]):
            k = seg_list[q]
            ax, ay = seg_xy[k, 0], seg_xy[k, 1]
            ex, ey = seg_xy[k, 2] - ax, seg_xy[k, 3] - ay
            t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
            t = min(max(t, 0.0), 1.0)
            d2 = (ax + t * ex - px) ** 2 + (ay + t * ey - py) ** 2
            if d2 < best_d2 or (d2 == best_d2 and best >= 0 and k < best):
                best, best_d2, best_eta = k, d2, t
        if best < 0:
            continue
        k = best
        ax, ay = x[seg[k, 0], 0], x[seg[k, 0], 1]
        bx, by = x[seg[k, 1], 0], x[seg[k, 1], 1]
        cx = ax + best_eta * (bx - ax)
        cy = ay + best_eta * (by - ay)
        nx_, ny_ = nrm[k, 0], nrm[k, 1]
        sx, sy = nx_, ny_
        if best_eta == 0.0 and prev[k] >= 0:  # the vertex F, shared with the previous one
            sx, sy = nx_ + nrm[prev[k], 0], ny_ + nrm[prev[k], 1]
        elif best_eta == 1.0 and nxt[k] >= 0:  # the vertex S, shared with the next one
            sx, sy = nx_ + nrm[nxt[k], 0], ny_ + nrm[nxt[k], 1]
        outside = (px - cx) * sx + (py - cy) * sy >= 0.0
        if clearance is not None:
            clearance[i] = math.sqrt(best_d2) if outside else 0.0
        if outside and (keep is None or not keep[i]) and not best_d2 < gap * gap:
            continue  # outside (or on the surface), and not within gap of it
        if outside and gap > 0.0 and best_d2 > 0.0:
            d = math.sqrt(best_d2)
            nx_, ny_ = (px - cx) / d, (py - cy) / d
        out_p.append(i)
        out_s.append(k)
        out_eta.append(best_eta)
        out_n.append((nx_, ny_))
        out_o.append((cx - px, cy - py))
    k = len(out_p)
    normal = np.empty((k, 2))
    invasion = np.empty((k, 2))
    for q in range(k):
        normal[q, 0], normal[q, 1] = out_n[q]
        invasion[q, 0], invasion[q, 1] = out_o[q]
    return (
        np.array(out_p, dtype=np.int64),
        np.array(out_s, dtype=np.int64),
        np.array(out_eta),
        normal,
        invasion,
    )


@njit(cache=True)
def tunnelled(old, new, x, seg, cell, which=None):
    """True for the particles whose straight step old -> new crosses two boundary
    segments that share no node: they went through the solid (in by one face, out by
    another). Crossing two neighbouring segments is a cut across a corner, which a
    particle sliding round it may make, and does not count. old, new: (n, 2); x[seg]
    the boundary as it is now. The segments are binned in square cells of side `cell`
    (a step is usually far shorter), and a step tries those of the cells its box meets.
    `which`: indices of the particles to test (the result is then one per index)."""
    n_seg = seg.shape[0]
    n_test = old.shape[0] if which is None else which.shape[0]
    out = np.zeros(n_test, dtype=np.bool_)
    if n_seg == 0:
        return out
    seg_xy = segment_ends(x, seg)
    xmin, ymin = x[:, 0].min(), x[:, 1].min()
    nx = int((x[:, 0].max() - xmin) / cell) + 1
    ny = int((x[:, 1].max() - ymin) / cell) + 1
    seg_list, start = bin_segments(seg_xy, xmin, ymin, cell, nx, ny, 0)
    crossed = np.empty(seg_list.shape[0], dtype=np.int64)
    for r in range(n_test):
        i = r if which is None else which[r]
        lox, hix = min(old[i, 0], new[i, 0]), max(old[i, 0], new[i, 0])
        loy, hiy = min(old[i, 1], new[i, 1]), max(old[i, 1], new[i, 1])
        i0, i1 = int(math.floor((lox - xmin) / cell)), int(math.floor((hix - xmin) / cell))
        j0, j1 = int(math.floor((loy - ymin) / cell)), int(math.floor((hiy - ymin) / cell))
        if i1 < 0 or j1 < 0 or i0 >= nx or j0 >= ny:
            continue  # the step's box misses the solid's
        n_crossed = 0
        for cj in range(max(j0, 0), min(j1, ny - 1) + 1):
            for ci in range(max(i0, 0), min(i1, nx - 1) + 1):
                c = cj * nx + ci
                for q in range(start[c], start[c + 1]):
                    k = seg_list[q]
                    if segment_clear_of_box(seg_xy, k, lox, hix, loy, hiy):
                        continue  # the step's box misses the segment's
                    if segments_cross(
                        old[i, 0], old[i, 1], new[i, 0], new[i, 1],
                        seg_xy[k, 0], seg_xy[k, 1], seg_xy[k, 2], seg_xy[k, 3],
                    ):  # fmt: skip
                        crossed[n_crossed] = k  # (a segment in two cells: listed twice)
                        n_crossed += 1
        # through if two of the crossed segments share no node (in any order)
        for a in range(n_crossed):
            for b in range(a):
                p, q = crossed[a], crossed[b]
                if not (
                    seg[p, 0] == seg[q, 0]
                    or seg[p, 0] == seg[q, 1]
                    or seg[p, 1] == seg[q, 0]
                    or seg[p, 1] == seg[q, 1]
                ):
                    out[r] = True
    return out
