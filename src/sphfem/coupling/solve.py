"""The coupled structure-particle contact solve of one step (METHOD.md section 4).

Unknowns: the structure's increment dU (free dofs), each invader's correction
du_p (2 components) and one Lagrange multiplier kappa per invader. With
A = diag(K^, (2 m_p / dt^2) I) (the invader's mass term of Newmark with 1/2, 1/4)
and one constraint row per invader,

    g = n . [(du_p - O) - (1 - eta) du_F - eta du_S] = 0

(O is the vector from the particle back to the surface, as `find_invaders`
returns it; METHOD.md's O_inv is the same vector measured the other way, from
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


@dataclass
class ContactResult:
    du_structure: np.ndarray  # free dofs
    du_particles: np.ndarray  # (k, 2)
    kappa: np.ndarray  # (k,), <= 0; 0 where released
    active: np.ndarray  # (k,) bool
    structure_load: np.ndarray  # -G_s^T kappa: the contact load on the free dofs


def constraint_rows(free_index, seg_nodes, eta, normal):
    """Sparse rows of G on the structure's free dofs: (row, col, value) triplets."""
    rows, cols, vals = [], [], []
    for q in range(len(eta)):
        for node, w in ((seg_nodes[q, 0], -(1.0 - eta[q])), (seg_nodes[q, 1], -eta[q])):
            for d in range(2):
                col = free_index[2 * node + d]
                if col >= 0 and w != 0.0:
                    rows.append(q)
                    cols.append(col)
                    vals.append(w * normal[q, d])
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64), np.array(vals)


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
) -> ContactResult:
    """Solve the augmented step. factor.solve(B) applies K^-1 to a vector or (n, k) block;
    rhs is the structure's right-hand side; seg_nodes (k, 2) the segment's node numbers.

    When the structure's unknown is not its displacement increment over the step (Wilson-
    theta solves for du_tau at t + theta dt): the increment is motion_scale * du +
    motion_offset (1/theta^3 and the known part), and the contact load enters its
    equation times force_scale (theta: the load at t + dt seen at t + tau). Both are
    scalars, so the Schur complement stays symmetric:
        (D^-1 + fs ms G K^-1 G^T) kappa = ms G K^-1 rhs - n.O + G offset.
    """
    k = len(eta)
    n = len(rhs)
    du_s0 = factor.solve(rhs)
    if k == 0:
        return ContactResult(
            du_s0, np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool), np.zeros(n)
        )
    rows, cols, vals = constraint_rows(free_index, seg_nodes, eta, normal)
    gs = np.zeros((k, n))
    np.add.at(gs, (rows, cols), vals)
    d_p = 2.0 * np.asarray(particle_mass, float) / dt**2
    kinv_gt = factor.solve(gs.T.copy()).reshape(n, k)  # K^-1 G_s^T
    # S = G_s K^-1 G_s^T + G_p D^-1 G_p^T, the particle part being |n|^2 / d_p = 1 / d_p
    schur = force_scale * motion_scale * (gs @ kinv_gt) + np.diag(1.0 / d_p)
    target = motion_scale * (gs @ du_s0) - np.einsum("ij,ij->i", normal, invasion)
    if motion_offset is not None:
        target += gs @ motion_offset
    active = np.ones(k, dtype=bool)
    kappa = np.zeros(k)
    for _ in range(max_active_set_iterations):
        kappa[:] = 0.0
        idx = np.nonzero(active)[0]
        kappa[idx] = np.linalg.solve(schur[np.ix_(idx, idx)], target[idx])
        pulling = active & (kappa > 0.0)
        if not pulling.any():
            break
        active &= ~pulling
    du_s = du_s0 - force_scale * (kinv_gt @ kappa)
    du_p = -(kappa / d_p)[:, None] * normal
    return ContactResult(du_s, du_p, kappa, active, -(gs.T @ kappa))
