"""Invader detection against a solid boundary (docs/method.md section 4)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sphfem.coupling.contact import find_invaders
from sphfem.coupling.step import indices_of, still_at
from sphfem.geometry import points_near
from sphfem.solid.mesh import plate_mesh
from tests.conftest import distances_to_segments

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def baffle_boundary(angle=0.0, n_along=50, n_through=4):
    direction = (np.sin(-angle), np.cos(angle))
    mesh = plate_mesh((0.15, 0.0), 0.08, 0.003, n_along, n_through, direction)
    return mesh


@given(seed=st.integers(0, 2**31 - 1), angle=st.floats(-1.0, 1.0))
@settings(max_examples=30, deadline=None)
def test_invaders_are_exactly_the_points_inside_the_plate(seed, angle):
    """Random points near a (rotated) baffle: inside iff its plate coordinates lie within
    the rectangle; invasion O reaches the surface; eta and the normal describe it."""
    mesh = baffle_boundary(angle)
    rng = np.random.default_rng(seed)
    s = rng.uniform(0.001, 0.079, 400)
    r = rng.uniform(-0.0014, 0.0014, 400) * np.where(rng.random(400) < 0.5, 1, 3)
    pts = np.array([0.15, 0.0]) + s[:, None] * mesh.axis + r[:, None] * mesh.normal
    inside = np.abs(r) < 0.0015
    part, seg, eta, normal, inv = find_invaders(pts, mesh.nodes, mesh.boundary, 0.002)
    assert set(part.tolist()) == set(np.nonzero(inside)[0].tolist())
    # O brings the particle onto the segment, at parameter eta, against the outward normal
    surface = pts[part] + inv
    a, b = mesh.nodes[mesh.boundary[seg, 0]], mesh.nodes[mesh.boundary[seg, 1]]
    assert np.allclose(surface, a + eta[:, None] * (b - a), atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", inv, normal) > 0)  # O points outward
    # depth |O| is the distance to the nearest face (faces along the plate here)
    depth = np.minimum(0.0015 - np.abs(r[part]), np.minimum(s[part], 0.08 - s[part]))
    assert np.allclose(np.linalg.norm(inv, axis=1), depth, atol=1e-12)


@given(seed=st.integers(0, 2**31 - 1), angle=st.floats(-1.0, 1.0))
@settings(max_examples=30, deadline=None)
def test_clearance_is_the_distance_to_the_boundary_capped_at_the_radius(seed, angle):
    """The clearance the search reports (the later contact passes search only the
    particles whose clearance the solid's motion can close) against the distance to the
    nearest boundary segment by brute force over all segments: equal where it is below
    the radius, the radius (a lower bound) beyond, 0 inside."""
    mesh = baffle_boundary(angle)
    rng = np.random.default_rng(seed)
    s = rng.uniform(-0.004, 0.084, 400)
    r = rng.uniform(-0.005, 0.005, 400)
    pts = np.array([0.15, 0.0]) + s[:, None] * mesh.axis + r[:, None] * mesh.normal
    radius = 0.002
    clearance = np.full(len(pts), np.nan)
    part, *_ = find_invaders(pts, mesh.nodes, mesh.boundary, radius, None, 0.0, clearance)
    seg = np.hstack([mesh.nodes[mesh.boundary[:, 0]], mesh.nodes[mesh.boundary[:, 1]]])
    dist = distances_to_segments(pts, seg).min(axis=1)
    inside = np.zeros(len(pts), dtype=bool)
    inside[part] = True
    np.testing.assert_array_equal(clearance[inside], 0.0)
    np.testing.assert_allclose(clearance[~inside], np.minimum(dist[~inside], radius), atol=1e-15)


@given(seed=st.integers(0, 2**31 - 1), reach=st.floats(0.0, 0.5))
@settings(max_examples=30, deadline=None)
def test_points_near_are_those_in_the_grown_bounding_box(seed, reach):
    """The compiled one-pass scan against NumPy's box test, points on the box's edges
    included (they count as inside)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(int(rng.integers(1, 20)), 2))
    pos = rng.uniform(-3.0, 3.0, size=(500, 2))
    lo, hi = x.min(axis=0) - reach, x.max(axis=0) + reach
    pos[:4] = [lo, hi, [lo[0], hi[1]], [hi[0], lo[1]]]
    expected = np.nonzero(np.all((pos >= lo) & (pos <= hi), axis=1))[0]
    np.testing.assert_array_equal(points_near(pos, x, reach), expected)
    assert set(range(4)) <= set(expected.tolist())


def test_no_invaders_far_from_the_solid_and_none_on_its_surface():
    mesh = baffle_boundary()
    far = np.array([[0.05, 0.05], [0.25, 0.01], [0.15, 0.2]])
    on_surface = mesh.nodes[mesh.boundary[:, 0]]
    part, *_ = find_invaders(np.vstack([far, on_surface]), mesh.nodes, mesh.boundary, 0.002)
    assert len(part) == 0


def test_with_a_gap_the_points_outside_within_it_invade_along_the_outward_direction():
    """A unit square, gap 0.5: a point 0.3 off a face is found with that face's normal
    and invasion (0.3 inward), a point 0.4 off a corner diagonally with the radial
    direction as its normal, and a point 0.6 off is not found; with no gap neither
    outside point is."""
    x = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    diag = 0.4 / np.sqrt(2.0)
    pos = np.array([[0.5, 1.3], [1.0 + diag, 1.0 + diag], [0.5, 1.6], [0.5, 0.5]])
    part, _, _, normal, invasion = find_invaders(pos, x, seg, 1.0, None, 0.5)
    assert part.tolist() == [0, 1, 3]
    assert np.allclose(normal[0], [0.0, 1.0]) and np.allclose(invasion[0], [0.0, -0.3])
    assert np.allclose(normal[1], [np.sqrt(0.5), np.sqrt(0.5)])
    assert np.allclose(invasion[1], [-diag, -diag])
    assert find_invaders(pos, x, seg, 1.0)[0].tolist() == [3]


def _baffle_factor(young, dt):
    from sphfem.solid.assembly import BandedCholesky
    from sphfem.solid.model import Material, Structure

    mesh = baffle_boundary()
    s = Structure(mesh, Material(young, 0.3, 7850.0), mesh.edge_nodes("start"))
    k_band, _ = s.tangent_band_and_force(np.zeros(s.asm.n_dof), s.new_modes())
    tau = 1.42 * dt
    return mesh, s, BandedCholesky(k_band + 6.0 / tau**2 * s.mass_band)


def test_contact_solve_puts_invaders_on_the_surface_and_conserves_momentum():
    """Three particles pushed into the baffle's side: after the solve each lies on the
    moved surface (the constraint), and the contact forces on particles and nodes
    sum to zero (momentum)."""
    from sphfem.coupling.solve import contact_solve

    dt = 1e-4
    mesh, s, factor = _baffle_factor(1.0e7, dt)
    side = np.array([0.15 + 0.0015 - 2e-5, 0.0])  # 20 um inside the +x face
    pts = side + np.array([[0, 0.03], [0, 0.05], [0, 0.07]])
    part, seg, eta, normal, inv = find_invaders(pts, mesh.nodes, mesh.boundary, 0.002)
    assert len(part) == 3 and np.allclose(normal, [1.0, 0.0])
    mass = np.full(3, 1000.0 * 0.0015**2)
    res = contact_solve(
        factor, np.zeros(s.n_free), s.asm.free_index, mesh.boundary[seg], eta, normal, inv, mass, dt
    )
    assert np.all(res.active) and np.all(res.kappa < 0)
    u = s.asm.expand(res.du_structure).reshape(-1, 2)
    f_nodes, s_nodes = mesh.boundary[seg, 0], mesh.boundary[seg, 1]
    surface_move = (1 - eta)[:, None] * u[f_nodes] + eta[:, None] * u[s_nodes]
    gap = np.einsum("ij,ij->i", normal, res.du_particles - inv - surface_move)
    assert np.abs(gap).max() < 1e-12 * np.abs(inv).max() + 1e-18
    # forces: on particles d_p du_p; on the structure K^ dU (its right-hand side was 0)
    d_p = 2 * mass / dt**2
    f_particles = (d_p[:, None] * res.du_particles).sum(axis=0)
    k_du = s.asm.expand(factor_matvec(s, dt, res.du_structure)).reshape(-1, 2)
    f_structure = k_du[np.setdiff1d(np.arange(len(mesh.nodes)), mesh.edge_nodes("start"))].sum(0)
    assert np.allclose(f_particles + f_structure, 0.0, atol=1e-9 * np.abs(f_particles).max())
    assert f_particles[0] > 0 and f_structure[0] < 0  # the baffle is pushed to -x


def factor_matvec(s, dt, du):
    """K^ du with K^ = K_T(0) + 6/tau^2 M, in free dofs (for the momentum check)."""
    k_data, _ = s.tangent_and_force(np.zeros(s.asm.n_dof), s.new_modes())
    tau = 1.42 * dt
    return (s.asm.matrix(k_data) + 6.0 / tau**2 * s.mass_matrix()) @ du


def test_a_rigid_solid_moves_the_particle_back_by_its_invasion():
    """E = 1e14 Pa: the structure hardly moves; the particle is pushed out by O."""
    from sphfem.coupling.solve import contact_solve

    dt = 1e-4
    mesh, s, factor = _baffle_factor(1.0e14, dt)
    pts = np.array([[0.15 - 0.0015 + 3e-5, 0.04]])
    part, seg, eta, normal, inv = find_invaders(pts, mesh.nodes, mesh.boundary, 0.002)
    res = contact_solve(
        factor,
        np.zeros(s.n_free),
        s.asm.free_index,
        mesh.boundary[seg],
        eta,
        normal,
        inv,
        np.array([2.25e-3]),
        dt,
    )
    # the baffle still bends by P a^3 / 3D ~ 1e-9 m under the contact force: 1e-4 of O
    assert np.allclose(res.du_particles, inv, rtol=1e-3)
    assert np.abs(res.du_structure).max() < 1e-3 * np.abs(inv).max()


def test_a_pulling_constraint_is_released():
    """A particle inside, but the structure's own motion (its right-hand side) carries the
    surface away faster than the invasion: the contact would pull, so it is released."""
    from sphfem.coupling.solve import contact_solve

    dt = 1e-4
    mesh, s, factor = _baffle_factor(1.0e7, dt)
    pts = np.array([[0.15 + 0.0015 - 1e-6, 0.07]])
    part, seg, eta, normal, inv = find_invaders(pts, mesh.nodes, mesh.boundary, 0.002)
    # a load pulling the baffle towards -x, away from the particle, strongly
    rhs = s.body_force(-1e4, 0.0) * (6.0 / (1.42 * dt) ** 2) * 1e-6
    res = contact_solve(
        factor, rhs, s.asm.free_index, mesh.boundary[seg], eta, normal, inv, np.array([2.25e-3]), dt
    )
    assert not res.active[0] and res.kappa[0] == 0.0
    assert np.allclose(res.du_particles, 0.0)


def test_contact_between_a_particle_and_a_free_plate_conserves_momentum():
    """No supports, no gravity: a particle has moved 20 um into a free-floating plate at
    rest. Step 1: the contact solve with the coupled step's scalings (the solid takes half
    the 2m/dt^2 force, ramped in over the step: theta/2 at t + tau; its motion is
    du_tau / theta^3), the particle's velocity corrected by du_p / dt, the plate advanced
    by Wilson. Step 2: no invader, the plate carries the contact load at t down to zero.
    Then the total momentum is unchanged to round-off; the particle ended on the moved
    surface; and the test fails with other scalings."""
    from sphfem.coupling.solve import contact_solve
    from sphfem.solid.assembly import BandedCholesky
    from sphfem.solid.dynamics import SolidState, WilsonTheta, wilson_update
    from sphfem.solid.model import Material, Structure

    dt, theta = 2e-5, 1.42
    tau = theta * dt
    mesh = baffle_boundary()
    s = Structure(mesh, Material(1.0e7, 0.3, 7850.0), fixed_nodes=[])
    k_band, _ = s.tangent_band_and_force(np.zeros(s.asm.n_dof), s.new_modes())
    factor = BandedCholesky(k_band + 6.0 / tau**2 * s.mass_band)
    pts = np.array([[0.15 + 0.0015 - 2e-5, 0.05]])
    part, seg, eta, normal, inv = find_invaders(pts, mesh.nodes, mesh.boundary, 0.002)
    m_p = np.array([1000.0 * 0.0015**2])
    zero = np.zeros(s.n_free)
    res = contact_solve(
        factor,
        zero,
        s.asm.free_index,
        mesh.boundary[seg],
        eta,
        normal,
        inv,
        m_p,
        dt,
        force_scale=0.5 * theta,
        motion_scale=1 / theta**3,
        motion_offset=zero,
    )
    u, v, a, du = wilson_update(zero, zero, zero, res.du_structure, dt, theta)
    moved = du.reshape(-1, 2)[mesh.boundary[seg[0]]]
    surface = (1 - eta[0]) * moved[0] + eta[0] * moved[1]
    assert abs(normal[0] @ (res.du_particles[0] - inv[0] - surface)) < 1e-10 * 2e-5
    wt = WilsonTheta(s)
    st = wt.step(SolidState(dt, u, v, a, s.new_modes()), dt, 0.5 * res.structure_load, zero)
    m = s.mass_matrix()
    p_particle = m_p[0] * res.du_particles[0] / dt
    for d in range(2):
        ones = np.tile(np.eye(2)[d], len(mesh.nodes))
        assert abs(ones @ (m @ st.v) + p_particle[d]) < 1e-9 * abs(p_particle[0])


@pytest.mark.parametrize("gap", [0.0, 0.5])
def test_the_compiled_contact_passes_equal_the_reference_path(gap):
    """One coupled step of the baffle tank (dx = 4 mm, after 0.05 s of sloshing, with
    invaders) by the compiled frictionless passes and by the NumPy reference path: the
    same invaders, particle corrections, structural increment and contact load, to
    round-off (1e-12 of their size); without a gap (the paper's) and with half a spacing."""
    import copy

    import sphfem.coupling.step as step
    from sphfem import Simulation, load_case

    case = load_case(
        EXAMPLES / "headline_baffle.toml",
        {
            "end_time": 0.05,
            "resolution": {"spacing": 0.004},
            "output": {"snapshot_interval": 0},
            "coupling": {"method": "contact", "gap": gap},
        },
        # the baffle this comparison was made on: steel's density, consistent mass (the
        # example's light, lumped baffle is unstable with the gap at this spacing:
        # docs/soft_baffles.md)
        settings=["solids.0.material.density=7850", "solids.0.lumped_mass=false"],
    )
    sim = Simulation(case)
    sim.run()
    state, body = sim.state, sim.solids[0]
    kin = sim.motion.kinematics(state.t)
    fld, vel_n, rho_n, acc, drho, xsph = sim.fluid_rates(state, kin)
    dt = sim.time_step(vel_n, acc)
    moved = sim.integrate(state, acc, drho, xsph, dt, 0.0)
    results = []
    for compiled in (True, False):
        b, pos, vel = copy.deepcopy(body), moved.pos.copy(), moved.vel.copy()
        link = copy.deepcopy(sim.coupling.links[0])
        step.COMPILED_PASSES = compiled
        try:
            k = step.advance_coupled(
                b, sim.motion, kin, sim.motion.kinematics(state.t + dt), case.gravity, dt,
                pos, vel, moved.mass, case.h, gap=gap * case.resolution.spacing, link=link,
            )  # fmt: skip
        finally:
            step.COMPILED_PASSES = True
        results.append((k, pos, vel, b.state.u, link.contact_owed()))
    (k1, *a), (k2, *b) = results
    assert k1 == k2 > 0
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * np.abs(y).max())


def _crossed_segments(p, q, x, seg):
    """Boundary segments the step p -> q crosses, by solving p + t (q - p) = a + s (b - a)
    for t, s in [0, 1] (the reference for `tunnelled`'s orientation tests)."""
    out = []
    for k, (i, j) in enumerate(seg):
        a, b = x[i], x[j]
        m = np.column_stack([q - p, a - b])
        if abs(np.linalg.det(m)) < 1e-18:
            continue  # parallel: never the case for these random steps
        t, s = np.linalg.solve(m, a - p)
        if 0.0 <= t <= 1.0 and 0.0 <= s <= 1.0:
            out.append(k)
    return out


@given(seed=st.integers(0, 2**31 - 1), angle=st.floats(-1.0, 1.0), bend=st.floats(0.0, 0.3))
@settings(max_examples=20, deadline=None)
def test_tunnelled_steps_are_those_crossing_two_faces_that_share_no_node(seed, angle, bend):
    """Random steps, short and long, around a rotated and bent baffle: `tunnelled` (binned
    segments) flags exactly the steps that cross two boundary segments with no common node,
    by an independent intersection test over every segment."""
    from sphfem.coupling.contact import tunnelled

    mesh = baffle_boundary(angle, n_along=20, n_through=2)
    s_node = (mesh.nodes - np.array([0.15, 0.0])) @ mesh.axis
    x = mesh.nodes + (bend * s_node**2)[:, None] * mesh.normal  # a bent configuration
    rng = np.random.default_rng(seed)
    n = 300
    along = rng.uniform(-0.005, 0.085, n)
    across = rng.uniform(-0.004, 0.004, n)
    old = np.array([0.15, 0.0]) + along[:, None] * mesh.axis + across[:, None] * mesh.normal
    length = np.where(rng.random(n) < 0.5, 0.001, 0.01) * rng.random(n)
    phi = rng.uniform(0, 2 * np.pi, n)
    new = old + length[:, None] * np.column_stack([np.cos(phi), np.sin(phi)])
    got = tunnelled(old, new, x, mesh.boundary, 0.002)
    want = []
    for p, q in zip(old, new, strict=True):
        crossed = _crossed_segments(p, q, x, mesh.boundary)
        nodes = [set(mesh.boundary[k]) for k in crossed]
        want.append(any(not (a & b) for i, a in enumerate(nodes) for b in nodes[:i]))
    assert got.tolist() == want
    assert any(want)  # the draw includes steps through the plate
    some = np.nonzero(rng.random(n) < 0.5)[0]  # the same test on a subset, by index
    assert tunnelled(old, new, x, mesh.boundary, 0.002, some).tolist() == got[some].tolist()


def test_contact_passes_settle_where_the_latest_invaders_alone_would_cycle():
    """A step captured from the Antoci gate with a soft rubber (E = 4 MPa, dx = 2.5 mm, t =
    0.093 s; tests/data/cycling_contact_step.npz holds the compiled passes' inputs). There,
    constraining only each pass's latest invaders cycled: one group's contact pushed the
    gate into another particle, constraining that one let the first back in, and after
    the last pass a particle was left 2.1e-4 radius inside (the run stopped). With every
    particle found inside kept as a row (released where it would pull) the passes settle:
    by an independent search of the final configuration, none is left inside, and every
    contact force pushes the particle out."""
    from sphfem.coupling.passes import contact_passes, predicted_nodes

    d = np.load(Path(__file__).parent / "data" / "cycling_contact_step.npz")
    args = [d[k] for k in ("pos", "x_now", "faces", "du_free", "known", "free", "free_index")]
    args += [d["c"], d["mass"], float(d["dt"]), float(d["theta"]), float(d["radius"])]
    aim = float(d["margin"]) * float(d["radius"])  # captured without a gap: the hair
    args += [aim, float(d["tolerance"]), int(d["max_passes"]), 20]
    part, du_p, du_tau, load, inside = contact_passes(*args)
    assert len(inside) == 0
    moved = d["pos"].copy()
    moved[part] += du_p
    x_new = predicted_nodes(d["x_now"], d["free"], du_tau / float(d["theta"]) ** 3 + d["known"])
    _, _, _, _, left = find_invaders(moved, x_new, d["faces"], float(d["radius"]))
    assert np.all(np.linalg.norm(left, axis=1) <= float(d["tolerance"]) * float(d["radius"]))
    assert len(part) > 0
    # each correction points out of the solid: along the outward normal at its contact
    _, _, _, normal, _ = find_invaders(d["pos"][part], x_new, d["faces"], 2 * float(d["radius"]),
                                       np.ones(len(part), dtype=bool))  # fmt: skip
    assert np.all(np.einsum("ij,ij->i", du_p, normal) >= 0.0)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 200), st.integers(0, 60), st.integers(0, 2**32 - 1))
def test_the_last_contact_finds_its_particles_after_a_renumbering(n, n_wanted, seed):
    """Where each of the last step's contact particles is now (settle_last_contact), by
    identity, against a search of the identities one by one; an identity no longer there
    (a spilled particle) is -1."""
    rng = np.random.default_rng(seed)
    ids = rng.permutation(3 * n + 1)[:n]  # distinct, with gaps (particles removed)
    wanted = rng.integers(0, 3 * n + 5, n_wanted)
    listed = ids.tolist()
    expected = [listed.index(w) if w in listed else -1 for w in wanted.tolist()]
    assert indices_of(ids, wanted).tolist() == expected


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 200), st.integers(0, 60), st.integers(0, 2**32 - 1), st.booleans())
def test_the_last_contact_is_taken_at_its_old_indices_only_where_they_still_hold_it(
    n, n_wanted, seed, renumbered
):
    """settle_last_contact's short cut: the last step's contact particles at their
    indices of then, which must agree with the search by identity (indices_of) whenever
    still_at accepts them, after a renumbering (a permutation, a particle spilled) or
    without one."""
    rng = np.random.default_rng(seed)
    ids = rng.permutation(3 * n + 1)[:n]
    at = rng.integers(0, n, n_wanted)  # the last contact's particles, by index
    wanted = ids[at]
    if renumbered:
        ids = rng.permutation(ids)[: n - int(rng.integers(0, 2))]
    found = indices_of(ids, wanted)
    assert still_at(ids, wanted, at) == bool(np.array_equal(found, at))
    if not renumbered:
        assert still_at(ids, wanted, at)
