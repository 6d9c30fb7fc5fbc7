"""The structural solver against beam and plate theory (analytic_checks.txt).

The paper's baffle: 3 mm x 80 mm, 4 x 50 elements, plane strain (D = E t^3 / 12(1 - nu^2)).
"""

import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from sphfem.solid.dynamics import WilsonTheta, static_solve
from sphfem.solid.mesh import plate_mesh
from sphfem.solid.model import Material, Structure

DATA = Path(__file__).parent / "data"
L, T = 0.08, 0.003
E, NU, RHO = 1.0e9, 0.3, 7850.0
D = E * T**3 / (12 * (1 - NU**2))


def baffle(young=E, n_along=50, n_through=4, damping=0.0):
    mesh = plate_mesh((0.15, 0.0), L, T, n_along, n_through)  # vertical, clamped at its base
    s = Structure(mesh, Material(young, NU, RHO), mesh.edge_nodes("start"), damping=damping)
    return mesh, s


def tip_load(mesh, s, p):
    """Transverse (x) load p per unit width on the tip edge, consistently distributed."""
    nodes = mesh.edge_nodes("end")
    w = np.full(len(nodes), 1.0)
    w[0] = w[-1] = 0.5
    w /= w.sum()
    return sum(s.nodal_force(n, p * wi, 0.0) for n, wi in zip(nodes, w, strict=True))


def tip_displacement(mesh, s, u):
    full = s.asm.expand(u)
    n = mesh.node_at(mesh.n_along, mesh.n_through // 2)
    return full[2 * n], full[2 * n + 1]


def elastica_table():
    rows = {}
    for line in (DATA / "analytic_checks.txt").read_text().splitlines():
        if line.startswith("point"):
            v = dict(re.findall(r"([\w/]+)=\s*([-\d.]+)", line.split("(")[0]))

            rows[float(v["alpha"])] = (float(v["v/L"]), float(v["u/L"]))
    return rows


def test_cantilever_tip_load_matches_beam_theory():
    mesh, s = baffle()
    p = 1e-3 * 3 * D / L**2  # tip deflection 0.1 % of L: linear regime
    u, _ = static_solve(s, tip_load(mesh, s, p))
    ux, _ = tip_displacement(mesh, s, u)
    theory = p * L**3 / (3 * D)
    print(f"tip load: {ux:.6e} vs {theory:.6e}, error {100 * (ux / theory - 1):.2f} %")
    assert abs(ux / theory - 1) < 0.02


def test_the_plain_quadrilateral_locks_in_bending_by_the_expected_amount():
    """The baffle at 4 x 50 under a small tip load: the plain bilinear quadrilateral
    (`element = "q4"`, the paper's likely element) gives 0.895 of Timoshenko's
    deflection (shear coefficient 5/6), the one with incompatible modes 0.997 (the
    figures of the reference's method notes, each held to 0.002; measured 0.8950 and
    0.9967): the plain element locks, the default does not."""
    p = 1e-3 * 3 * D / L**2
    shear = E / (2 * (1 + NU)) * 5 / 6 * T
    timoshenko = p * L**3 / (3 * D) + p * L / shear
    for element, expected in (("q4", 0.895), ("q4i", 0.997)):
        mesh = plate_mesh((0.15, 0.0), L, T, 50, 4)
        s = Structure(mesh, Material(E, NU, RHO), mesh.edge_nodes("start"), element=element)
        u, _ = static_solve(s, tip_load(mesh, s, p))
        ux, _ = tip_displacement(mesh, s, u)
        print(f"{element}: {ux / timoshenko:.4f} of Timoshenko's deflection")
        assert abs(ux / timoshenko - expected) < 0.002


def test_cantilever_uniform_load_matches_beam_theory():
    mesh, s = baffle()
    q = 1e-3 * 8 * D / L**3
    # the first n_along boundary segments are the face r = -t/2, here x = 0.15 + t/2:
    # a pressure there pushes the baffle towards -x
    face = np.arange(mesh.n_along)
    assert np.allclose(s.mesh.boundary_normals()[face], [1.0, 0.0])
    u, _ = static_solve(s, s.pressure_load(q, segments=face))
    ux, _ = tip_displacement(mesh, s, u)
    theory = -q * L**4 / (8 * D)

    print(f"uniform load: {ux:.6e} vs {theory:.6e}, error {100 * (ux / theory - 1):.2f} %")
    assert abs(ux / theory - 1) < 0.02


@pytest.mark.parametrize("alpha", [1.0, 2.0, 5.0])
def test_large_deflection_cantilever_matches_the_elastica(alpha):
    """Tip load of fixed direction, P L^2 / EI = alpha: both tip displacement components
    within 2 % of the elastica (inextensible Euler-Bernoulli, computed by shooting)."""
    mesh, s = baffle()
    v_ref, u_ref = elastica_table()[alpha]
    p = alpha * D / L**2
    u, _ = static_solve(s, tip_load(mesh, s, p), steps=int(4 * alpha))
    ux, uy = tip_displacement(mesh, s, u)
    v, shortening = ux / L, -uy / L
    print(f"alpha={alpha}: v/L {v:.5f} (elastica {v_ref}), u/L {shortening:.5f} ({u_ref})")
    assert abs(v / v_ref - 1) < 0.02
    assert abs(shortening / u_ref - 1) < 0.02


def first_mode(s):
    """(f1 [Hz], mode shape phi1 normalised by phi^T M phi = 1, M)."""
    k_data, _ = s.tangent_and_force(np.zeros(s.asm.n_dof), s.new_modes())
    k = s.asm.matrix(k_data).toarray()
    m = s.mass_matrix().toarray()
    w2, phi = scipy.linalg.eigh(k, m, subset_by_index=[0, 0])
    return np.sqrt(w2[0]) / (2 * np.pi), phi[:, 0], m


def first_frequency(s):
    return first_mode(s)[0]


def test_first_dry_frequency_matches_beam_theory():
    _, s = baffle()
    f1 = first_frequency(s)
    theory = 1.87510**2 / (2 * np.pi * L**2) * np.sqrt(D / (RHO * T))
    # analytic_checks.txt: f1 = 0.07938 sqrt(E / rho)
    assert abs(theory / (0.07938 * np.sqrt(E / RHO)) - 1) < 1e-3
    print(f"f1 = {f1:.3f} Hz, beam theory {theory:.3f} Hz, error {100 * (f1 / theory - 1):.2f} %")
    assert abs(f1 / theory - 1) < 0.02


def wilson_sdof_spectrum(omega_dt, theta=1.42):
    """Amplitude decay per cycle and period elongation of Wilson-theta for an undamped
    oscillator, from the textbook (non-incremental) form of the scheme (Bathe, Table 9.3)."""
    w = 1.0
    dt = omega_dt
    tau = theta * dt
    a0, a2 = 6 / tau**2, 6 / tau
    kh = w * w + a0
    amp = np.zeros((3, 3))
    for col in range(3):
        u, v, a = np.eye(3)[col]
        u_tau = (a0 * u + a2 * v + 2 * a) / kh  # R = 0
        a1 = a0 / theta * (u_tau - u) - a2 / theta * v + (1 - 3 / theta) * a
        v1 = v + dt / 2 * (a1 + a)
        u1 = u + dt * v + dt**2 / 6 * (a1 + 2 * a)
        amp[:, col] = (u1, v1, a1)
    lam = np.linalg.eigvals(amp)
    lam = lam[np.argmax(np.abs(lam.imag))]
    phase = abs(np.angle(lam))
    steps_per_cycle = 2 * np.pi / phase
    decay = 1 - np.abs(lam) ** steps_per_cycle
    elongation = omega_dt * steps_per_cycle / (2 * np.pi) - 1  # T_numerical / T - 1

    return decay, elongation


def free_vibration(damping, steps_per_period, steps, young=1.0e8):
    """Release the baffle from its static tip-load shape; return (f1, dt, q1(t)) with
    q1 = phi1^T M u the first mode's coordinate (which separates it from the others)."""
    mesh, s = baffle(young=young, damping=damping)
    f1, phi1, mass = first_mode(s)
    dt = 1 / f1 / steps_per_period
    p = 1e-4 * 3 * young * T**3 / (12 * (1 - NU**2)) / L**2
    u0, _ = static_solve(s, tip_load(mesh, s, p))
    wt = WilsonTheta(s)
    st = wt.initial_state(np.zeros(s.n_free), u0=u0)
    zero = np.zeros(s.n_free)
    q = [phi1 @ mass @ st.u]
    for _ in range(steps):
        st = wt.step(st, dt, zero, zero)
        q.append(phi1 @ mass @ st.u)
    return f1, dt, np.array(q)


def test_wilson_theta_free_vibration_decay_and_elongation():
    """Release the baffle from its static tip-load shape with dt = T1 / 10.

    The first mode's period and its amplitude decay per cycle (modal coordinate
    q1 = phi1^T M u, which separates it from the higher modes) must match
    Wilson-theta's (theta = 1.42) for omega1 dt, from the scheme's amplification
    matrix, within 5 % of each (measured: 6.41 % vs 6.41 %, 9.04 % vs 8.98 % at dt = T1/10).
    """
    f1, dt, x = free_vibration(damping=0.0, steps_per_period=10, steps=120)
    t = np.arange(len(x)) * dt
    sgn = np.signbit(x)
    k = np.nonzero(sgn[:-1] != sgn[1:])[0]
    crossings = t[k] - x[k] * dt / (x[k + 1] - x[k])
    period = 2 * np.mean(np.diff(crossings[2:]))
    # amplitude per cycle from the peaks after the first cycles (higher modes damped out)
    peaks = [
        np.max(np.abs(x[(t >= crossings[i]) & (t < crossings[i + 1])]))
        for i in range(2, len(crossings) - 1)
    ]
    ratio = np.exp(np.mean(np.diff(np.log(peaks))) * 2)  # per full cycle
    decay, elongation = wilson_sdof_spectrum(2 * np.pi * f1 * dt)
    print(
        f"period elongation {100 * (period * f1 - 1):.2f} % (theory {100 * elongation:.2f} %), "
        f"decay per cycle {100 * (1 - ratio):.2f} % (theory {100 * decay:.2f} %)"
    )
    assert abs((period * f1 - 1) - elongation) < 0.05 * elongation
    assert abs((1 - ratio) - decay) < 0.05 * decay


def test_clamped_plate_under_water_column_and_self_weight():
    """Fourey et al. 2017 plate without the water: 1 m x 0.05 m, clamped at both ends,
    E = 67.5 GPa, nu = 0.34, rho = 2700; pressure rho_f g H (H = 2 m) plus self weight.

    Thin-plate theory gives (rho_f g H + rho_s g h) L^4 / (384 D) = 6.8604e-5 m
    (analytic_checks.txt). The continuum model also shears: Timoshenko's correction
    q L^2 / (8 kappa G h), kappa = 5/6, adds 3.6 % at L/h = 20. The test holds the
    mid-span deflection within 2 % of the thin-plate value plus that correction, and
    reports its distance from the thin-plate value alone.
    """
    length, h, young, nu, rho_s, g = 1.0, 0.05, 67.5e9, 0.34, 2700.0, 9.81
    mesh = plate_mesh((0.0, 0.0), length, h, 50, 4, direction=(1.0, 0.0))
    fixed = np.concatenate([mesh.edge_nodes("start"), mesh.edge_nodes("end")])
    s = Structure(mesh, Material(young, nu, rho_s), fixed)
    top = np.nonzero(np.isclose(mesh.boundary_normals()[:, 1], 1.0))[0]
    assert len(top) == 50
    load = s.pressure_load(1000.0 * g * 2.0, segments=top) + s.body_force(0.0, -g)
    u, _ = static_solve(s, load)
    full = s.asm.expand(u)
    w = -full[2 * mesh.node_at(25, 2) + 1]
    q = 1000.0 * g * 2.0 + rho_s * g * h
    d = young * h**3 / (12 * (1 - nu**2))
    thin = q * length**4 / (384 * d)
    assert abs(thin - 6.8604e-5) < 1e-8
    shear = q * length**2 / (8 * (5 / 6) * young / (2 * (1 + nu)) * h)
    print(
        f"mid-span {w:.4e} m; thin plate {thin:.4e} ({100 * (w / thin - 1):.2f} %), "
        f"with shear {thin + shear:.4e} ({100 * (w / (thin + shear) - 1):.2f} %)"
    )
    assert abs(w / (thin + shear) - 1) < 0.02


def test_mesh_boundary_is_a_closed_counter_clockwise_ring_with_outward_normals():
    mesh = plate_mesh((0.15, 0.0), L, T, 50, 4)
    b = mesh.boundary
    assert np.array_equal(b[1:, 0], b[:-1, 1]) and b[-1, 1] == b[0, 0]  # closed chain
    x = mesh.nodes
    d = x[b[:, 1]] - x[b[:, 0]]
    assert np.isclose(np.linalg.norm(d, axis=1).sum(), 2 * (L + T))
    area = 0.5 * np.sum(x[b[:, 0], 0] * x[b[:, 1], 1] - x[b[:, 1], 0] * x[b[:, 0], 1])
    assert np.isclose(area, L * T)  # positive: counter-clockwise
    mid = 0.5 * (x[b[:, 0]] + x[b[:, 1]])
    centre = np.array([0.15, L / 2])
    n = mesh.boundary_normals()
    assert np.all(np.einsum("ij,ij->i", n, mid - centre) > 0)


@pytest.mark.parametrize("lumped", [False, True])
def test_mass_matrix_carries_the_plate_mass(lumped):
    mesh = plate_mesh((0.15, 0.0), L, T, 50, 4)
    s = Structure(mesh, Material(E, NU, RHO), fixed_nodes=[], lumped_mass=lumped)
    ones_x = np.tile([1.0, 0.0], len(mesh.nodes))
    assert np.isclose(ones_x @ (s.mass_matrix() @ ones_x), RHO * L * T)
    if lumped:
        m = s.mass_matrix()
        assert abs(m - s.mass_matrix().multiply(np.eye(s.n_free))).sum() == 0  # diagonal


def test_lumped_mass_first_frequency_close_to_beam_theory():
    mesh = plate_mesh((0.15, 0.0), L, T, 50, 4)
    s = Structure(mesh, Material(E, NU, RHO), mesh.edge_nodes("start"), lumped_mass=True)
    theory = 1.87510**2 / (2 * np.pi * L**2) * np.sqrt(D / (RHO * T))
    f1 = first_frequency(s)
    print(f"lumped: f1 = {f1:.3f} Hz vs {theory:.3f} Hz")
    assert abs(f1 / theory - 1) < 0.02


def test_mass_proportional_damping_gives_its_modal_damping_ratio():
    """C = mu M damps mode 1 with ratio zeta = mu / (2 omega1): the amplitude of q1
    decays as exp(-zeta omega1 t), on top of Wilson's own decay at the step used."""
    f1, dt, q = free_vibration(damping=2.0, steps_per_period=100, steps=600)
    w1 = 2 * np.pi * f1
    peaks = [np.max(np.abs(q[k * 100 : (k + 1) * 100])) for k in range(1, 6)]
    rate = -np.mean(np.diff(np.log(peaks))) * f1  # per second
    undamped_decay, _ = wilson_sdof_spectrum(w1 * dt)
    expected = 2.0 / 2 + (-np.log(1 - undamped_decay)) * f1  # zeta w1 = mu / 2
    print(f"decay rate {rate:.4f} 1/s, expected {expected:.4f} 1/s")
    assert abs(rate / expected - 1) < 0.03


@pytest.mark.parametrize("iterations", [0, 3])
def test_damped_dynamics_settles_on_the_elastica(iterations):
    """P L^2/EI = 2 ramped in over 5 T1 on a critically damped baffle (mu = 2 omega1),
    dt = T1/50, with and without Newton iterations at t + theta dt: the tip comes to
    rest on the elastica within 1 % (measured -0.08 % and -0.14 % in v/L, u/L).

    (The same load applied as a step at dt = T1/20 diverges without iterations and
    folds the baffle with them: Wilson-theta overshoots in its first steps, and the
    overshoot is large enough to leave the range where one linearised step holds.)
    """
    mesh, s = baffle(young=1.0e8)
    f1 = first_frequency(s)
    _, s = baffle(young=1.0e8, damping=2 * 2 * np.pi * f1)
    v_ref, u_ref = elastica_table()[2.0]
    load = tip_load(mesh, s, 2.0 * 1.0e8 * T**3 / (12 * (1 - NU**2)) / L**2)
    wt = WilsonTheta(s, iterations=iterations)
    st = wt.initial_state(np.zeros(s.n_free))
    dt = 1 / f1 / 50
    ramp = lambda t: min(t * f1 / 5, 1.0)  # noqa: E731
    for _ in range(500):
        st = wt.step(st, dt, load * ramp(st.t), load * ramp(st.t + dt))
    ux, uy = tip_displacement(mesh, s, st.u)
    print(f"settled: v/L {ux / L:.5f} ({v_ref}), u/L {-uy / L:.5f} ({u_ref})")
    assert abs(ux / L / v_ref - 1) < 0.01
    assert abs(-uy / L / u_ref - 1) < 0.01


@pytest.mark.parametrize("poisson", [0.4, 0.47])
def test_the_antoci_gate_bends_as_a_timoshenko_beam_near_incompressibility(poisson):
    """The Antoci gate's mesh (5 mm x 79 mm rubber, 32 x 2 elements; SPHinXsys's gate has
    nu = 0.47, near the volumetric locking of plane strain) under a small tip load:
    within 2 % of Timoshenko's plane-strain deflection PL^3/(3D) + PL/(kappa G t),
    kappa = 5/6, and closer on 64 x 4 elements (the error falls with the mesh)."""
    length, thick, young = 0.079, 0.005, 7.8e6
    d = young * thick**3 / (12 * (1 - poisson**2))
    shear = young / (2 * (1 + poisson))
    p = 1e-4 * 3 * d / length**2  # tip deflection 1e-4 of the length: linear
    theory = p * length**3 / (3 * d) + p * length / (5 / 6 * shear * thick)
    errors = []
    for n_along, n_through in ((32, 2), (64, 4)):
        mesh = plate_mesh((0.1025, 0.0815), length, thick, n_along, n_through, (0.0, -1.0))
        s = Structure(mesh, Material(young, poisson, 1100.0), mesh.edge_nodes("start"))
        u, _ = static_solve(s, tip_load(mesh, s, p))
        ux, _ = tip_displacement(mesh, s, u)
        errors.append(ux / theory - 1)
    print(f"nu = {poisson}: tip deflection errors {100 * errors[0]:.2f} %, {100 * errors[1]:.2f} %")
    assert abs(errors[0]) < 0.02
    assert abs(errors[1]) < abs(errors[0])
