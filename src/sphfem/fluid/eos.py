"""Tait equation of state (docs/method.md section 2): P = B [(rho/rho0)^7 - 1], B = rho0 c0^2/7,
with the sound speed c = c0 (rho/rho0)^3 that goes with it.

The scalar functions are the one home of the formulas: the compiled loops inline them,
and the array functions below are NumPy ufuncs over them.
"""

import numpy as np
from numba import njit, vectorize

GAMMA = 7.0


def tait_b(rho0, c0):
    """Stiffness B of the Tait equation."""
    return rho0 * c0 * c0 / GAMMA


@njit(cache=True, inline="always")
def pressure_of(rho, rho0, b):
    """P(rho) = B [(rho/rho0)^7 - 1]."""
    x = rho / rho0
    return b * (x**7 - 1.0)


@njit(cache=True, inline="always")
def density_of(p, rho0, b):
    """rho(P), the inverse of pressure_of."""
    return rho0 * (1.0 + p / b) ** (1.0 / GAMMA)


@njit(cache=True, inline="always")
def sound_of(rho, rho0, c0):
    """c(rho) = c0 (rho/rho0)^((gamma - 1)/2) = c0 (rho/rho0)^3."""
    x = rho / rho0
    return c0 * x * x * x


# the same formulas over arrays (or numbers), as NumPy ufuncs
SIGNATURE = ["float64(float64, float64, float64)"]
_pressures = vectorize(SIGNATURE, cache=True)(lambda rho, rho0, b: pressure_of(rho, rho0, b))
_densities = vectorize(SIGNATURE, cache=True)(lambda p, rho0, b: density_of(p, rho0, b))
_sounds = vectorize(SIGNATURE, cache=True)(lambda rho, rho0, c0: sound_of(rho, rho0, c0))


def tait_pressure(rho, rho0, c0):
    """P(rho) of densities."""
    return _pressures(rho, rho0, tait_b(rho0, c0))


def density_from_pressure(p, rho0, c0):
    """rho(P) of pressures."""
    return _densities(p, rho0, tait_b(rho0, c0))


def sound_speed(rho, rho0, c0):
    """c(rho) of densities."""
    return _sounds(rho, rho0, c0)


def compressive_energy(rho, mass, rho0, c0):
    """Stored elastic energy sum_i m_i e(rho_i), with de = P / rho^2 drho and e(rho0) = 0.

    e(rho) = B [rho^6 / (6 rho0^7) + 1/rho] - 7B / (6 rho0).
    """
    b = tait_b(rho0, c0)
    rho = np.asarray(rho)
    e = b * (rho**6 / (6.0 * rho0**7) + 1.0 / rho) - 7.0 * b / (6.0 * rho0)
    return float(np.sum(mass * e))


@njit(cache=True, inline="always")
def less_hydrostatic(rho, x, y, bx, by, rho0, c0):
    """delta-SPH's dyn: the density less its hydrostatic part rho0 (b.r)/c0^2 under the
    body force b (Fourtakas et al. 2019)."""
    return rho - rho0 * (bx * x + by * y) / (c0 * c0)
