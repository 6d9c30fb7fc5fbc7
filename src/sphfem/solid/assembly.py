"""Assembly of element matrices into SciPy sparse matrices, with the pattern computed once.

`Assembler` maps every entry of every element matrix to its slot in the
CSR data array of the free degrees of freedom (or to -1 for a clamped one);
assembling is then one Numba loop that adds element entries into `data`.
The same entries also map into LAPACK's symmetric band storage: the meshes
number nodes through the thickness first, so a baffle's matrix has a
half-bandwidth of 13 and its banded Cholesky factorisation (a sparse direct
factorisation for this pattern) costs a few tens of microseconds, where
SuperLU on the CSR matrix takes most of a millisecond.
"""

import math

import numpy as np
import scipy.sparse as sp
from numba import njit
from scipy.linalg import lapack


@njit(cache=True)
def _scatter_matrix(slots, ke, data):
    data[:] = 0.0
    n_el, n, _ = ke.shape
    for e in range(n_el):
        for p in range(n):
            for q in range(n):
                s = slots[e, p, q]
                if s >= 0:
                    data[s] += ke[e, p, q]


@njit(cache=True)
def _scatter_vector(edofs, free_index, fe, out):
    out[:] = 0.0
    n_el, n = fe.shape
    for e in range(n_el):
        for p in range(n):
            k = free_index[edofs[e, p]]
            if k >= 0:
                out[k] += fe[e, p]


class Assembler:
    def __init__(self, elements: np.ndarray, n_nodes: int, fixed_dofs: np.ndarray):
        self.n_dof = 2 * n_nodes
        fixed = np.zeros(self.n_dof, dtype=bool)
        fixed[np.asarray(fixed_dofs, dtype=np.int64)] = True
        self.free = np.nonzero(~fixed)[0]
        self.free_index = -np.ones(self.n_dof, dtype=np.int64)
        self.free_index[self.free] = np.arange(len(self.free))
        # element dofs (n_el, nd), nd = 2 nodes per element: node a -> (2a, 2a + 1)
        nd = 2 * elements.shape[1]
        self.edofs = np.stack([2 * elements, 2 * elements + 1], axis=-1).reshape(len(elements), nd)
        fe = self.free_index[self.edofs]  # (n_el, nd)
        rows = np.repeat(fe[:, :, None], nd, axis=2)
        cols = np.repeat(fe[:, None, :], nd, axis=1)
        keep = (rows >= 0) & (cols >= 0)
        n = len(self.free)
        pattern = sp.csr_matrix((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(n, n))
        pattern.sum_duplicates()
        pattern.sort_indices()
        self.indptr, self.indices = pattern.indptr, pattern.indices
        # slot of (row, col) in the CSR data array
        slots = -np.ones(rows.shape, dtype=np.int64)
        r, c = rows[keep], cols[keep]
        start = self.indptr[r]
        width = self.indptr[r + 1] - start
        # position of c within the sorted column indices of row r
        pos = np.array(
            [
                np.searchsorted(self.indices[s : s + w], cc)
                for s, w, cc in zip(start, width, c, strict=True)
            ]
        )
        slots[keep] = start + pos
        self.slots = slots
        self.n_free = n
        # LAPACK upper band storage ab[kd + i - j, j] (i <= j) of the same matrix, flattened
        self.kd = int(np.max(np.abs(r - c))) if len(r) else 0
        band = -np.ones(rows.shape, dtype=np.int64)
        upper = keep & (rows <= cols)
        band[upper] = (self.kd + rows[upper] - cols[upper]) * n + cols[upper]
        self.band_slots = band

    def band_data(self, ke: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Upper band storage, shape (kd + 1, n_free), of sum_e ke[e] (symmetric ke)."""
        if out is None:
            out = np.empty((self.kd + 1, self.n_free))
        _scatter_matrix(self.band_slots, ke, out.reshape(-1))
        return out

    def matrix_data(self, ke: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """CSR data of sum_e ke[e] over the free dofs (ke: (n_el, nd, nd))."""
        if out is None:
            out = np.empty(len(self.indices))
        _scatter_matrix(self.slots, ke, out)
        return out

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_free, self.n_free))

    def vector(self, fe: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Free-dof vector sum_e fe[e] (fe: (n_el, nd))."""
        if out is None:
            out = np.empty(self.n_free)
        _scatter_vector(self.edofs, self.free_index, fe, out)
        return out

    def expand(self, free_values: np.ndarray) -> np.ndarray:
        """Full dof vector with zeros on the fixed dofs."""
        full = np.zeros(self.n_dof)
        full[self.free] = free_values
        return full


@njit(cache=True)
def _transposed_sum(ab, c, bb):
    """(ab + c bb).T as a C-contiguous array: both band storages summed in one pass."""
    w, n = ab.shape
    out = np.empty((n, w))
    for k in range(w):
        for j in range(n):
            out[j, k] = ab[k, j] + c * bb[k, j]
    return out


@njit(cache=True)
def _band_cholesky(abt):
    """A = U^T U in place, on the transpose abt (n, kd + 1) of LAPACK's upper band
    storage: abt[j, kd + i - j] = A[i, j] for i <= j, overwritten by U[i, j]. Returns 0, or
    j + 1 if the leading minor of order j + 1 is not positive (LAPACK's info).

    dpbtf2's column order (a rank-1 update of the trailing band per column); stored by
    columns, each column's band is contiguous, and row j of U is gathered once per
    column. On a baffle's K^ (n = 500, kd = 13) this takes 40 us where dpbtrf (with
    f2py's copy into Fortran order) took 61."""
    n, w = abt.shape
    kd = w - 1
    u_row = np.empty(w)  # U[j, j + k], k = 1 .. kd
    for j in range(n):
        ajj = abt[j, kd]
        if not ajj > 0.0:
            return j + 1
        ajj = math.sqrt(ajj)
        abt[j, kd] = ajj
        kn = min(kd, n - 1 - j)
        inv = 1.0 / ajj
        for k in range(1, kn + 1):
            u = abt[j + k, kd - k] * inv
            abt[j + k, kd - k] = u
            u_row[k] = u
        # A[j + r, j + c] -= U[j, j + r] U[j, j + c], 1 <= r <= c <= kn
        for c in range(1, kn + 1):
            uc = u_row[c]
            col = abt[j + c]
            for r in range(1, c + 1):
                col[kd - c + r] -= u_row[r] * uc
    return 0


@njit(cache=True)
def band_matvec(ab, x):
    """A x for a symmetric A in LAPACK's upper band storage ab (kd + 1, n), ab[kd + i - j,
    j] = A[i, j] for i <= j: the band read row by row, in the order it is stored. After
    the caches are flushed (as the fluid's step leaves them for the solid's), the CSR
    product of a 500-dof band of 13 takes 57 us and this 39; warm, both take 8."""
    w, n = ab.shape
    kd = w - 1
    y = np.zeros(n)
    for j in range(n):
        y[j] = ab[kd, j] * x[j]
    for r in range(kd):  # the diagonal i - j = r - kd: A[j - kd + r, j]
        s = kd - r
        for j in range(s, n):
            a = ab[r, j]
            y[j - s] += a * x[j]
            y[j] += a * x[j - s]
    return y


class BandedCholesky:
    """Factor an SPD matrix given in LAPACK's upper band storage ab (kd + 1, n); solve
    with dpbtrs (a compiled solve took 15 us to its 9, 47 to its 33 with cold caches).
    The factor `c` is in the same storage (Fortran order, as LAPACK's)."""

    def __init__(self, ab: np.ndarray, c: float = 0.0, bb: np.ndarray | None = None):
        """Factor ab, or ab + c bb when bb (the same storage) is given."""
        # a copy always (ascontiguousarray would return ab.T itself when that is contiguous)
        abt = np.array(ab.T, order="C") if bb is None else _transposed_sum(ab, float(c), bb)
        info = _band_cholesky(abt)
        if info != 0:
            raise np.linalg.LinAlgError(f"matrix not positive definite (leading minor {info})")
        self.c = abt.T

    def solve(self, b: np.ndarray) -> np.ndarray:
        x, info = lapack.dpbtrs(self.c, b, lower=0)
        if info != 0:
            raise np.linalg.LinAlgError(f"dpbtrs info {info}")
        return x

    def half_solve(self, b: np.ndarray, transposed: bool) -> np.ndarray:
        """U^-T b (transposed) or U^-1 b, with A = U^T U: half of a solve, so that
        G A^-1 G^T = W^T W with W = U^-T G^T costs one triangular solve per column."""
        b2 = b.reshape(len(b), -1)
        x, info = lapack.dtbtrs(self.c, b2, uplo="U", trans="T" if transposed else "N")
        if info != 0:
            raise np.linalg.LinAlgError(f"dtbtrs info {info}")
        return x.reshape(b.shape)
