"""The contact passes of one coupled step, compiled in one piece (frictionless contact).

The same algorithm as the reference path in `step.advance_coupled` (which handles the
no-slip rows too, and is what the tests compare this with): search the invaders of
the predicted particles against the solid as predicted at t + dt, solve the augmented
system by its Schur complement on the banded Cholesky factor K^ = U^T U of the
Wilson-theta step (G K^-1 G^T = W^T W with W = U^-T G^T), release pulling
constraints, search again against the moved solid, and repeat until no new particle
is inside. One call instead of some forty small NumPy operations per pass.
"""

import math

import numpy as np
from numba import njit

from sphfem.compiled import FASTMATH
from sphfem.coupling.contact import find_invaders
from sphfem.coupling.solve import constraint_matrix


@njit(cache=True, fastmath=FASTMATH)
def constraint_compliance(c, gs):
    """W = U^-T G^T (n, m) and W^T W = G K^-1 G^T (m, m), for K^ = U^T U with U upper
    banded (LAPACK storage c[kd + i - j, j] = U[i, j]) and the constraint rows G (m, n).
    The forward solve takes all m columns at once, row by row: its innermost loop runs
    over the columns, contiguous in memory (5x faster than column by column, whose
    inner loop is one long dependency chain over strided rows)."""
    kd = c.shape[0] - 1
    m, n = gs.shape
    w = np.empty((n, m))  # G^T, a copy: G is still needed
    for a in range(m):
        for i in range(n):
            w[i, a] = gs[a, i]
    for j in range(n):
        for i in range(max(0, j - kd), j):
            u = c[kd + i - j, j]
            for a in range(m):
                w[j, a] -= u * w[i, a]
        d = 1.0 / c[kd, j]
        for a in range(m):
            w[j, a] *= d
    return w, w.T @ w


@njit(cache=True)
def band_back(c, y):
    """x = U^-1 y for U upper banded (LAPACK storage), y (n,)."""
    kd = c.shape[0] - 1
    n = y.shape[0]
    x = y.copy()
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, min(n, i + kd + 1)):
            s -= c[kd + i - j, j] * x[j]
        x[i] = s / c[kd, i]
    return x


@njit(cache=True)
def predicted_nodes(x_now, free, du_free_dofs):
    """Nodal positions x_now + the free-dof displacement increment."""
    x = x_now.copy()
    for a in range(free.shape[0]):
        x[free[a] // 2, free[a] % 2] += du_free_dofs[a]
    return x


@njit(cache=True)
def solve_active_set(schur, target, max_iterations):
    """(kappa, active rows) of S kappa = target with the pulling (kappa > 0) rows
    released."""
    k = target.shape[0]
    active = np.ones(k, dtype=np.bool_)
    kappa = np.zeros(k)
    for _ in range(max_iterations):
        idx = np.nonzero(active)[0]
        kappa[:] = 0.0
        if len(idx):
            sub = np.empty((len(idx), len(idx)))
            for a in range(len(idx)):
                for b in range(len(idx)):
                    sub[a, b] = schur[idx[a], idx[b]]
            sol = np.linalg.solve(sub, target[idx])
            for a in range(len(idx)):
                kappa[idx[a]] = sol[a]
        pulling = active & (kappa > 0.0)
        if not pulling.any():
            break
        active &= ~pulling
    return kappa, active


@njit(cache=True)
def within_reach(clearance, keep, x, x_first, extra):
    """Indices of the particles that may be inside the solid at nodes x, or within
    `extra` of it, given their clearance from it at nodes x_first: every surface point
    (between its segment's ends) moved by at most the largest nodal motion, so a particle
    whose clearance exceeds that (plus extra) is still outside; those of `keep` too."""
    drift2 = 0.0
    for k in range(x.shape[0]):
        d2 = (x[k, 0] - x_first[k, 0]) ** 2 + (x[k, 1] - x_first[k, 1]) ** 2
        drift2 = max(drift2, d2)
    reach = math.sqrt(drift2) * (1.0 + 1e-9) + extra
    out = np.empty(clearance.shape[0], dtype=np.int64)
    m = 0
    for i in range(clearance.shape[0]):
        if keep[i] or clearance[i] <= reach:
            out[m] = i
            m += 1
    return out[:m]


@njit(cache=True)
def contact_passes(
    pos, x_now, faces, du_free, known, free, free_index, c, mass, dt, theta, radius,
    aim, tolerance, max_passes, max_active_set_iterations, gap=0.0,
):  # fmt: skip
    """Frictionless contact of particles `pos` (those near the solid) with the solid.

    du_free: K^-1 rhs (the contact-free du_tau); known: the part of du independent of
    du_tau; free: full dof of each free dof; c: the banded factor of K^.
    aim: how far outside the surface an invader is put (step.contact_aim); gap: the
    distance within which an outside particle counts as an invader (see step.py).
    Returns (part, du_particles (k, 2), du_tau, contact load on the free dofs (the full
    2m/dt^2 force), indices of the particles left inside deeper than tolerance radius),
    particle indices into pos."""
    th3 = theta**3
    force_scale, motion_scale = 0.5 * theta, 1.0 / th3
    n_free = du_free.shape[0]
    du_ref = du_free.copy()
    du_s = du_free.copy()
    load = np.zeros(n_free)
    part = np.zeros(0, dtype=np.int64)
    du_p = np.zeros((0, 2))
    again = np.zeros(0, dtype=np.int64)
    left = np.zeros((0, 2))
    # every particle found inside in some pass keeps its row in the later ones (the
    # active set releases it where it would pull): a set that only held the latest
    # invaders could cycle, two groups pushing the solid into each other in turn
    candidate = np.zeros(pos.shape[0], dtype=np.bool_)
    normal, invasion, kappa = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    # the first search measures every particle's clearance from the solid; the later
    # ones, against a solid moved a little by the contact, search only the particles
    # that motion can reach (the same invaders as a search of all, at a fraction of it)
    clearance = np.empty(pos.shape[0])
    x_first = x_now
    slack = 1e-9 * radius
    for p in range(max_passes):
        x = predicted_nodes(x_now, free, du_ref * motion_scale + known)
        if p == 0:
            x_first = x
            part, seg, eta, normal, invasion = find_invaders(
                pos, x, faces, radius, candidate, gap, clearance
            )
        else:
            sel = within_reach(clearance, candidate, x, x_first, gap + slack)
            part, seg, eta, normal, invasion = find_invaders(
                pos[sel], x, faces, radius, candidate[sel], gap
            )
            part = sel[part]
        k = part.shape[0]
        if k == 0 and p == 0:
            break  # nothing inside the contact-free prediction
        candidate[part] = True
        active = np.zeros(k, dtype=np.bool_)
        kappa = np.zeros(k)
        du_s = du_free.copy()
        load = np.zeros(n_free)
        du_p = np.zeros((k, 2))
        if k > 0:
            gs = constraint_matrix(free_index, faces[seg], eta, normal, n_free)
            d_p = 2.0 * mass[part] / dt**2
            target = motion_scale * (gs @ du_free) - motion_scale * (gs @ du_ref)
            for q in range(k):
                target[q] -= normal[q, 0] * (invasion[q, 0] + aim * normal[q, 0])
                target[q] -= normal[q, 1] * (invasion[q, 1] + aim * normal[q, 1])
            w, schur = constraint_compliance(c, gs)
            schur *= force_scale * motion_scale
            for q in range(k):
                schur[q, q] += 1.0 / d_p[q]
            kappa, active = solve_active_set(schur, target, max_active_set_iterations)
            du_s = du_free - force_scale * band_back(c, w @ kappa)
            load = -(gs.T @ kappa)
            for q in range(k):
                du_p[q, 0] = -kappa[q] / d_p[q] * normal[q, 0]
                du_p[q, 1] = -kappa[q] / d_p[q] * normal[q, 1]
        x_new = predicted_nodes(x_now, free, du_s * motion_scale + known)
        # the moved particles (all candidates now) and those the solid's motion can reach
        sel = within_reach(clearance, candidate, x_new, x_first, slack)
        moved = pos[sel]
        at = np.searchsorted(sel, part)  # sel is sorted and holds every candidate
        for q in range(k):
            moved[at[q], 0] += du_p[q, 0]
            moved[at[q], 1] += du_p[q, 1]
        again, _, _, _, left = find_invaders(moved, x_new, faces, radius)
        again = sel[again]
        # done when no particle is left inside, or only those just held by an active row
        constrained = np.zeros(pos.shape[0], dtype=np.bool_)
        constrained[part[active]] = True
        if np.all(constrained[again]):
            break
        du_ref = du_s
    deep = np.sqrt(left[:, 0] ** 2 + left[:, 1] ** 2) > tolerance * radius
    # the rows that touched: held by the contact, or within gap when their pass began
    touched = np.zeros(part.shape[0], dtype=np.bool_)
    for q in range(part.shape[0]):
        depth = normal[q, 0] * invasion[q, 0] + normal[q, 1] * invasion[q, 1]
        touched[q] = (kappa[q] != 0.0) or depth + gap > 0.0
    return part[touched], du_p[touched], du_s, load, again[deep]
