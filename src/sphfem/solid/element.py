"""Four-node quadrilateral, total Lagrangian, St Venant-Kirchhoff, with incompatible modes
(`Q4I`, the default) or without (`Q4`, the plain bilinear element).

Full 2 x 2 integration of a bilinear quadrilateral locks in bending. The
remedy here is Wilson's incompatible modes in Taylor's form, extended to
finite strain as an enhanced displacement gradient (Simo & Armero 1992):

    H = Grad u = sum_a u_a (x) grad N_a  +  sum_m alpha_m (x) g_m,
    g_1 = (j0/j) J0^-T (-2 xi, 0),   g_2 = (j0/j) J0^-T (0, -2 eta),

where J0, j0 are the Jacobian and its determinant at the element centre.
int g_m dV = 0, so a constant strain is reproduced exactly (patch test). The
four parameters alpha (two vectors) act like two extra "nodes" with gradients
g_m and no mass; they are condensed out element by element and recovered
after each solve.

With F = I + H, E = (F^T F - I)/2, S = D E (Voigt; D plane strain or stress):
    f_int = int B^T S dV,   K = int B^T D B dV + int (g_a . S g_b) I dV.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from sphfem.compiled import FASTMATH


class ElementType(NamedTuple):
    """An element type as the assembler, the model and the outputs read it. The kernels
    below serve the four-node quadrilaterals with 2 x 2 Gauss points, with or without
    incompatible modes; they size their loops from the arrays the model gives them."""

    name: str
    nodes: int  # per element
    modes: int  # incompatible-mode vectors, 2 internal dofs each, condensed out
    gauss: int  # quadrature points
    vtk_cell: str  # the cell type of the outputs (meshio's name)

    @property
    def dofs(self) -> int:
        return 2 * self.nodes

    @property
    def internal_dofs(self) -> int:
        return 2 * self.modes


# Wilson's incompatible modes in Taylor's form (the default: no locking in bending)
Q4I = ElementType("q4i", nodes=4, modes=2, gauss=4, vtk_cell="quad")
# the plain bilinear quadrilateral (the paper's), which locks in bending when thin
Q4 = ElementType("q4", nodes=4, modes=0, gauss=4, vtk_cell="quad")
ELEMENT_TYPES = {e.name: e for e in (Q4I, Q4)}

GAUSS = 1.0 / math.sqrt(3.0)
XI = np.array([[-GAUSS, -GAUSS], [GAUSS, -GAUSS], [GAUSS, GAUSS], [-GAUSS, GAUSS]])
CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def elasticity_matrix(young, poisson, plane="strain"):
    """D in Voigt notation (S11, S22, S12) = D (E11, E22, 2 E12)."""
    if plane == "strain":
        c = young / ((1 + poisson) * (1 - 2 * poisson))
        return c * np.array(
            [[1 - poisson, poisson, 0.0], [poisson, 1 - poisson, 0.0], [0.0, 0.0, 0.5 - poisson]]
        )
    if plane == "stress":
        c = young / (1 - poisson**2)
        return c * np.array(
            [[1.0, poisson, 0.0], [poisson, 1.0, 0.0], [0.0, 0.0, 0.5 * (1 - poisson)]]
        )
    raise ValueError(f"plane must be 'strain' or 'stress', not {plane!r}")


@njit(cache=True)
def reference_gradients(nodes, elements, n_modes=2):
    """Per element and Gauss point: gradients of the 4 shape functions and of the
    n_modes (2, or 0 for the plain element) incompatible modes w.r.t. X
    (n_el, 4, 4 + n_modes, 2), weights w j (n_el, 4) and the shape function values (4, 4)."""
    n_el = elements.shape[0]
    grads = np.zeros((n_el, 4, 4 + n_modes, 2))
    wdet = np.zeros((n_el, 4))
    nval = np.zeros((4, 4))
    for g in range(4):
        xi, eta = XI[g, 0], XI[g, 1]
        for a in range(4):
            nval[g, a] = 0.25 * (1 + CORNERS[a, 0] * xi) * (1 + CORNERS[a, 1] * eta)
    for e in prange(n_el):
        x = np.empty((4, 2))
        for a in range(4):
            x[a, 0] = nodes[elements[e, a], 0]
            x[a, 1] = nodes[elements[e, a], 1]
        # centre Jacobian J0 = dX/dxi at (0, 0)
        j0 = np.zeros((2, 2))
        for a in range(4):
            for i in range(2):
                j0[i, 0] += 0.25 * CORNERS[a, 0] * x[a, i]
                j0[i, 1] += 0.25 * CORNERS[a, 1] * x[a, i]
        det0 = j0[0, 0] * j0[1, 1] - j0[0, 1] * j0[1, 0]
        inv0t = np.array([[j0[1, 1], -j0[1, 0]], [-j0[0, 1], j0[0, 0]]]) / det0  # J0^-T
        for g in range(4):
            xi, eta = XI[g, 0], XI[g, 1]
            dn = np.empty((4, 2))  # dN/dxi, dN/deta
            for a in range(4):
                dn[a, 0] = 0.25 * CORNERS[a, 0] * (1 + CORNERS[a, 1] * eta)
                dn[a, 1] = 0.25 * CORNERS[a, 1] * (1 + CORNERS[a, 0] * xi)
            jac = np.zeros((2, 2))
            for a in range(4):
                for i in range(2):
                    for k in range(2):
                        jac[i, k] += x[a, i] * dn[a, k]
            det = jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
            if det <= 0.0:
                raise ValueError("element with non-positive Jacobian (check node order)")
            invt = np.array([[jac[1, 1], -jac[1, 0]], [-jac[0, 1], jac[0, 0]]]) / det
            for a in range(4):
                for i in range(2):
                    grads[e, g, a, i] = invt[i, 0] * dn[a, 0] + invt[i, 1] * dn[a, 1]
            scale = det0 / det
            if n_modes == 2:
                for i in range(2):
                    grads[e, g, 4, i] = scale * inv0t[i, 0] * (-2.0 * xi)
                    grads[e, g, 5, i] = scale * inv0t[i, 1] * (-2.0 * eta)
            wdet[e, g] = det  # Gauss weights are 1
    return grads, wdet, nval


@njit(cache=True, inline="always")
def _green_strain(h00, h01, h10, h11):
    """(E11, E22, 2 E12) = (H + H^T + H^T H) / 2, not (F^T F - I) / 2, which cancels
    digits at small strain."""
    return (
        h00 + 0.5 * (h00 * h00 + h10 * h10),
        h11 + 0.5 * (h01 * h01 + h11 * h11),
        h01 + h10 + h00 * h01 + h10 * h11,
    )


@njit(cache=True)
def element_mass(elements, wdet, nval, density, lumped):
    """Element mass matrices for one component (n_el, 4, 4): int rho N_a N_b dV."""
    n_el = elements.shape[0]
    me = np.zeros((n_el, 4, 4))
    for e in range(n_el):
        for g in range(4):
            w = density * wdet[e, g]
            for a in range(4):
                for b in range(4):
                    me[e, a, b] += w * nval[g, a] * nval[g, b]
        if lumped:
            for a in range(4):
                s = 0.0
                for b in range(4):
                    s += me[e, a, b]
                    me[e, a, b] = 0.0
                me[e, a, a] = s
    return me


@njit(cache=True, inline="always")
def _displacement_gradient(e, g, elements, disp, alpha, grads, na):
    """H = du/dX at Gauss point g of element e: its 4 nodes, then its na - 4
    incompatible-mode vectors (grads' third axis: nodes + modes)."""
    h00 = 0.0
    h01 = 0.0
    h10 = 0.0
    h11 = 0.0
    for a in range(na):
        if a < 4:
            ux = disp[2 * elements[e, a]]
            uy = disp[2 * elements[e, a] + 1]
        else:
            ux = alpha[e, 2 * (a - 4)]
            uy = alpha[e, 2 * (a - 4) + 1]
        g1, g2 = grads[e, g, a, 0], grads[e, g, a, 1]
        h00 += ux * g1
        h01 += ux * g2
        h10 += uy * g1
        h11 += uy * g2
    return h00, h01, h10, h11


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _element(e, elements, disp, alpha, grads, wdet, dmat, ke, fe, b, na):
    """Tangent (nd x nd) and internal force (nd) of element e, nd = 2 (nodes + modes):
    12 for the element with incompatible modes (dofs: 4 nodes, then 2 modes), 8 without.

    ke, fe, b (3 x nd) are work arrays owned by the element: no allocation here.
    """
    nd = 2 * na
    d00, d01, d11, d22 = dmat[0, 0], dmat[0, 1], dmat[1, 1], dmat[2, 2]
    for p in range(nd):
        fe[p] = 0.0
        for q in range(nd):
            ke[p, q] = 0.0
    for g in range(4):
        h00, h01, h10, h11 = _displacement_gradient(e, g, elements, disp, alpha, grads, na)
        f11, f12, f21, f22 = 1.0 + h00, h01, h10, 1.0 + h11
        e11, e22, g12 = _green_strain(h00, h01, h10, h11)
        # isotropic D: no coupling between normal and shear terms (d02 = d12 = 0)
        s11 = d00 * e11 + d01 * e22
        s22 = d01 * e11 + d11 * e22
        s12 = d22 * g12
        w = wdet[e, g]
        for a in range(na):
            g1, g2 = grads[e, g, a, 0], grads[e, g, a, 1]
            b[0, 2 * a] = f11 * g1
            b[0, 2 * a + 1] = f21 * g1
            b[1, 2 * a] = f12 * g2
            b[1, 2 * a + 1] = f22 * g2
            b[2, 2 * a] = f11 * g2 + f12 * g1
            b[2, 2 * a + 1] = f21 * g2 + f22 * g1
        for p in range(nd):
            fe[p] += w * (b[0, p] * s11 + b[1, p] * s22 + b[2, p] * s12)
            db0 = w * (d00 * b[0, p] + d01 * b[1, p])
            db1 = w * (d01 * b[0, p] + d11 * b[1, p])
            db2 = w * d22 * b[2, p]
            for q in range(p, nd):
                ke[p, q] += b[0, q] * db0 + b[1, q] * db1 + b[2, q] * db2
        for a in range(na):
            ga1, ga2 = grads[e, g, a, 0], grads[e, g, a, 1]
            sa1 = w * (s11 * ga1 + s12 * ga2)
            sa2 = w * (s12 * ga1 + s22 * ga2)
            for c in range(a, na):
                kg = sa1 * grads[e, g, c, 0] + sa2 * grads[e, g, c, 1]
                ke[2 * a, 2 * c] += kg
                ke[2 * a + 1, 2 * c + 1] += kg
    # symmetric: the loops above filled the upper triangle (q >= p; c >= a)
    for p in range(nd):
        for q in range(p):
            ke[p, q] = ke[q, p]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _condense(ke, fe, aug, e, kc, fc, recover_k, recover_f, ni):
    """Eliminate the ni mode dofs of one element (the last ni of its 8 + ni) by Gaussian
    elimination (partial pivoting) on the augmented system [Kii | Kic fi] held in aug
    (ni x (ni + 9)); with ni = 0, kc and fc are the element's own."""
    for r in range(ni):
        for c in range(ni):
            aug[r, c] = ke[8 + r, 8 + c]
        for c in range(8):
            aug[r, ni + c] = ke[8 + r, c]
        aug[r, ni + 8] = fe[8 + r]
    for col in range(ni):
        piv = col
        for r in range(col + 1, ni):
            if abs(aug[r, col]) > abs(aug[piv, col]):
                piv = r
        if piv != col:
            for c in range(ni + 9):
                tmp = aug[col, c]
                aug[col, c] = aug[piv, c]
                aug[piv, c] = tmp
        inv = 1.0 / aug[col, col]
        for c in range(col, ni + 9):
            aug[col, c] *= inv
        for r in range(ni):
            if r != col:
                fac = aug[r, col]
                if fac != 0.0:
                    for c in range(col, ni + 9):
                        aug[r, c] -= fac * aug[col, c]
    # aug[:, ni:ni + 8] = Kii^-1 Kic, aug[:, ni + 8] = Kii^-1 fi
    for p in range(8):
        acc = 0.0
        for r in range(ni):
            acc += ke[p, 8 + r] * aug[r, ni + 8]
        fc[e, p] = fe[p] - acc
        for q in range(8):
            acc = 0.0
            for r in range(ni):
                acc += ke[p, 8 + r] * aug[r, ni + q]
            kc[e, p, q] = ke[p, q] - acc
    for r in range(ni):
        recover_f[e, r] = aug[r, ni + 8]
        for q in range(8):
            recover_k[e, r, q] = aug[r, ni + q]


def element_kernels(n_modes):
    """The compiled element loops of the quadrilateral with n_modes incompatible-mode
    vectors (2, or 0 for the plain element): (element_system, update_modes,
    strain_energy). The element's sizes are constants of each compilation, so that the
    loops unroll as they would for literal sizes (read from the arrays instead, the
    element loop took 1.7 times as long). The helpers they inline are module functions
    that take the sizes as arguments: a compiled function in a closure's cells is pickled
    with an identity new in every process, so the closures that held them missed Numba's
    cache and compiled anew in each process (8.5 s for a run with a solid)."""
    NA = 4 + n_modes  # nodes + modes: the columns of the gradients
    ND = 2 * NA  # the element's dofs before condensation
    NI = 2 * n_modes  # its internal dofs

    @njit(cache=True, parallel=True, fastmath=FASTMATH)
    def element_system(
        elements, disp, alpha, grads, wdet, dmat, kc, fc, recover_k, recover_f, n_threads
    ):
        """Condensed tangents kc (n_el, 8, 8) and internal forces fc (n_el, 8).

        Internal modes are eliminated: kc = Kcc - Kci Kii^-1 Kic, fc = fc - Kci Kii^-1 fi,
        and recover_k = Kii^-1 Kic (n_el, ni, 8), recover_f = Kii^-1 fi (n_el, ni), so that
        after a solve d_alpha = -(recover_f + recover_k du_e); ni = 4 with the incompatible
        modes, 0 for the plain element (kc, fc are then its own tangent and force).

        The elements are cut into one contiguous block per thread (n_threads), each with its
        own small scratch arrays (ND x ND tangent, force, B, augmented system), allocated once per
        block: C-contiguous arrays that stay in cache index faster than views into a shared
        per-element work array (which took 132 against 95 us a call on a 200-element baffle,
        1 thread). Each element's result does not depend on the blocks.
        """
        n_el = elements.shape[0]
        n_blocks = max(1, min(n_threads, n_el))
        for blk in prange(n_blocks):
            ke = np.empty((ND, ND))
            fe = np.empty(ND)
            b = np.empty((3, ND))
            aug = np.empty((NI, ND + 1))
            for e in range(blk * n_el // n_blocks, (blk + 1) * n_el // n_blocks):
                _element(e, elements, disp, alpha, grads, wdet, dmat, ke, fe, b, NA)
                _condense(ke, fe, aug, e, kc, fc, recover_k, recover_f, NI)

    @njit(cache=True)
    def update_modes(elements, du, alpha, recover_k, recover_f):
        """alpha += -(Kii^-1 fi + Kii^-1 Kic du_e) for every element, in place (serial: a
        few flops per element, less than a parallel launch costs)."""
        for e in range(elements.shape[0]):
            for r in range(NI):
                acc = recover_f[e, r]
                for a in range(4):
                    acc += recover_k[e, r, 2 * a] * du[2 * elements[e, a]]
                    acc += recover_k[e, r, 2 * a + 1] * du[2 * elements[e, a] + 1]
                alpha[e, r] -= acc

    @njit(cache=True)
    def strain_energy(elements, disp, alpha, grads, wdet, dmat):
        """Stored energy sum_e int (1/2) E : D : E dV (St Venant-Kirchhoff)."""
        total = 0.0
        for e in range(elements.shape[0]):
            for g in range(4):
                h00, h01, h10, h11 = _displacement_gradient(e, g, elements, disp, alpha, grads, NA)
                ev = _green_strain(h00, h01, h10, h11)
                w = 0.0
                for i in range(3):
                    for j in range(3):
                        w += ev[i] * dmat[i, j] * ev[j]
                total += 0.5 * w * wdet[e, g]
        return total

    return element_system, update_modes, strain_energy


KERNELS = {n: element_kernels(n) for n in (0, 2)}
