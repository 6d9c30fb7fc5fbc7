"""The quadrilateral element: patch test, objectivity, consistent tangent."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sphfem.solid.dynamics import static_solve
from sphfem.solid.element import elasticity_matrix
from sphfem.solid.mesh import PlateMesh, plate_mesh
from sphfem.solid.model import Material, Structure

STEEL = Material(young=2.0e11, poisson=0.3, density=7850.0)


def distorted_patch():
    """A 2 x 2 patch of distorted quadrilaterals on the unit square (interior node moved)."""
    nodes = np.array(
        [[0, 0], [0.5, 0], [1, 0], [0, 0.5], [0.62, 0.41], [1, 0.5], [0, 1], [0.5, 1], [1, 1]],
        dtype=float,
    )
    nodes[1] = [0.43, 0.0]
    nodes[7] = [0.57, 1.0]
    elements = np.array([[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]])
    boundary = np.array([[0, 1], [1, 2], [2, 5], [5, 8], [8, 7], [7, 6], [6, 3], [3, 0]])
    return PlateMesh(nodes, elements, boundary, 2, 2, np.array([1.0, 0]), np.array([0, 1.0]))


@pytest.mark.parametrize("element", ["q4i", "q4"])
@pytest.mark.parametrize("plane", ["strain", "stress"])
def test_patch_test_constant_strain_on_a_distorted_mesh(plane, element):
    """A linear field u = A X on all nodes is an equilibrium state: the interior node
    (the only free one) carries no out-of-balance force, and the incompatible modes
    of a homogeneous deformation stay zero (with or without them)."""
    mesh = distorted_patch()
    mat = Material(1.0e6, 0.3, 1000.0, plane)
    a = np.array([[1e-3, 4e-4], [-2e-4, 6e-4]])
    boundary_nodes = np.array([0, 1, 2, 3, 5, 6, 7, 8])
    s = Structure(mesh, mat, fixed_nodes=boundary_nodes, element=element)
    u_exact = (mesh.nodes @ a.T).ravel()
    modes = s.new_modes()
    for _ in range(5):  # the modes of a homogeneous field are zero; check they stay so
        s.tangent_and_force(u_exact, modes)
        s.update_modes(np.zeros_like(u_exact), modes)
    assert modes.shape == (4, 4 if element == "q4i" else 0)
    assert np.abs(modes).max(initial=0.0) < 1e-14
    # the interior node (4) carries no out-of-balance force under the linear field
    _, f_int = s.tangent_and_force(u_exact, modes)
    free_dofs = s.asm.free
    assert set(free_dofs.tolist()) == {8, 9}
    scale = mat.young * np.abs(a).max()
    assert np.abs(f_int).max() < 1e-10 * scale


def test_patch_test_recovers_interior_displacement_by_solving():
    """Boundary nodes on a linear field u = A X, the interior node starting at rest:
    Newton finds u = A X at the interior node."""
    mesh = distorted_patch()
    a = np.array([[2e-3, 1e-3], [5e-4, -1e-3]])
    target = (mesh.nodes @ a.T).ravel()
    s2 = Structure(mesh, Material(1.0e6, 0.3, 1000.0), fixed_nodes=[0, 1, 2, 3, 5, 6, 7, 8])
    u = target.copy()
    u[8:10] = 0.0  # interior node starts at rest
    modes = s2.new_modes()
    for _ in range(10):
        k_data, f_int = s2.tangent_and_force(u, modes)
        du = np.linalg.solve(s2.asm.matrix(k_data).toarray(), -f_int)
        s2.update_modes(s2.asm.expand(du), modes)
        u[8:10] += du
    assert np.allclose(u[8:10], target[8:10], rtol=0, atol=1e-12)


@given(angle=st.floats(-np.pi, np.pi), shift=st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
@settings(max_examples=25, deadline=None)
def test_rigid_rotation_gives_no_stress(angle, shift):
    """A large rigid rotation plus translation: zero internal force (objectivity of E)."""
    mesh = plate_mesh((0.0, 0.0), 0.08, 0.003, 10, 2)
    s = Structure(mesh, STEEL, fixed_nodes=[])
    c, sn = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -sn], [sn, c]])
    x = mesh.nodes @ rot.T + np.array(shift)
    u = (x - mesh.nodes).ravel()
    _, f_int = s.tangent_and_force(u, s.new_modes())
    assert np.abs(f_int).max() < 1e-6 * STEEL.young * 0.003  # force per unit width scale


@given(seed=st.integers(0, 2**31 - 1), angle=st.floats(-1.5, 1.5), strain=st.floats(1e-4, 0.02))
@settings(max_examples=25, deadline=None)
def test_tangent_equals_finite_difference_of_internal_force(seed, angle, strain):
    """K_T (condensed) = d f_int / d u at random deformed states, modes re-equilibrated.

    A state: a large rotation about the clamped edge's centre, a bending curvature and
    random nodal perturbations, with strains up to 2 %.
    """
    rng = np.random.default_rng(seed)
    mesh = plate_mesh((0.0, 0.0), 0.02, 0.004, 3, 2)
    mat = Material(1.0e6, 0.3, 1000.0)
    s = Structure(mesh, mat, fixed_nodes=[])
    x = mesh.nodes
    c, sn = np.cos(angle), np.sin(angle)
    bent = x + strain * np.column_stack([x[:, 1] ** 2 / 0.02, -x[:, 0] * x[:, 1] / 0.02])
    moved = bent @ np.array([[c, -sn], [sn, c]]).T
    u0 = (moved - x).ravel() + strain * 0.004 * rng.standard_normal(s.n_free)

    def equilibrated_force(u_free):
        """f_int with the modes at their internal equilibrium (the condensed problem)."""
        modes = s.new_modes()
        s.equilibrate_modes(s.asm.expand(u_free), modes)
        k, f = s.tangent_and_force(s.asm.expand(u_free), modes)
        return s.asm.matrix(k).toarray(), f.copy()

    k0, _ = equilibrated_force(u0)
    eps = 1e-7 * 0.004
    fd = np.empty_like(k0)
    for j in range(s.n_free):
        du = np.zeros(s.n_free)
        du[j] = eps
        fd[:, j] = (equilibrated_force(u0 + du)[1] - equilibrated_force(u0 - du)[1]) / (2 * eps)
    assert np.allclose(k0, fd, rtol=1e-5, atol=1e-6 * np.abs(k0).max())
    assert np.allclose(k0, k0.T, atol=1e-9 * np.abs(k0).max())


def test_elasticity_matrices():
    d = elasticity_matrix(1.0, 0.25, "stress")
    assert np.allclose(d, np.array([[1, 0.25, 0], [0.25, 1, 0], [0, 0, 0.375]]) / (1 - 0.0625))
    # plane strain: a uniaxial strain needs lateral stress nu/(1-nu) of the axial one
    d = elasticity_matrix(1.0, 0.25, "strain")
    assert np.isclose(d[1, 0] / d[0, 0], 0.25 / 0.75)


def test_static_solve_converges_on_a_stiff_cantilever():
    mesh = plate_mesh((0.0, 0.0), 0.08, 0.003, 20, 2, direction=(1.0, 0.0))
    s = Structure(mesh, STEEL, fixed_nodes=mesh.edge_nodes("start"))
    tip = mesh.node_at(20, 1)
    u, _ = static_solve(s, s.nodal_force(tip, 0.0, -1.0))
    assert np.all(np.isfinite(u))


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 40),
    kd=st.integers(0, 12),
    seed=st.integers(0, 2**31 - 1),
)
def test_banded_cholesky_factors_and_solves_an_spd_band_matrix(n, kd, seed):
    """U^T U = A for a random SPD band matrix, the solve meets A x = b and the band's
    product is A b, against NumPy's dense algebra; a matrix that is not positive definite
    is refused."""
    from sphfem.solid.assembly import BandedCholesky, band_matvec

    rng = np.random.default_rng(seed)
    kd = min(kd, n - 1)
    a = np.zeros((n, n))
    for k in range(kd + 1):  # a band of random entries, made SPD by its diagonal
        d = rng.standard_normal(n - k)
        a += np.diag(d, k) + (np.diag(d, -k) if k else 0.0)
    a += np.diag(np.abs(a).sum(axis=1) + 1.0)
    ab = np.zeros((kd + 1, n))  # LAPACK upper band storage ab[kd + i - j, j] = A[i, j]
    for j in range(n):
        for i in range(max(0, j - kd), j + 1):
            ab[kd + i - j, j] = a[i, j]
    factor = BandedCholesky(ab)
    u = np.zeros((n, n))
    for j in range(n):
        for i in range(max(0, j - kd), j + 1):
            u[i, j] = factor.c[kd + i - j, j]
    assert np.allclose(u, np.linalg.cholesky(a).T, rtol=1e-12, atol=1e-12 * np.abs(u).max())
    b = rng.standard_normal(n)
    assert np.allclose(a @ factor.solve(b), b, rtol=1e-10, atol=1e-10 * np.abs(b).max())
    # the product from the same storage (Wilson-theta's M v from the mass band)
    scale = np.abs(a).sum(axis=1).max() * np.abs(b).max()
    assert np.allclose(band_matvec(ab, b), a @ b, rtol=0, atol=1e-14 * scale)
    # K + c M given as its two band storages (as Wilson-theta's K^): the same factor
    shifted = BandedCholesky(0.5 * ab, 2.0, 0.25 * ab)
    assert np.allclose(shifted.c, factor.c, rtol=1e-14, atol=1e-14 * np.abs(u).max())
    ab[kd, n // 2] = -1.0  # a negative pivot: not positive definite
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        BandedCholesky(ab)


def test_element_loop_gives_the_same_bits_for_any_number_of_blocks():
    """The element loop cuts the elements into one block per thread; each element's
    condensed tangent, force and recovery data must not depend on the blocks (the
    results are the same for any thread count)."""
    from sphfem.solid.element import KERNELS

    element_system = KERNELS[2][0]
    mesh = plate_mesh((0.0, 0.0), 0.08, 0.003, 13, 3, direction=(0.3, 1.0))
    s = Structure(mesh, STEEL, fixed_nodes=mesh.edge_nodes("start"))
    rng = np.random.default_rng(7)
    u = 1e-4 * rng.standard_normal(s.asm.n_dof)
    modes = 1e-5 * rng.standard_normal((len(mesh.elements), 4))
    results = []
    for blocks in (1, 2, 3, 7, 39, 100):
        out = [np.full_like(a, np.nan) for a in (s.kc, s.fc, s.recover_k, s.recover_f)]
        element_system(mesh.elements, u, modes, s.grads, s.wdet, s.dmat, *out, blocks)
        results.append(out)
    for out in results:
        assert all(np.isfinite(a).all() for a in out)  # every element written
        assert all(np.array_equal(a, b) for a, b in zip(out, results[0], strict=True))
