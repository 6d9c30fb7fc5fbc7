"""The compiled pair sums (sphfem.fluid.equations.pair_rates) against the equations of
docs/method.md section 2 summed over every pair of the field by brute force: continuity
(with delta-SPH), momentum with Monaghan's viscosity, XSPH and div r, for both kernels,
on a disordered tank with walls, corners and a clump denser than one batch of
neighbours (equations.BATCH), and with a solid that cuts pairs."""

import numpy as np
import pytest

from sphfem import Simulation
from sphfem.fluid.equations import BATCH
from sphfem.fluid.kernel import KERNELS, SUPPORT, kernel_gradients, kernel_values
from tests.conftest import tank_case


def brute_force_rates(fld, prm, blocked=None):
    """(acc, drho, xsph, divr) of the fluid particles (original order) by the formulas in
    equations.py's docstring, over all pairs of the field (fluid and ghosts) closer
    than 2h; `blocked(k)` says which of particle k's pairs a solid cuts (a mask over the
    field); div r only with shifting (2 without)."""
    pos, vel, rho, pres, mass, sound, dyn = (
        fld.pos, fld.vel, fld.rho, fld.pres, fld.mass, fld.sound, fld.dyn
    )  # fmt: skip
    h, kind = prm.h, prm.kernel
    n = fld.n_fluid
    acc, drho, xsph, divr = np.zeros((n, 2)), np.zeros(n), np.zeros((n, 2)), np.zeros(n)
    for k in range(len(pos)):
        i = fld.order[k]
        if i >= n:
            continue
        d = pos[k] - pos  # r_ij
        r = np.hypot(d[:, 0], d[:, 1])
        near = (r > 0) & (r < SUPPORT * h)
        if blocked is not None:
            near &= ~blocked(k)
        d, r, j = d[near], r[near], np.nonzero(near)[0]
        grad = np.stack(kernel_gradients(d[:, 0].copy(), d[:, 1].copy(), h, kind), axis=1)
        f = np.einsum("ij,ij->i", grad, d) / (r * r)  # grad_i W = f r_ij
        w = kernel_values(r, h, kind)
        v = vel[k] - vel[j]  # v_ij
        vr = np.einsum("ij,ij->i", v, d)
        rho_bar = 0.5 * (rho[k] + rho[j])
        mu = h * np.minimum(vr, 0.0) / (r * r + prm.eta2h2)
        visc = (-prm.alpha * 0.5 * (sound[k] + sound[j]) * mu + prm.beta * mu * mu) / rho_bar
        coef = -mass[j] * (pres[k] / rho[k] ** 2 + pres[j] / rho[j] ** 2 + visc) * f
        acc[i] = coef @ d
        drho[i] = np.sum(mass[j] * vr * f)
        drho[i] += np.sum(prm.delta_coef * 2 * (dyn[j] - dyn[k]) * (-f) * mass[j] / rho[j])
        xsph[i] = prm.xsph * ((mass[j] / rho_bar * w) @ (vel[j] - vel[k]))
        divr[i] = -np.sum(mass[j] / rho[j] * f * r * r) if prm.shift_coef > 0 else 2.0
    return acc, drho, xsph, divr


def disordered_field(sim, rng, clump=0):
    """A field of the tank's particles moved by up to 0.3 dx, with random velocities and
    densities; `clump` particles more are packed into one spot (0.1 dx across)."""
    st, dx = sim.state, sim.case.resolution.spacing
    pos = st.pos + rng.uniform(-0.3, 0.3, st.pos.shape) * dx
    mass = st.mass
    if clump:
        spot = np.array([0.5 * sim.case.tank.length, 0.5 * pos[:, 1].max()])
        pos = np.concatenate([pos, spot + rng.uniform(-0.05, 0.05, (clump, 2)) * dx])
        mass = np.concatenate([mass, np.full(clump, mass[0])])
    vel = rng.normal(0.0, 0.3, pos.shape)
    rho = 1000.0 * (1.0 + rng.uniform(-0.01, 0.01, len(pos)))
    return pos, vel, rho, mass


def assert_same(rates, ref):
    for got, want in zip((rates.acc, rates.drho, rates.xsph, rates.divr), ref, strict=True):
        assert np.abs(got - want).max() <= 1e-11 * np.abs(want).max()


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2"])
@pytest.mark.parametrize("scheme", [{}, {"delta_sph": 0.1, "shifting": "delta_plus"}])
def test_pair_rates_equal_their_formulas(kernel, scheme):
    """Walls and corners (the mirror ghosts), a free surface, a clump of 2 BATCH
    particles whose members each have more neighbours than one batch holds."""
    case = tank_case(scheme={"kernel": kernel} | scheme)
    sim = Simulation(case)
    pos, vel, rho, mass = disordered_field(sim, np.random.default_rng(7), clump=2 * BATCH)
    fld = sim.scheme.field(pos, vel, rho, mass, body=(0.0, -9.81))
    rates = sim.scheme.rates(fld)
    prm = sim.scheme.pair_parameters
    assert prm.kernel == KERNELS[kernel] and (prm.delta_coef > 0) == bool(scheme)
    assert_same(rates, brute_force_rates(fld, prm))
    assert fld.n_ghost > 0  # the walls took part


def test_pair_rates_skip_the_pairs_a_solid_cuts():
    """A thin wall standing in the water: the sums leave out exactly the pairs whose line
    of sight crosses it, the brute force's segment test deciding."""
    case = tank_case()
    sim = Simulation(case)
    pos, vel, rho, mass = disordered_field(sim, np.random.default_rng(8))
    fld = sim.scheme.field(pos, vel, rho, mass)
    x = 0.5 * case.tank.length + 0.3 * case.resolution.spacing
    wall = np.array([[x, 0.0, x, 0.08]])  # from the floor up through the surface

    def blocked(k):
        (xi, yi), xj, yj = fld.pos[k], fld.pos[:, 0], fld.pos[:, 1]
        across = (xi - x) * (xj - x) < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            y = yi + (yj - yi) * (x - xi) / (xj - xi)  # where the line of sight meets x
        return across & (np.abs(y) <= 0.08 + 1e-12)  # the wall, or its image in the floor

    rates = sim.scheme.rates(fld, wall)
    ref = brute_force_rates(fld, sim.scheme.pair_parameters, blocked)
    assert_same(rates, ref)
    # the wall did cut pairs: without it the sums differ
    free = sim.scheme.rates(fld)
    assert np.abs(free.acc - rates.acc).max() > 1e-3 * np.abs(ref[0]).max()
