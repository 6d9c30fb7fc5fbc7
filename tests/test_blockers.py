"""Pairs across a thin solid do not interact (METHOD.md section 2, last paragraph)."""

import numpy as np

from sphfem import Simulation
from sphfem.fluid.blockers import segments_cross
from tests.conftest import tank_case


def test_segment_crossing():
    assert segments_cross(0, 0, 1, 1, 0, 1, 1, 0)
    assert not segments_cross(0, 0, 1, 0, 0, 1, 1, 1)  # parallel
    assert not segments_cross(0, 0, 0.4, 0.4, 0, 1, 1, 0)  # stops short
    assert segments_cross(0, 0, 0.5, 0.5, 0, 1, 1, 0)  # touches


def rates(case, vel, blockers=None):
    sim = Simulation(case)
    st = sim.state
    fld = sim.scheme.field(st.pos, vel(st.pos), st.rho, st.mass)
    return st.pos, sim.scheme.rates(fld, blockers)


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


def summation_density(scheme, fld, blockers):
    """sum_j m_j W_ij of each fluid particle over the pairs the rates use (neighbours and
    ghosts within 2h whose line of sight crosses no blocker or mirrored blocker); by
    all pairs, in NumPy."""
    from sphfem.fluid.kernel import kernel_values

    h = scheme.p.h
    seg = scheme._with_mirror_images(blockers)
    fluid = np.nonzero(fld.order < fld.n_fluid)[0]
    d = fld.pos[fluid, None, :] - fld.pos[None, :, :]
    r = np.linalg.norm(d, axis=2)
    near = (r < 2 * h) & (r > 0)
    a, b = np.nonzero(near)
    p, q = fld.pos[fluid[a]], fld.pos[b]
    cut = np.zeros(len(a), dtype=bool)
    for ax, ay, bx, by in seg:
        cut |= [segments_cross(*pp, *qq, ax, ay, bx, by) for pp, qq in zip(p, q, strict=True)]
    out = np.zeros(fld.n_fluid)
    np.add.at(out, fld.order[fluid[a[~cut]]], fld.mass[b[~cut]] * kernel_values(r[near][~cut], h))
    return out


def test_a_displacement_changes_the_density_as_the_summation_density_changes():
    """The density change the coupled step adds for particles the contact moved
    (FluidScheme.displaced_density) is the first-order change of sum_j m_j W_ij over the
    rates' pairs: displacing particles by 1e-9 m next to a blocking line at x = 0.15 (on
    both sides), on the floor (with their ghosts) and in the corner, the density of every
    particle changes as that sum does, to 1e-5 of the largest change; the mirror ghosts'
    shares reach the particles they mirror."""
    rng = np.random.default_rng(3)
    sim = Simulation(tank_case())
    st, scheme = sim.state, sim.scheme
    wall = np.array([[0.15, 0.0, 0.15, 0.2]])
    pos = st.pos
    moved = np.nonzero(
        ((np.abs(pos[:, 0] - 0.15) < 0.006) & (pos[:, 1] < 0.03))
        | ((pos[:, 0] < 0.008) & (pos[:, 1] < 0.008))
    )[0]
    disp = rng.normal(0.0, 1e-9, (len(moved), 2))
    after = pos.copy()
    after[moved] += disp
    fields = [scheme.field(x, st.vel, st.rho, st.mass) for x in (pos, after)]
    expected = summation_density(scheme, fields[1], wall) - summation_density(
        scheme, fields[0], wall
    )
    got = scheme.displaced_density(fields[0], moved, pos[moved], disp, wall)
    assert len(moved) >= 8 and np.count_nonzero(expected) > 3 * len(moved)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5 * np.abs(expected).max())
