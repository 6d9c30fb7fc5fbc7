"""A meshed elastic body: mesh + material + supports, with its matrices and loads."""

from dataclasses import dataclass

import numba
import numpy as np

from sphfem.solid.assembly import Assembler
from sphfem.solid.element import (
    ELEMENT_TYPES,
    KERNELS,
    Q4I,
    ElementType,
    elasticity_matrix,
    element_mass,
    reference_gradients,
)
from sphfem.solid.mesh import PlateMesh


@dataclass(frozen=True)
class Material:
    young: float
    poisson: float
    density: float
    plane: str = "strain"  # or "stress"


class Structure:
    """Total-Lagrangian model of one meshed body; dofs (2 per node) x then y."""

    def __init__(
        self,
        mesh: PlateMesh,
        material: Material,
        fixed_nodes,
        damping=0.0,
        lumped_mass=False,
        element: ElementType | str = Q4I,
    ):
        self.mesh, self.material, self.damping = mesh, material, float(damping)
        self.element = el = ELEMENT_TYPES[element] if isinstance(element, str) else element
        self._system, self._update_modes, self._strain_energy = KERNELS[el.modes]
        self.fixed_nodes = np.asarray(fixed_nodes, dtype=np.int64)
        fixed_dofs = np.concatenate([2 * self.fixed_nodes, 2 * self.fixed_nodes + 1])
        self.asm = Assembler(mesh.elements, len(mesh.nodes), fixed_dofs)
        self.dmat = elasticity_matrix(material.young, material.poisson, material.plane)
        self.grads, self.wdet, self.nval = reference_gradients(mesh.nodes, mesh.elements, el.modes)
        n_el, nd, ni = len(mesh.elements), el.dofs, el.internal_dofs
        me = element_mass(mesh.elements, self.wdet, self.nval, material.density, lumped_mass)
        me2 = np.zeros((n_el, nd, nd))  # both components
        me2[:, 0::2, 0::2] = me
        me2[:, 1::2, 1::2] = me
        self.mass_data = self.asm.matrix_data(me2)
        self.mass_band = self.asm.band_data(me2)
        self.k_band = np.empty_like(self.mass_band)

        self._me2 = me2
        # work arrays of the element loop
        self.kc = np.empty((n_el, nd, nd))
        self.fc = np.empty((n_el, nd))
        self.recover_k = np.empty((n_el, ni, nd))
        self.recover_f = np.empty((n_el, ni))
        self.k_data = np.empty_like(self.mass_data)
        self.f_int = np.empty(self.asm.n_free)

    @property
    def n_free(self):
        return self.asm.n_free

    def new_modes(self):
        """Incompatible-mode parameters of an undeformed body, (n_el, internal dofs)."""
        return np.zeros((len(self.mesh.elements), self.element.internal_dofs))

    def tangent_and_force(self, u_full, modes):
        """(K_T CSR data, f_int free vector) at the full displacement u_full; the
        recovery data for the modes is kept for `update_modes`."""
        self._elements(u_full, modes)
        self.asm.matrix_data(self.kc, self.k_data)
        self.asm.vector(self.fc, self.f_int)
        return self.k_data, self.f_int

    def tangent_band_and_force(self, u_full, modes):
        """As `tangent_and_force`, with K_T in upper band storage (kd + 1, n_free)."""
        self._elements(u_full, modes)
        self.asm.band_data(self.kc, self.k_band)
        self.asm.vector(self.fc, self.f_int)
        return self.k_band, self.f_int

    def equilibrate_modes(self, u_full, modes, max_iter=30, tol=1e-15):
        """Newton on the element modes alone (u fixed) until their own residual vanishes,
        in place: the state the condensed problem assumes."""
        zero = np.zeros(self.asm.n_dof)
        for _ in range(max_iter):
            self._elements(u_full, modes)
            self._update_modes(self.mesh.elements, zero, modes, self.recover_k, self.recover_f)
            if np.abs(self.recover_f).max() < tol:
                break

    def update_modes(self, du_full, modes):
        """Recover the modes after a displacement increment du (linearised at the last
        `tangent_and_force` state)."""
        self._update_modes(self.mesh.elements, du_full, modes, self.recover_k, self.recover_f)

    def _elements(self, u_full, modes):
        """Condensed element tangents and forces at (u_full, modes), into self.kc, self.fc."""
        self._system(
            self.mesh.elements,
            u_full,
            modes,
            self.grads,
            self.wdet,
            self.dmat,
            self.kc,
            self.fc,
            self.recover_k,
            self.recover_f,
            numba.get_num_threads(),
        )

    # -- loads ----------------------------------------------------------------------------
    def mass_matrix(self):
        return self.asm.matrix(self.mass_data)

    def body_force(self, bx, by=None):
        """Free-dof load of an acceleration field: int rho N^T b dV, with b uniform
        (bx, by) or given per node as an (n_nodes, 2) array bx (interpolated by N)."""
        if by is None:
            b = np.asarray(bx, dtype=float).ravel()
        else:
            b = np.tile([bx, by], len(self.mesh.nodes))
        fe = np.einsum("epq,eq->ep", self._me2, b[self.asm.edofs])
        return self.asm.vector(fe)

    def strain_energy(self, u_full, modes):
        return self._strain_energy(
            self.mesh.elements, u_full, modes, self.grads, self.wdet, self.dmat
        )

    def nodal_force(self, node, fx, fy):
        f = np.zeros(self.asm.n_dof)
        f[2 * node], f[2 * node + 1] = fx, fy
        return f[self.asm.free]

    def pressure_load(self, pressure, segments=None):
        """Free-dof load of a pressure p on boundary segments (dead load, reference
        geometry): traction -p n, shared equally by the two nodes of a segment."""
        b = self.mesh.boundary if segments is None else self.mesh.boundary[segments]
        x = self.mesh.nodes
        d = x[b[:, 1]] - x[b[:, 0]]
        length = np.linalg.norm(d, axis=1)
        n = np.column_stack([d[:, 1], -d[:, 0]]) / length[:, None]
        p = np.broadcast_to(np.asarray(pressure, float), (len(b),))
        f = np.zeros(self.asm.n_dof)
        for node_col in (0, 1):
            np.add.at(f, 2 * b[:, node_col], -0.5 * p * length * n[:, 0])
            np.add.at(f, 2 * b[:, node_col] + 1, -0.5 * p * length * n[:, 1])
        return f[self.asm.free]

    # -- energies -----------------------------------------------------------------------------
    def kinetic_energy(self, v_free):
        return 0.5 * float(v_free @ (self.mass_matrix() @ v_free))
