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
