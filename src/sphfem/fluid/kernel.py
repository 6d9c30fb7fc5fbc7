"""2D SPH kernels, both of support 2h.

Cubic spline (docs/method.md section 2, the paper's), W(r, h) = sigma * f(q), q = r/h,
sigma = 10 / (7 pi h^2):
    f = 1 - 3/2 q^2 + 3/4 q^3     for 0 <= q < 1
    f = 1/4 (2 - q)^3             for 1 <= q < 2
    f = 0                         otherwise

Wendland C2 (Wendland 1995; in 2D SPH as Dehnen & Aly 2012, eq. 5 scaled to support
2h), sigma = 7 / (4 pi h^2):
    f = (1 - q/2)^4 (1 + 2 q)     for 0 <= q < 2
Its Fourier transform is positive, so, unlike the cubic spline, a lattice of
particles under it is stable against pairing (Dehnen & Aly 2012, section 3).

The pair loops take the kernel as an integer (`CUBIC_SPLINE`, `WENDLAND_C2`): Numba
compiles one branch on a value that is the same for every pair.
"""

import math

import numpy as np
from numba import njit

SUPPORT = 2.0  # kernel radius in units of h
CUBIC_SPLINE = 0
WENDLAND_C2 = 1
KERNELS = {"cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2}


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


@njit(cache=True, inline="always")
def wendland_w(r, h):
    """Wendland C2 value W(r, h)."""
    q = r / h
    a = max(1.0 - 0.5 * q, 0.0)
    a2 = a * a
    return 7.0 / (4.0 * math.pi * h * h) * a2 * a2 * (1.0 + 2.0 * q)


@njit(cache=True, inline="always")
def wendland_dwdr(r, h):
    """Wendland C2 radial derivative: dW/dr = -35/(4 pi h^3) q (1 - q/2)^3."""
    q = r / h
    a = max(1.0 - 0.5 * q, 0.0)
    return -35.0 / (4.0 * math.pi * h * h * h) * q * a * a * a


@njit(cache=True, inline="always")
def w_of(kind, r, h):
    """W(r, h) of the kernel `kind`."""
    if kind == WENDLAND_C2:
        return wendland_w(r, h)
    return kernel_w(r, h)


@njit(cache=True, inline="always")
def dwdr_of(kind, r, h):
    """dW/dr of the kernel `kind`."""
    if kind == WENDLAND_C2:
        return wendland_dwdr(r, h)
    return kernel_dwdr(r, h)


@njit(cache=True)
def kernel_values(r, h, kind=CUBIC_SPLINE):
    """Vectorised W for an array of distances (tests, plots)."""
    out = np.empty_like(r)
    for k in range(r.size):
        out.flat[k] = w_of(kind, r.flat[k], h)
    return out


@njit(cache=True)
def kernel_gradients(dx, dy, h, kind=CUBIC_SPLINE):
    """grad W evaluated at separations (dx, dy); returns (gx, gy)."""
    gx = np.empty_like(dx)
    gy = np.empty_like(dy)
    for k in range(dx.size):
        r = math.sqrt(dx.flat[k] ** 2 + dy.flat[k] ** 2)
        if r > 0.0:
            f = dwdr_of(kind, r, h) / r
        else:
            f = 0.0
        gx.flat[k] = f * dx.flat[k]
        gy.flat[k] = f * dy.flat[k]
    return gx, gy
