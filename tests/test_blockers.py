"""Pairs across a thin solid do not interact (docs/method.md section 2, solids in the water)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sphfem import Simulation
from sphfem.fluid.blockers import bin_blockers, particle_blockers, segments_cross
from sphfem.geometry import bin_segments
from tests.conftest import distances_to_segments, tank_case


def test_segment_crossing():
    assert segments_cross(0, 0, 1, 1, 0, 1, 1, 0)
    assert not segments_cross(0, 0, 1, 0, 0, 1, 1, 1)  # parallel
    assert not segments_cross(0, 0, 0.4, 0.4, 0, 1, 1, 0)  # stops short
    assert segments_cross(0, 0, 0.5, 0.5, 0, 1, 1, 0)  # touches


def rates(case, vel, blockers=None):
    sim = Simulation(case)
    st = sim.state
    fld = sim.scheme.field(st.pos, vel(st.pos), st.rho, st.mass)
    return st.pos, sim.scheme.rates(fld, blockers)[:3]


def test_a_blocking_wall_separates_the_two_halves_exactly():
    """Water on both sides of a segment x = 0.15, the halves moving towards each other:
    with the segment blocking (and its mirror image below the floor, which blocks the
    ghosts), the left half's rates equal those of the left half alone, bit for bit;
    without it, the right half compresses the particles next to the line."""
    vel = lambda p: np.column_stack([np.where(p[:, 0] < 0.15, 0.1, -0.1), 0 * p[:, 0]])  # noqa: E731
    wall = np.array([[0.15, 0.0, 0.15, 0.2]])
    pos, (acc, drho, xsph) = rates(tank_case(), vel, wall)
    left = pos[:, 0] < 0.15
    half = tank_case(fluid={"blocks": [{"x": [0.0, 0.15], "y": [0.0, 0.1]}]})
    pos_h, (acc_h, drho_h, xsph_h) = rates(half, vel)
    assert np.array_equal(pos[left], pos_h)
    for a, b in ((acc[left], acc_h), (drho[left], drho_h), (xsph[left], xsph_h)):
        assert np.array_equal(a, b)
    _, (_, drho_open, _) = rates(tank_case(), vel)
    next_to_wall = left & (pos[:, 0] > 0.14)
    assert np.all(drho_open[next_to_wall] > drho[next_to_wall])  # compression across the line


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_seg=st.integers(0, 6), reach=st.integers(1, 2))
def test_blocker_lists_of_the_window_are_those_of_the_whole_grid(seed, n_seg, reach):
    """Binning the segments into the block of cells they reach gives each cell the list
    that binning into the whole grid gives it (segments partly or wholly off the grid
    too), and each point's list and clearance are the brute-force ones: the segments
    within the radius, and the distance to the nearest segment when below it."""
    rng = np.random.default_rng(seed)
    x0, y0, cell, nx, ny = -0.01, -0.02, 0.01, 17, 11
    seg = rng.uniform([-0.05, -0.05, -0.05, -0.05], [0.2, 0.12, 0.2, 0.12], (n_seg, 4))
    seg[: n_seg // 2, 2:] = seg[: n_seg // 2, :2] + rng.uniform(-0.01, 0.01, (n_seg // 2, 2))
    whole_list, whole_start = bin_segments(seg, x0, y0, cell, nx, ny, reach)
    win_list, win_start, (i_off, j_off, wnx, wny) = bin_blockers(seg, x0, y0, cell, nx, ny, reach)
    for c in range(nx * ny):
        j, i = divmod(c, nx)
        listed = whole_list[whole_start[c] : whole_start[c + 1]]
        if i_off <= i < i_off + wnx and j_off <= j < j_off + wny:
            w = (j - j_off) * wnx + (i - i_off)
            assert np.array_equal(win_list[win_start[w] : win_start[w + 1]], listed)
        else:
            assert len(listed) == 0
    pts = rng.uniform([x0, y0], [x0 + nx * cell, y0 + ny * cell], (300, 2))
    # sorted into cells as the neighbour search sorts them
    cells = ((pts[:, 1] - y0) // cell).astype(int) * nx + ((pts[:, 0] - x0) // cell).astype(int)
    order = np.argsort(cells, kind="stable")
    pts, cells = pts[order], cells[order]
    cell_start = np.searchsorted(cells, np.arange(nx * ny + 1))
    radius = reach * cell
    begin, end, near, clear = particle_blockers(
        pts, cell_start, nx, seg, win_list, win_start, (i_off, j_off, wnx, wny), radius
    )
    for k, dist in enumerate(distances_to_segments(pts, seg)):
        assert set(near[begin[k] : end[k]]) == set(np.nonzero(dist < radius)[0])
        if len(dist) and dist.min() < radius:
            assert np.isclose(clear[k], dist.min(), rtol=1e-12)
        else:
            assert clear[k] >= radius


@given(seed=st.integers(0, 2**31 - 1), angle=st.floats(-0.8, 0.8))
@settings(max_examples=12, deadline=None)
def test_blocked_pairs_are_exactly_those_whose_line_of_sight_crosses_the_solid(seed, angle):
    """A random cloud of water around a rotated 3 mm plate (thinner than h): the pair
    loop's continuity rate equals sum_j m_j v_ij . grad W_ij over every pair within 2h
    whose segment i-j crosses none of the plate's boundary segments, by brute force over
    all pairs and segments. The pair loop tests only the pairs whose clearances allow a
    crossing, against the segments near the particle (`particle_blockers`)."""
    from sphfem.fluid.kernel import SUPPORT, kernel_dwdr
    from sphfem.geometry import segment_ends
    from sphfem.solid.mesh import plate_mesh

    case = tank_case(scheme={"delta_sph": 0.0})
    scheme = Simulation(case).scheme
    h = case.h
    rng = np.random.default_rng(seed)
    # 2h clear of the walls: no mirror ghosts
    pos = rng.uniform([0.11, 0.02], [0.19, 0.15], (700, 2))
    vel = rng.normal(0.0, 0.1, (700, 2))
    mass = np.full(700, 0.025)
    rho = np.full(700, case.fluid.density)
    mesh = plate_mesh((0.15, 0.03), 0.08, 0.003, 20, 2, (np.sin(-angle), np.cos(angle)))
    seg = segment_ends(mesh.nodes, mesh.boundary)
    fld = scheme.field(pos, vel, rho, mass)
    assert fld.n_ghost == 0
    drho = scheme.rates(fld, seg)[1]
    i, j = np.nonzero(np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1)) < SUPPORT * h)
    i, j = i[i != j], j[i != j]
    # segments_cross of every pair with every segment (its test above), all at once
    p1, p2 = pos[i][:, None], pos[j][:, None]
    q1, q2 = seg[None, :, :2], seg[None, :, 2:]

    def side(a, b, c):  # (b - a) x (c - a)
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
            c[..., 0] - a[..., 0]
        )

    d1, d2 = side(q1, q2, p1), side(q1, q2, p2)
    d3, d4 = side(p1, p2, q1), side(p1, p2, q2)
    crossing = (d1 * d2 <= 0.0) & (d3 * d4 <= 0.0) & ~((d1 == 0.0) & (d2 == 0.0))
    seen = ~crossing.any(axis=1)
    # the test has pairs to block: 1,504 in the median cloud, 458 in the fewest seen (a
    # plate tilted far, half out of the cloud; a guard of 500 failed there)
    assert (~seen).sum() > 100
    i, j = i[seen], j[seen]
    d = pos[i] - pos[j]
    r = np.hypot(d[:, 0], d[:, 1])
    dwdr = np.array([kernel_dwdr(x, h) for x in r])
    term = mass[j] * np.einsum("ij,ij->i", vel[i] - vel[j], d) * dwdr / r
    expected = np.bincount(i, weights=term, minlength=700)
    scale = np.abs(expected).max()
    assert np.allclose(drho, expected, rtol=1e-9, atol=1e-12 * scale)
