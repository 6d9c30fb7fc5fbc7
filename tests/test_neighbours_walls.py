"""Neighbour search and mirror walls, checked against brute force and geometry."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sphfem.fluid.neighbours import (
    CellGrid,
    brute_force_pairs,
    cell_list_pairs,
    closest_pair,
    sort_into_cells,
)
from sphfem.fluid.walls import (
    BOTTOM,
    LEFT,
    RIGHT,
    TOP,
    mirror_ghosts,
    mirrored_velocity,
    reflect_into_tank,
)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 300), radius=st.floats(0.02, 0.2))
@settings(max_examples=40, deadline=None)
def test_cell_list_finds_exactly_the_brute_force_pairs(seed, n, radius):
    pos = np.random.default_rng(seed).uniform(0, 1, size=(n, 2))
    grid = CellGrid.covering(0, 0, 1, 1, radius)
    assert cell_list_pairs(pos, grid, radius) == brute_force_pairs(pos, radius)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 300), radius=st.floats(0.02, 0.2))
@settings(max_examples=40, deadline=None)
def test_closest_pair_is_the_brute_force_minimum_among_the_fluid_points(seed, n, radius):
    """The closest pair of the first n_fluid points (the rest are ghosts), against the
    minimum over all pairs; inf when none is within radius."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 1, size=(n, 2))
    n_fluid = int(rng.integers(1, n + 1))
    grid = CellGrid.covering(0, 0, 1, 1, radius)
    order, start = sort_into_cells(pos, *grid.cells)
    got = closest_pair(pos[order], order, n_fluid, start, *grid.search)
    fluid = pos[:n_fluid]
    r = np.hypot(*(fluid[:, None, :] - fluid[None, :, :]).transpose(2, 0, 1))
    r = r[np.triu_indices(n_fluid, 1)]
    want = r.min() if len(r) and r.min() <= radius else np.inf
    assert got == want or np.isclose(got, want, rtol=1e-12)


def test_mirror_ghosts_reflect_position_and_normal_velocity():
    L, H, reach = 1.0, 0.5, 0.1
    pos = np.array(
        [[0.05, 0.25], [0.97, 0.25], [0.5, 0.02], [0.03, 0.04], [0.5, 0.48], [0.5, 0.25]]
    )
    vel = np.array([[1.0, 2.0]] * len(pos))
    gpos, src, flags = mirror_ghosts(pos, L, H, True, reach)
    ghosts = {
        (int(s), int(f)): (p, mirrored_velocity(*vel[s], f))
        for s, f, p in zip(src, flags, gpos, strict=True)
    }
    # one ghost per wall within reach, plus the corner ghost; none for the interior particle
    assert sorted(ghosts) == [
        (0, LEFT),
        (1, RIGHT),
        (2, BOTTOM),
        (3, LEFT),
        (3, BOTTOM),
        (3, LEFT | BOTTOM),
        (4, TOP),
    ]
    p, v = ghosts[(0, LEFT)]
    assert np.allclose(p, [-0.05, 0.25]) and np.allclose(v, [-1.0, 2.0])
    p, v = ghosts[(1, RIGHT)]
    assert np.allclose(p, [1.03, 0.25]) and np.allclose(v, [-1.0, 2.0])
    p, v = ghosts[(2, BOTTOM)]
    assert np.allclose(p, [0.5, -0.02]) and np.allclose(v, [1.0, -2.0])
    p, v = ghosts[(3, LEFT | BOTTOM)]
    assert np.allclose(p, [-0.03, -0.04]) and np.allclose(v, [-1.0, -2.0])
    p, v = ghosts[(4, TOP)]
    assert np.allclose(p, [0.5, 0.52]) and np.allclose(v, [1.0, -2.0])
    # an open tank has no top ghost
    _, src_open, flags_open = mirror_ghosts(pos, L, H, False, reach)
    assert TOP not in set(flags_open.tolist())


def test_ghosts_complete_the_lattice_near_a_corner():
    """Mirroring a lattice offset dx/2 from the walls continues the lattice beyond them."""
    dx = 0.01
    ii, jj = np.meshgrid(np.arange(10), np.arange(10))
    pos = (np.stack([ii.ravel(), jj.ravel()], axis=1) + 0.5) * dx
    gpos, _, _ = mirror_ghosts(pos, 1.0, 1.0, False, 0.027)
    expected = {(i, j) for i in range(-3, 10) for j in range(-3, 10) if i < 0 or j < 0}
    got = {tuple(np.round(p / dx - 0.5).astype(int)) for p in gpos}
    assert got == expected


def test_reflection_bounces_a_particle_that_crossed_a_wall():
    pos = np.array([[-0.001, 0.5], [0.5, -0.002], [0.5, 0.5], [-0.3, 0.5]])
    vel = np.array([[-1.0, 0.5], [0.2, -3.0], [1.0, 1.0], [-1.0, 0.0]])
    n = reflect_into_tank(pos, vel, 1.0, 1.0, False, 0.01)
    assert n == 2
    assert np.allclose(pos[:3], [[0.001, 0.5], [0.5, 0.002], [0.5, 0.5]])
    assert np.allclose(vel[:3], [[1.0, 0.5], [0.2, 3.0], [1.0, 1.0]])
    assert pos[3, 0] == -0.3  # too deep to be a wall touch: left for the stability check
