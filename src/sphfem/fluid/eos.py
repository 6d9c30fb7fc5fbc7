"""Tait equation of state (docs/method.md section 2): P = B [(rho/rho0)^7 - 1], B = rho0 c0^2/7."""

import numpy as np

GAMMA = 7.0


def tait_b(rho0, c0):
    """Stiffness B of the Tait equation."""
    return rho0 * c0 * c0 / GAMMA


def tait_pressure(rho, rho0, c0):
    """P(rho) = B [(rho/rho0)^7 - 1]."""
    return tait_b(rho0, c0) * ((np.asarray(rho) / rho0) ** GAMMA - 1.0)


def density_from_pressure(p, rho0, c0):
    """Inverse of the Tait equation."""
    return rho0 * (1.0 + np.asarray(p) / tait_b(rho0, c0)) ** (1.0 / GAMMA)


def compressive_energy(rho, mass, rho0, c0):
    """Stored elastic energy sum_i m_i e(rho_i), with de = P / rho^2 drho and e(rho0) = 0.

    e(rho) = B [rho^6 / (6 rho0^7) + 1/rho] - 7B / (6 rho0).
    """
    b = tait_b(rho0, c0)
    rho = np.asarray(rho)
    e = b * (rho**6 / (6.0 * rho0**7) + 1.0 / rho) - 7.0 * b / (6.0 * rho0)
    return float(np.sum(mass * e))
