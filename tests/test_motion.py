"""Tank motion and frame forces, checked by finite differences of the kinematics."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sphfem.motion import HarmonicSignal, RecordSignal, TankMotion, add_body_forces


def fd(f, t, eps=1e-5):
    return (f(t + eps) - f(t - eps)) / (2 * eps)


@given(
    t=st.floats(0.0, 3.0),
    ramp=st.sampled_from([0.0, 1.5]),
    phase=st.floats(-3.0, 3.0),
)
@settings(max_examples=50, deadline=None)
def test_harmonic_signal_rates_are_its_derivatives(t, ramp, phase):
    s = HarmonicSignal(0.01, 2.4, phase, ramp)
    d, v, a = s(t)
    if 0 < ramp and abs(t - ramp) < 1e-4:
        return
    assert abs(v - fd(lambda x: s(x)[0], t)) < 1e-6
    assert abs(a - fd(lambda x: s(x)[1], t)) < 1e-4


def test_harmonic_ramp_starts_from_rest():
    s = HarmonicSignal(0.01, 2.4, 0.3, 1.0)
    assert s(0.0) == (0.0, 0.0, 0.0)
    assert np.allclose(s(1.0), HarmonicSignal(0.01, 2.4, 0.3, 0.0)(1.0))


def test_acceleration_record_integrates_exactly():
    """a(t) = cos(w t) sampled finely: v = sin(w t)/w and d = (1 - cos(w t))/w^2."""
    w = 3.0
    t = np.linspace(0, 4, 4001)
    s = RecordSignal(t, np.cos(w * t), "acceleration")
    for tt in (0.5, 1.7, 3.9):
        d, v, a = s(tt)
        assert abs(a - np.cos(w * tt)) < 1e-5
        assert abs(v - np.sin(w * tt) / w) < 1e-6
        assert abs(d - (1 - np.cos(w * tt)) / w**2) < 1e-6


def test_displacement_record_differentiates():
    w = 2.0
    t = np.linspace(0, 4, 801)
    s = RecordSignal(t, np.sin(w * t), "displacement")
    d, v, a = s(2.3)
    assert abs(d - np.sin(w * 2.3)) < 1e-8
    assert abs(v - w * np.cos(w * 2.3)) < 1e-6
    assert abs(a + w * w * np.sin(w * 2.3)) < 1e-3


@given(
    x0=st.tuples(st.floats(0.0, 0.3), st.floats(0.0, 0.2)),
    v0=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    t=st.floats(0.1, 2.0),
)
@settings(max_examples=40, deadline=None)
def test_frame_forces_reproduce_a_free_particle_seen_from_the_tank(x0, v0, t):
    """A particle in free fall (inertial frame) seen from a swaying, heaving, rolling tank.

    Its tank-frame acceleration, by finite differences of the exact transformation
    r = p + R^T (X - p - d), must equal gravity plus all frame forces
    (translation, Euler, centrifugal, Coriolis) evaluated at (r, r').
    """
    g = 9.81
    motion = TankMotion(
        HarmonicSignal(0.02, 1.3, 0.4),
        HarmonicSignal(0.01, 0.7, 1.1),
        HarmonicSignal(0.3, 0.9, 0.2),
        pivot=(0.15, 0.05),
    )
    p = np.array(motion.pivot)

    def tank_coords(tt):
        k = motion.kinematics(tt)
        X = np.array(x0) + np.array(v0) * tt + np.array([0.0, -0.5 * g * tt * tt])
        c, s = np.cos(k.theta), np.sin(k.theta)
        rel = X - p - np.array([k.x, k.y])
        return p + np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])

    eps = 1e-4
    r = tank_coords(t)
    rd = (tank_coords(t + eps) - tank_coords(t - eps)) / (2 * eps)
    rdd = (tank_coords(t + eps) - 2 * r + tank_coords(t - eps)) / eps**2
    k = motion.kinematics(t)
    bx, by = motion.uniform_body_force(k, g)
    acc = np.zeros((1, 2))
    add_body_forces(acc, r.reshape(1, 2), rd.reshape(1, 2), bx, by, k.omega, k.alpha, p[0], p[1])
    assert np.allclose(acc[0], rdd, atol=2e-4 * (1 + np.abs(rdd).max()))
