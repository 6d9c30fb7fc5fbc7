"""The coupled structure-particle contact solve of one step (docs/method.md section 4).

Unknowns: the structure's increment dU (free dofs), each invader's correction
du_p (2 components) and one Lagrange multiplier kappa per invader. With
A = diag(K^, (2 m_p / dt^2) I) (the invader's mass term of Newmark with 1/2, 1/4)
and one constraint row per invader,

    g = n . [(du_p - O) - (1 - eta) du_F - eta du_S] = 0

(O is the vector from the particle back to the surface, as `find_invaders`
returns it; docs/method.md's O_inv is the same vector measured the other way, from
the surface to the particle, hence its "+ O"), the system
[A, G^T; G, 0] [x; kappa] = [b; n.O] is solved by its Schur complement:
S kappa = G A^-1 b - n.O with S = G A^-1 G^T (small, dense,
SPD), using the structure's factorisation of K^ for A^-1 (one multi-column
solve). The particle then feels -kappa n and the segment's nodes
(1 - eta) kappa n and eta kappa n: equal and opposite, so the contact
conserves momentum exactly. kappa < 0 pushes the particle out; a constraint
that would pull (kappa > 0) is released and the system solved again
(frictionless, unilateral contact).
"""

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass
class ContactResult:
    du_structure: np.ndarray  # free dofs
    du_particles: np.ndarray  # (k, 2)
    kappa: np.ndarray  # (k,), <= 0; 0 where released
    active: np.ndarray  # (k,) bool
    structure_load: np.ndarray  # -G_s^T kappa: the contact load on the free dofs


@njit(cache=True)
def constraint_matrix(free_index, seg_nodes, eta, normal, n_free):
    """G on the structure's free dofs, dense (k, n_free): row q holds -(1 - eta) n at
    the segment's node F and -eta n at its node S (clamped dofs left out)."""
    k = len(eta)
    gs = np.zeros((k, n_free))
    for q in range(k):
        for end in range(2):
            w = -(1.0 - eta[q]) if end == 0 else -eta[q]
            for d in range(2):
                col = free_index[2 * seg_nodes[q, end] + d]
                if col >= 0:
                    gs[q, col] += w * normal[q, d]
    return gs


def contact_solve(
    factor,
    rhs,
    free_index,
    seg_nodes,
    eta,
    normal,
    invasion,
    particle_mass,
    dt,
    force_scale=1.0,
    motion_scale=1.0,
    motion_offset=None,
    max_active_set_iterations=20,
    free_solution=None,
    no_slip=None,
) -> ContactResult:
    """Solve the augmented step. factor.solve(B) applies K^-1 to a vector or (n, k) block;
    rhs is the structure's right-hand side; seg_nodes (k, 2) the segment's node numbers.

    When the structure's unknown is not its displacement increment over the step (Wilson-
    theta solves for du_tau at t + theta dt): the increment is motion_scale * du +
    motion_offset (1/theta^3 and the known part), and the contact load enters its
    equation times force_scale (theta: the load at t + dt seen at t + tau). Both are
    scalars, so the Schur complement stays symmetric:
        (D^-1 + fs ms G K^-1 G^T) kappa = ms G K^-1 rhs - n.O + G offset.
    free_solution: K^-1 rhs where the caller has it already.

    no_slip = (tangent_target (k,), tangent_motion_scale): one more (bilateral) row per
    invader along the tangent t = (-n_y, n_x), t.du_p - ts t.[(1 - eta) du_F + eta du_S]
    = tangent_target, active while its normal row is: the no-slip variant, where the
    caller has written the matching of the particle's and the surface's velocities at
    t + dt as such a row. Rows of different motion scales make S unsymmetric; it is
    small and solved as it is.
    """
    k = len(eta)
    n = len(rhs)
    du_s0 = factor.solve(rhs) if free_solution is None else free_solution
    if k == 0:
        return ContactResult(
            du_s0, np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool), np.zeros(n)
        )
    d_p = 2.0 * np.asarray(particle_mass, float) / dt**2
    gs = constraint_matrix(free_index, seg_nodes, eta, normal, n)
    target = motion_scale * (gs @ du_s0) - np.einsum("ij,ij->i", normal, invasion)
    if motion_offset is not None:
        target += gs @ motion_offset
    scale = np.full(k, motion_scale)
    directions = normal
    if no_slip is not None:
        tangent_target, tangent_scale = no_slip
        tangent = np.column_stack([-normal[:, 1], normal[:, 0]])
        gt = constraint_matrix(free_index, seg_nodes, eta, tangent, n)
        target = np.concatenate([target, tangent_scale * (gt @ du_s0) - tangent_target])
        gs = np.vstack([gs, gt])
        scale = np.concatenate([scale, np.full(k, tangent_scale)])
        directions = np.vstack([normal, tangent])
        d_p = np.concatenate([d_p, d_p])
    # S = G_s K^-1 G_s^T + G_p D^-1 G_p^T, the particle part diagonal (n.t = 0): 1 / d_p
    if hasattr(factor, "half_solve"):  # banded Cholesky K = U^T U: G K^-1 G^T = W^T W
        w = factor.half_solve(gs.T, transposed=True)  # (n, rows); gs.T is Fortran-ordered
        gkg = w.T @ w
    else:
        kinv_gt = factor.solve(gs.T).reshape(n, len(d_p))  # K^-1 G_s^T
        gkg = gs @ kinv_gt
    schur = force_scale * scale[:, None] * gkg + np.diag(1.0 / d_p)
    rows = len(d_p)
    active = np.ones(rows, dtype=bool)
    kappa = np.zeros(rows)
    for _ in range(max_active_set_iterations):
        if active.all():
            kappa = np.linalg.solve(schur, target)
        else:
            kappa = np.zeros(rows)
            idx = np.nonzero(active)[0]
            kappa[idx] = np.linalg.solve(schur[np.ix_(idx, idx)], target[idx])
        pulling = active[:k] & (kappa[:k] > 0.0)  # only normal rows are unilateral
        if not pulling.any():
            break
        active[:k] &= ~pulling
        if rows > k:
            active[k:] = active[:k]  # no normal contact, no friction
    if hasattr(factor, "half_solve"):
        du_s = du_s0 - force_scale * factor.half_solve(w @ kappa, transposed=False)
    else:
        du_s = du_s0 - force_scale * (kinv_gt @ kappa)
    du_p = -(kappa / d_p)[:, None] * directions
    if rows > k:
        du_p = du_p[:k] + du_p[k:]
    return ContactResult(du_s, du_p, kappa[:k], active[:k], -(gs.T @ kappa))
