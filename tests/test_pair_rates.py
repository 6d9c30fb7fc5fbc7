"""The compiled pair sums (sphfem.fluid.equations.pair_rates) against the equations of
docs/method.md section 2 summed over every pair of the field by brute force: continuity
(with delta-SPH), momentum with Monaghan's viscosity, XSPH, div r and the particle
shifting, for both kernels, on a disordered tank with walls, corners and a clump denser
than one batch of pairs (equations.BATCH), and with a solid that cuts pairs; and the
same rates, bit for bit, with any thread count."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sphfem import Simulation
from sphfem.fluid.equations import BATCH, PAIR_RELAX, SHIFT_CAP, SURFACE_DIV_R, band_groups
from sphfem.fluid.kernel import KERNELS, SUPPORT, kernel_gradients, kernel_values
from tests.conftest import tank_case


def brute_force_rates(fld, prm, blocked=None):
    """(acc, drho, xsph, divr, shift) of the fluid particles (original order) by the
    formulas in equations.py's docstring, over all pairs of the field (fluid and ghosts)
    closer than 2h; `blocked(k)` says which of particle k's pairs a solid cuts (a mask
    over the field); div r and the shift only with shifting (2 and 0 without)."""
    pos, vel, rho, pres, mass, sound, dyn = (
        fld.pos, fld.vel, fld.rho, fld.pres, fld.mass, fld.sound, fld.dyn
    )  # fmt: skip
    h, kind = prm.h, prm.kernel
    n = fld.n_fluid
    acc, drho, xsph, divr = np.zeros((n, 2)), np.zeros(n), np.zeros((n, 2)), np.zeros(n)
    shift = np.zeros((n, 2))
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
        if prm.shift_coef > 0:
            shift[i] = brute_force_shift(fld, prm, k, j, d, r, f, w, divr[i])
    return acc, drho, xsph, divr, shift


def brute_force_shift(fld, prm, k, j, d, r, f, w, divr_i):
    """Particle k's shift by equations.py's docstring, from its neighbours j (r_ij = d,
    |r_ij| = r, grad_i W = f r_ij, W = w) and its div r."""
    v_bar = 2.0 * fld.mass[j] / (fld.rho[k] + fld.rho[j])
    grad_c = (v_bar * f) @ d
    shift = -prm.shift_coef * ((v_bar * f * (1.0 + prm.shift_r * (w / prm.w_dx) ** 4)) @ d)
    was_cut = fld.divr_prev[j] < SURFACE_DIV_R
    normal = -grad_c if divr_i < SURFACE_DIV_R else -(was_cut * w) @ d
    if np.linalg.norm(normal) > 0:  # the normal part removed
        unit = normal / np.linalg.norm(normal)
        shift -= (shift @ unit) * unit
    close = r < prm.pair_distance
    lack = (prm.pair_distance - r[close]) / r[close] * fld.mass[j][close]
    shift += PAIR_RELAX * (lack / (fld.mass[k] + fld.mass[j][close])) @ d[close]
    size = np.linalg.norm(shift)
    return shift * min(1.0, SHIFT_CAP * prm.h / size) if size > 0 else shift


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
    got = (rates.acc, rates.drho, rates.xsph, rates.divr, rates.shift)
    for name, g, want in zip(("acc", "drho", "xsph", "divr", "shift"), got, ref, strict=True):
        assert np.abs(g - want).max() <= 1e-11 * np.abs(want).max(), name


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
    if scheme:
        # with the last step's div r, so that particles next to a cut one take the normal
        # towards it; the clump's pairs closer than the pair distance are pushed apart
        fld = sim.scheme.field(pos, vel, rho, mass, body=(0.0, -9.81), divr=rates.divr)
        ref = brute_force_rates(fld, prm)
        assert np.any(fld.divr_prev < SURFACE_DIV_R) and np.any(ref[4] != 0)
        assert_same(sim.scheme.rates(fld), ref)


THREADS_SCRIPT = """
import numba, numpy as np
from sphfem import Simulation
from tests.conftest import tank_case
from tests.test_pair_rates import BATCH, disordered_field
sim = Simulation(tank_case(scheme={"delta_sph": 0.1, "shifting": "delta_plus"}))
pos, vel, rho, mass = disordered_field(sim, np.random.default_rng(9), clump=BATCH)
fld = sim.scheme.field(pos, vel, rho, mass, body=(0.0, -9.81))
numba.set_num_threads(1)
one = sim.scheme.rates(fld)
numba.set_num_threads(2)
two = sim.scheme.rates(fld)
print(numba.get_num_threads(), all(np.array_equal(a, b) for a, b in zip(one, two)))
"""


def test_pair_rates_do_not_depend_on_the_thread_count():
    """Each particle's sums are added in the same order with any number of threads: 1
    and 2 threads give the same rates bit for bit (in a process of its own, as the
    suite's workers run one thread each)."""
    assert run_with_two_threads(THREADS_SCRIPT) == ["2", "True"]


def run_with_two_threads(script):
    """The words `script` prints, run in a Python process of its own with a Numba pool of
    two threads, from the repository's root."""
    env = os.environ | {"NUMBA_NUM_THREADS": "2"}
    root = Path(__file__).resolve().parents[1]
    run = subprocess.run([sys.executable, "-c", script], env=env, cwd=root,
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stderr
    return run.stdout.split()


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 12), st.integers(1, 8), st.integers(0, 2**32 - 1))
def test_the_threads_runs_of_bands_hold_about_as_many_particles(nx, ny, groups, seed):
    """band_groups splits each phase's bands (every other band of 4 columns) into runs of
    neighbours that cover them all once, in order, each run within one band's particles
    of an equal share; the water filling a corner only (as in the dam break) included."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 5, nx * ny) * (rng.random(nx * ny) < rng.random())
    cell_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    for phase in (0, 1):
        runs = band_groups(cell_start, nx, ny, 4, phase, groups)
        bands = range(phase, (nx + 3) // 4, 2)
        assert runs[0] == 0 and runs[-1] == len(bands) and np.all(np.diff(runs) >= 0)
        weight = [sum(counts[cy * nx + 4 * b : cy * nx + min(4 * b + 4, nx)].sum()
                      for cy in range(ny)) for b in bands]  # fmt: skip
        share = sum(weight) / groups
        for g in range(groups):
            run = sum(weight[runs[g] : runs[g + 1]])
            assert run <= share + max(weight, default=0)
