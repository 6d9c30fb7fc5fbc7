"""The water's start ([initial]): at rest in the tank or on the ground, against the tank's
velocity at t = 0 in closed form; the seeded perturbation of an ensemble's member,
against its bound and its seed."""

import math

import numpy as np
import pytest
from conftest import tank_case

from sphfem.case import CaseError
from sphfem.simulation import Simulation

A, F = 0.01, 2.4  # the paper's forcing: x = A sin(2 pi f t), v(0) = 2 pi f A
SWAY = {"x": {"type": "harmonic", "amplitude": A, "frequency": F}}


def start(**extra):
    return Simulation(tank_case(**extra)).state


def test_water_at_rest_on_the_ground_moves_against_the_tank_in_its_frame():
    state = start(motion=SWAY, initial={"water": "at_rest_on_ground"})
    assert np.allclose(state.vel[:, 0], -2 * math.pi * F * A, rtol=1e-14, atol=0)
    assert np.all(state.vel[:, 1] == 0.0)
    assert np.all(start(motion=SWAY).vel == 0.0)  # at rest in the tank: today's start


def test_a_ramped_motion_starts_at_rest_either_way():
    ramped = {"x": SWAY["x"] | {"ramp": 1.0}}
    assert np.all(start(motion=ramped, initial={"water": "at_rest_on_ground"}).vel == 0.0)


def test_water_at_rest_on_the_ground_of_a_rolling_tank_turns_against_it():
    """A roll theta = a sin(2 pi f t) about the pivot p: omega(0) = 2 pi f a, and still
    water reads u = -omega z x (r - p) in the tank's frame."""
    a, p = 2.0, (0.15, 0.05)
    roll = {"roll": {"pivot": list(p), "unit": "deg",
                     "signal": {"type": "harmonic", "amplitude": a, "frequency": 0.5}}}  # fmt: skip
    state = start(motion=roll, initial={"water": "at_rest_on_ground"})
    omega = 2 * math.pi * 0.5 * math.radians(a)
    r = state.pos - np.array(p)
    assert np.allclose(state.vel[:, 0], omega * r[:, 1], rtol=0, atol=1e-15)
    assert np.allclose(state.vel[:, 1], -omega * r[:, 0], rtol=0, atol=1e-15)


def test_a_members_perturbation_is_bounded_seeded_and_keeps_the_particles():
    dx, eps = 0.005, 1e-6
    lattice = start()
    one = start(initial={"perturbation": eps, "seed": 1})
    again = start(initial={"perturbation": eps, "seed": 1})
    other = start(initial={"perturbation": eps, "seed": 2})
    assert len(one.mass) == len(lattice.mass) == len(other.mass)
    moved = one.pos - lattice.pos
    assert np.abs(moved).max() <= eps * dx and np.abs(moved).max() > 0.9 * eps * dx
    # uniform on [-eps dx, eps dx]: mean 0, RMS eps dx / sqrt(3) (1,200 particles x 2)
    assert abs(moved.mean()) < 0.05 * eps * dx
    assert np.sqrt((moved**2).mean()) == pytest.approx(eps * dx / math.sqrt(3), rel=0.05)
    assert np.array_equal(one.pos, again.pos)
    assert not np.array_equal(one.pos, other.pos)
    assert np.array_equal(one.rho, lattice.rho) and np.all(one.vel == 0.0)


def test_a_perturbation_beyond_its_range_is_refused_naming_the_field():
    with pytest.raises(CaseError, match=r"initial\.perturbation"):
        tank_case(initial={"perturbation": 0.1})
    with pytest.raises(CaseError, match=r"initial\.water"):
        tank_case(initial={"water": "falling"})
