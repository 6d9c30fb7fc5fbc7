"""2D cubic-spline kernel (METHOD.md section 2).

W(r, h) = sigma * f(q), q = r/h, sigma = 10 / (7 pi h^2), support 2h:
    f = 1 - 3/2 q^2 + 3/4 q^3     for 0 <= q < 1
    f = 1/4 (2 - q)^3             for 1 <= q < 2
    f = 0                         otherwise
"""

import math

import numpy as np
from numba import njit

SUPPORT = 2.0  # kernel radius in units of h


@njit(cache=True, inline="always")
def kernel_w(r, h):
    """Kernel value W(r, h).

    Written as sigma/4 [max(2-q, 0)^3 - 4 max(1-q, 0)^3], which equals the
    piecewise form above, without branches (a disordered flow would mispredict
    them in the pair loop).
    """
    q = r / h
    sigma = 10.0 / (7.0 * math.pi * h * h)
    a = max(2.0 - q, 0.0)
    b = max(1.0 - q, 0.0)
    return 0.25 * sigma * (a * a * a - 4.0 * b * b * b)


@njit(cache=True, inline="always")
def kernel_dwdr(r, h):
    """Radial derivative dW/dr; grad_i W_ij = dW/dr * r_ij / |r_ij|."""
    q = r / h
    sigma = 10.0 / (7.0 * math.pi * h * h)
    a = max(2.0 - q, 0.0)
    b = max(1.0 - q, 0.0)
    return 0.75 * sigma / h * (4.0 * b * b - a * a)


@njit(cache=True)
def kernel_values(r, h):
    """Vectorised W for an array of distances (tests, plots)."""
    out = np.empty_like(r)
    for k in range(r.size):
        out.flat[k] = kernel_w(r.flat[k], h)
    return out


@njit(cache=True)
def kernel_gradients(dx, dy, h):
    """grad W evaluated at separations (dx, dy); returns (gx, gy)."""
    gx = np.empty_like(dx)
    gy = np.empty_like(dy)
    for k in range(dx.size):
        r = math.sqrt(dx.flat[k] ** 2 + dy.flat[k] ** 2)
        if r > 0.0:
            f = kernel_dwdr(r, h) / r
        else:
            f = 0.0
        gx.flat[k] = f * dx.flat[k]
        gy.flat[k] = f * dy.flat[k]
    return gx, gy
