"""Time integration (Wilson-theta, docs/method.md section 3) and the static Newton solver."""

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.sparse.linalg import splu

from sphfem.solid.assembly import BandedCholesky, band_matvec
from sphfem.solid.model import Structure


@dataclass
class SolidState:
    t: float
    u: np.ndarray  # free-dof displacement
    v: np.ndarray
    a: np.ndarray
    modes: np.ndarray  # incompatible-mode parameters (n_el, 4)


def factorize(structure: Structure, data):
    return splu(structure.asm.matrix(data).tocsc(), permc_spec="MMD_AT_PLUS_A")


class WilsonTheta:
    """Wilson-theta in incremental form, equilibrium at t + tau, tau = theta dt.

    K^ = K_T(u_t) + (6/tau^2) M + (3/tau) C,  C = mu M
    K^ du_tau = R(t+tau) - F_int(u_t) + M (6/tau v_t + 2 a_t) + C (2 v_t + tau/2 a_t)
    da_tau = (6/tau^2) du_tau - (6/tau) v_t - 3 a_t,  da = da_tau / theta
    dv = dt a_t + dt/2 da,  du = dt v_t + dt^2/2 a_t + dt^2/6 da

    With `iterations` > 0, Newton iterations restore equilibrium at t + tau
    (residual with F_int(u_t + du_tau)) until |r| < tol |R - F_int|.
    """

    def __init__(self, structure: Structure, theta=1.42, iterations=0, tol=1e-8):
        self.s = structure
        self.theta, self.iterations, self.tol = float(theta), int(iterations), float(tol)
        self.mass = structure.mass_matrix()

    def initial_state(self, load0, u0=None, v0=None) -> SolidState:
        s = self.s
        n = s.n_free
        u = np.zeros(n) if u0 is None else np.asarray(u0, float).copy()
        v = np.zeros(n) if v0 is None else np.asarray(v0, float).copy()
        modes = s.new_modes()
        if u0 is not None:
            s.equilibrate_modes(s.asm.expand(u), modes)
        if n == 0:  # every node clamped: nothing moves
            return SolidState(0.0, u, v, np.zeros(0), modes)
        _, f_int = s.tangent_and_force(s.asm.expand(u), modes)
        rhs = load0 - f_int - s.damping * (self.mass @ v)
        a = splu(self.mass.tocsc()).solve(rhs)
        return SolidState(0.0, u, v, a, modes)

    def step(self, st: SolidState, dt, load_t, load_next) -> SolidState:
        """Advance one step; load_t, load_next are R(t), R(t + dt) (free dofs)."""
        factor, rhs = self.prepare(st, dt, load_t, load_next)
        return self.finish(st, dt, factor.solve(rhs))

    def prepare(self, st: SolidState, dt, load_t, load_next):
        """(factor of K^, right-hand side) of the equation for du_tau at t + tau."""
        s, th = self.s, self.theta
        tau = th * dt
        mu = s.damping
        c_m = 6.0 / tau**2 + 3.0 * mu / tau  # K^ = K_T + c_m M, since C = mu M
        k_band, f_int = s.tangent_band_and_force(s.asm.expand(st.u), st.modes)
        self._r_tau = load_t + th * (load_next - load_t)
        self._out_of_balance = self._r_tau - f_int  # a new array: f_int is a work array
        rhs = self._out_of_balance + band_matvec(
            s.mass_band, 6.0 / tau * st.v + 2.0 * st.a + mu * (2.0 * st.v + 0.5 * tau * st.a)
        )
        self._c_m = c_m
        return self._factor(k_band, c_m), rhs

    def known_increment(self, st: SolidState, dt):
        """The part of du over the step that does not depend on du_tau:
        du = du_tau / theta^3 + dt v (1 - 1/theta^2) + dt^2/2 a (1 - 1/theta)."""
        th = self.theta
        return dt * st.v * (1 - 1 / th**2) + 0.5 * dt**2 * st.a * (1 - 1 / th)

    def finish(self, st: SolidState, dt, du_tau) -> SolidState:
        """The state at t + dt from du_tau (after optional equilibrium iterations)."""
        s, th = self.s, self.theta
        if self.iterations:
            du_tau = self._equilibrate(
                st, du_tau, self._r_tau, self._out_of_balance, th * dt, self._c_m
            )
        u, v, a, du = wilson_update(st.u, st.v, st.a, du_tau, dt, th)
        # the modes follow the displacement reached at t + dt (massless, linear in du)
        modes = st.modes.copy()
        if self.iterations:  # the recovery data must again be that of the state at t
            s.tangent_band_and_force(s.asm.expand(st.u), modes)
        s.update_modes(s.asm.expand(du), modes)
        return SolidState(st.t + dt, u, v, a, modes)

    def _factor(self, k_band, c_m):
        """K^ = K_T + c_m M is SPD unless the body buckles within a large step: banded
        Cholesky, with SuperLU on the CSR form as the fallback."""
        s = self.s
        try:
            return BandedCholesky(k_band, c_m, s.mass_band)
        except np.linalg.LinAlgError:
            return factorize(s, s.asm.matrix_data(s.kc) + c_m * s.mass_data)

    def _equilibrate(self, st, du_tau, r_tau, out_of_balance, tau, c_m):
        """Newton iterations on the equilibrium at t + tau."""
        s, mu = self.s, self.s.damping
        modes = st.modes.copy()
        s.update_modes(s.asm.expand(du_tau), modes)
        scale = max(np.linalg.norm(out_of_balance), 1e-300)
        for _ in range(self.iterations):
            a_tau = 6.0 / tau**2 * du_tau - 6.0 / tau * st.v - 2.0 * st.a
            v_tau = 3.0 / tau * du_tau - 2.0 * st.v - 0.5 * tau * st.a
            k_band, f_it = s.tangent_band_and_force(s.asm.expand(st.u + du_tau), modes)
            res = r_tau - f_it - band_matvec(s.mass_band, a_tau + mu * v_tau)
            if np.linalg.norm(res) <= self.tol * scale:
                break
            corr = self._factor(k_band, c_m).solve(res)
            s.update_modes(s.asm.expand(corr), modes)
            du_tau = du_tau + corr
        return du_tau


@njit(cache=True)
def wilson_update(u, v, a, du_tau, dt, theta):
    """State at t + dt from the increment du_tau at t + tau (docs/method.md section 3):
    da = ((6/tau^2) du_tau - (6/tau) v - 3 a) / theta, dv = dt a + dt/2 da,
    du = dt v + dt^2/2 a + dt^2/6 da. Returns (u, v, a, du) at t + dt."""
    tau = theta * dt
    n = u.shape[0]
    u1, v1, a1, du = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        da = (6.0 / tau**2 * du_tau[i] - 6.0 / tau * v[i] - 3.0 * a[i]) / theta
        du[i] = dt * v[i] + 0.5 * dt * dt * a[i] + dt * dt / 6.0 * da
        u1[i] = u[i] + du[i]
        v1[i] = v[i] + dt * a[i] + 0.5 * dt * da
        a1[i] = a[i] + da
    return u1, v1, a1, du


def static_solve(structure: Structure, load, steps=1, tol=1e-8, max_iter=30):
    """Load stepping with full Newton: f_int(u) = lambda R for lambda = 1/steps ... 1.

    Returns (u free vector, modes). Raises RuntimeError if Newton does not converge.
    """
    s = structure
    u = np.zeros(s.n_free)
    modes = s.new_modes()
    for k in range(1, steps + 1):
        target = load * (k / steps)
        for it in range(max_iter):
            k_data, f_int = s.tangent_and_force(s.asm.expand(u), modes)
            res = target - f_int
            if np.linalg.norm(res) <= tol * np.linalg.norm(target) and it > 0:
                break
            du = factorize(s, k_data).solve(res)
            s.update_modes(s.asm.expand(du), modes)
            u = u + du
        else:
            raise RuntimeError(f"static Newton did not converge in load step {k}/{steps}")
    return u, modes
