"""Structured meshes of four-node quadrilaterals for rectangular plates.

A plate is given by its base point, its length along a direction and its
thickness across it. Nodes are numbered through the thickness first, so that
the stiffness matrix has a narrow band. The boundary is exposed as a closed
chain of segments, counter-clockwise, each with its outward normal.
"""

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlateMesh:
    nodes: np.ndarray  # (n_nodes, 2) reference coordinates X
    elements: np.ndarray  # (n_el, 4) node indices, counter-clockwise
    boundary: np.ndarray  # (n_seg, 2) node pairs (F, S), counter-clockwise around the solid
    n_along: int
    n_through: int
    axis: np.ndarray  # unit vector along the length
    normal: np.ndarray  # unit vector across the thickness (axis rotated +90 degrees)

    def node_at(self, i_along: int, j_through: int) -> int:
        return i_along * (self.n_through + 1) + j_through

    def edge_nodes(self, edge: str) -> np.ndarray:
        """Nodes on 'start' (i = 0), 'end' (i = n_along), 'lower' or 'upper' (across) edges."""
        ni, nj = self.n_along, self.n_through
        if edge == "start":
            return np.array([self.node_at(0, j) for j in range(nj + 1)])
        if edge == "end":
            return np.array([self.node_at(ni, j) for j in range(nj + 1)])
        if edge == "lower":
            return np.array([self.node_at(i, 0) for i in range(ni + 1)])
        if edge == "upper":
            return np.array([self.node_at(i, nj) for i in range(ni + 1)])
        raise ValueError(f"unknown edge {edge!r}")

    def boundary_normals(self, coords=None) -> np.ndarray:
        """Outward unit normals of the boundary segments (in `coords`, default reference)."""
        x = self.nodes if coords is None else coords
        d = x[self.boundary[:, 1]] - x[self.boundary[:, 0]]
        n = np.column_stack([d[:, 1], -d[:, 0]])  # right of a counter-clockwise chain
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def plate_mesh(base, length, thickness, n_along, n_through, direction=(0.0, 1.0)) -> PlateMesh:
    """Mesh the rectangle whose edge 'start' is centred on `base`.

    The plate runs from `base` a distance `length` along `direction`; it spans
    thickness/2 on each side of that line. For a baffle clamped at the floor,
    base = (x_mid, 0) and direction = (0, 1).
    """
    if n_along < 1 or n_through < 1:
        raise ValueError("n_along and n_through must be >= 1")
    axis = np.asarray(direction, dtype=float)
    axis = axis / math.hypot(*axis)
    normal = np.array([-axis[1], axis[0]])
    s = np.linspace(0.0, length, n_along + 1)
    r = np.linspace(-0.5 * thickness, 0.5 * thickness, n_through + 1)
    ss, rr = np.meshgrid(s, r, indexing="ij")  # (n_along+1, n_through+1)
    nodes = np.asarray(base, float) + ss.reshape(-1, 1) * axis + rr.reshape(-1, 1) * normal
    nj = n_through + 1
    elements = []
    for i in range(n_along):
        for j in range(n_through):
            a = i * nj + j
            # (s, r) is a right-handed frame, so this order is counter-clockwise
            elements.append([a, a + nj, a + nj + 1, a + 1])
    # the boundary, counter-clockwise around the (s, r) rectangle
    ring = [i * nj + 0 for i in range(n_along + 1)]  # along r = -t/2, s increasing
    ring += [n_along * nj + j for j in range(1, nj)]  # end edge, r increasing
    ring += [i * nj + nj - 1 for i in range(n_along - 1, -1, -1)]  # r = +t/2, s decreasing
    ring += [j for j in range(nj - 2, 0, -1)]  # start edge, r decreasing
    boundary = np.array([[ring[k], ring[(k + 1) % len(ring)]] for k in range(len(ring))])
    return PlateMesh(
        nodes,
        np.array(elements, dtype=np.int64),
        boundary.astype(np.int64),
        n_along,
        n_through,
        axis,
        normal,
    )
