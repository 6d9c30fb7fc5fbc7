"""The SPH pair terms (docs/method.md section 2), one small compiled function each.

Each takes the scalars of one pair i, j, with r_ij = r_i - r_j, v_ij = v_i - v_j,
f = (dW/dr)/|r_ij| (so grad_i W_ij = f r_ij) and vdotr = v_ij . r_ij, and returns its
contribution. The fluid's sums (`equations.pair_rates`) and the wall particles' sums
(`sphfem.coupling.wall_particles`) call the same functions; Numba inlines them into
their loops, so a term costs what its formula costs.
"""

from numba import njit


@njit(cache=True, inline="always")
def continuity(m_j, vdotr, f):
    """drho_i/dt += m_j v_ij . grad_i W_ij."""
    return m_j * vdotr * f


@njit(cache=True, inline="always")
def artificial_viscosity(vdotr, r2, h, eta2h2, alpha, beta, c_bar, inv_rho_bar):
    """Monaghan's Pi_ij = (-alpha cbar mu + beta mu^2) / rhobar, mu = h v_ij.r_ij /
    (r_ij^2 + eta^2 h^2), on approaching pairs only (v_ij . r_ij < 0). min() instead of
    a branch, which a disordered flow would mispredict half of the time."""
    mu = h * min(vdotr, 0.0) / (r2 + eta2h2)
    return (-alpha * c_bar * mu + beta * mu * mu) * inv_rho_bar


@njit(cache=True, inline="always")
def momentum(m_j, p_rho2_i, p_rho2_j, viscosity, f):
    """The coefficient c of dv_i/dt += c r_ij: -m_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) f,
    with p_rho2_i = P_i/rho_i^2 and p_rho2_j = P_j/rho_j^2."""
    return -m_j * (p_rho2_i + p_rho2_j + viscosity) * f


@njit(cache=True, inline="always")
def xsph_weight(m_j, inv_rho_bar, w):
    """The weight of v_j - v_i in the XSPH velocity: m_j / rhobar W_ij."""
    return m_j * inv_rho_bar * w


@njit(cache=True, inline="always")
def density_diffusion(delta_coef, d_i, d_j, f, v_j):
    """delta-SPH: delta h c0 2 (d_j - d_i) (r_ji . grad_i W_ij)/|r_ij|^2 V_j, with
    delta_coef = delta h c0, (r_ji . grad_i W_ij)/|r_ij|^2 = -f and V_j = m_j/rho_j; d =
    rho less its hydrostatic part (Fourtakas et al. 2019)."""
    return delta_coef * 2.0 * (d_j - d_i) * (-f) * v_j


@njit(cache=True, inline="always")
def concentration_weight(m_j, inv_rho_bar, f):
    """The coefficient of r_ij in grad C_i: Vbar_ij f, Vbar_ij = 2 m_j / (rho_i + rho_j)
    (so that m_i dr_i of a pair cancels)."""
    return m_j * inv_rho_bar * f


@njit(cache=True, inline="always")
def anti_clumping(w, w_dx, r_weight):
    """Monaghan (2000)'s factor of the shifting gradient: 1 + R (W_ij / W(dx))^4."""
    wr = w / w_dx
    wr2 = wr * wr
    return 1.0 + r_weight * wr2 * wr2


@njit(cache=True, inline="always")
def pair_lack(pair_distance, r, m_i, m_j):
    """The coefficient of r_ij in the push that parts a pair closer than pair_distance:
    the lack (pair_distance - r) along the pair's line, shared by mass."""
    return (pair_distance - r) / r * m_j / (m_i + m_j)


@njit(cache=True, inline="always")
def divergence_of_position(v_j, f, r2):
    """div r_i += -V_j r_ij . grad_i W_ij (2 where the kernel's support is full), V_j =
    m_j/rho_j."""
    return -v_j * f * r2
