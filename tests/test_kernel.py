"""The cubic-spline kernel: normalisation and gradient consistency (docs/method.md section 2)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from sphfem.fluid.kernel import kernel_dwdr, kernel_gradients, kernel_values, kernel_w

h_values = st.floats(min_value=1e-4, max_value=1.0)


@given(h=h_values)
@settings(max_examples=30, deadline=None)
def test_kernel_integrates_to_one(h):
    """int W dA = int_0^{2h} W(r) 2 pi r dr = 1 for any h."""
    integral, _ = quad(lambda r: kernel_w(r, h) * 2 * math.pi * r, 0, 2 * h, points=[h])
    assert abs(integral - 1.0) < 1e-10


@given(h=h_values)
@settings(max_examples=30, deadline=None)
def test_kernel_first_moment_of_gradient_is_identity(h):
    """-int s_x dW/ds_x dA = int W dA = 1 (integration by parts): the gradient's consistency."""
    # in polar form: -int_0^{2h} r * dW/dr * pi r dr  (mean of cos^2 = 1/2)
    integral, _ = quad(lambda r: -kernel_dwdr(r, h) * math.pi * r * r, 0, 2 * h, points=[h])
    assert abs(integral - 1.0) < 1e-10


@given(
    h=st.floats(min_value=1e-3, max_value=1.0),
    q=st.floats(min_value=0.01, max_value=1.99),
)
@settings(max_examples=100, deadline=None)
def test_kernel_derivative_matches_finite_difference(h, q):
    r = q * h
    eps = 1e-6 * h
    if abs(q - 1.0) < 1e-4:  # the cubic spline's pieces join there; skip the seam
        return
    fd = (kernel_w(r + eps, h) - kernel_w(r - eps, h)) / (2 * eps)
    scale = 10 / (7 * math.pi * h**3)
    assert abs(kernel_dwdr(r, h) - fd) < 1e-6 * scale


@given(
    offset=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    h_factor=st.floats(min_value=1.2, max_value=2.0),
)
@settings(max_examples=30, deadline=None)
def test_lattice_sums_are_consistent(offset, h_factor):
    """On a unit-spacing lattice, sum V W ~ 1 and sum V (r_j - r_i) x grad_i W ~ I.

    These are the discrete forms of the two integral identities above; at the
    h/dx used by the method they hold to a few per cent.
    """
    dx = 1.0
    h = h_factor * dx
    ii, jj = np.meshgrid(np.arange(-6, 7), np.arange(-6, 7))
    rj = np.stack([ii.ravel(), jj.ravel()], axis=1) * dx
    ri = np.array(offset) * dx
    d = ri - rj  # r_ij
    r = np.hypot(d[:, 0], d[:, 1])
    shepard = np.sum(kernel_values(r, h)) * dx * dx
    gx, gy = kernel_gradients(d[:, 0].copy(), d[:, 1].copy(), h)
    moment = (
        np.array(
            [
                [np.sum(-d[:, 0] * gx), np.sum(-d[:, 0] * gy)],
                [np.sum(-d[:, 1] * gx), np.sum(-d[:, 1] * gy)],
            ]
        )
        * dx
        * dx
    )
    assert abs(shepard - 1) < 0.01
    assert np.allclose(moment, np.eye(2), atol=0.03)


def test_kernel_vanishes_beyond_support():
    assert kernel_w(2.0, 1.0) == 0.0 and kernel_dwdr(2.0, 1.0) == 0.0
    assert kernel_w(2.5, 1.0) == 0.0


@given(h=h_values, q=st.floats(min_value=0.01, max_value=1.99))
@settings(max_examples=50, deadline=None)
def test_wendland_c2_normalised_and_consistent(h, q):
    """Wendland C2: int W dA = 1, -int r dW/dr pi r dr = 1, and dW/dr against a central
    difference (it has no seam)."""
    from sphfem.fluid.kernel import WENDLAND_C2, dwdr_of, w_of

    def w(r):
        return w_of(WENDLAND_C2, r, h)

    def dw(r):
        return dwdr_of(WENDLAND_C2, r, h)

    assert abs(quad(lambda r: w(r) * 2 * math.pi * r, 0, 2 * h)[0] - 1.0) < 1e-10
    assert abs(quad(lambda r: -dw(r) * math.pi * r * r, 0, 2 * h)[0] - 1.0) < 1e-10
    r, eps = q * h, 1e-6 * h
    fd = (w(r + eps) - w(r - eps)) / (2 * eps)
    assert abs(dw(r) - fd) < 1e-6 * 7 / (4 * math.pi * h**3)
    assert w(2 * h) == 0.0 and dw(2 * h) == 0.0 and w(2.5 * h) == 0.0
