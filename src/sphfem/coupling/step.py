"""One coupled step of a solid and the fluid particles around it (docs/method.md section 4).

Given the fluid's predicted positions and half-step velocities at t + dt and a
solid at t: the solid's Wilson-theta system, the invaders of the predicted
positions, the contact solve, then the corrected particles and the solid at
t + dt. The contact impulses are equal and opposite (see solve.py).
"""

import numpy as np
from numba import njit

from sphfem.coupling.contact import find_invaders, tunnelled
from sphfem.coupling.passes import contact_passes
from sphfem.coupling.solve import contact_solve
from sphfem.geometry import points_near, segment_ends
from sphfem.solid.assembly import BandedCholesky

SURFACE_MARGIN = 1e-3
MAX_CONTACT_PASSES = 5
INSIDE_TOLERANCE = 1e-4
COMPILED_PASSES = True  # False: the NumPy reference path for frictionless contact too


def contact_aim(radius, gap):
    """How far outside the surface the contact puts an invader. Without a gap, a hair
    (SURFACE_MARGIN radius) outside: the constraint holds along the normal of the segment
    before it rotates, and the hair covers that second-order residue. With a gap, the gap
    itself: the residue then stays in the gap, outside the solid, and a hair would kick
    every resting particle off at hair / dt (the hydrostatic plate's column gained
    1.6 J/m that way, and with the gap alone none)."""
    return gap if gap > 0.0 else SURFACE_MARGIN * radius


def solid_segments(body):
    """The solid's boundary segments now, (n, 4) rows (ax, ay, bx, by)."""
    return segment_ends(body.positions(), body.mesh.boundary)


def advance_coupled(
    body, motion, kin_now, kin_next, gravity, dt, pos, vel, mass, radius, no_slip=False,
    near=None, acc=None, kick=None, gap=0.0, ids=None, *, link,
):  # fmt: skip
    """Advance `body` by dt in contact with particles (pos, vel corrected in place).
    Frictionless contact, or with `no_slip` an invader also leaves with the surface's
    tangential velocity. `near`: the particles in the solid's box grown by 2 radius
    (`particles_near`), if the caller has them; only those can touch it. With `acc`
    and `kick` (the leap-frog's v^{n+1/2} = v^{n-1/2} + kick a^n), the particles'
    velocity change also goes into acc as the force it is (see Simulation.couple).
    `gap`: the distance the contact holds particles off the solid's faces (0: on them).
    `ids`: the particles' identities (FluidState.ids), which follow them through
    renumbering; without them, indices are taken to stay the same from step to step.
    A particle is a point, but it stands for water half a spacing around it: held on
    the face, the face's layer of water sits half a spacing closer than the lattice
    the water starts on, the layer behind it is stretched into tension, and its
    particles pair up (the cubic spline's tensile instability); gap = dx/2 keeps the
    layer where it starts (docs/coupling.md).

    `link`: the contact's state for this solid between steps (coupling.methods.SolidLink),
    which gathers its impulse and carries its load to the next step.

    Returns the number of invaders. The body's ledger gathers the work of the contact
    and of the loads."""
    if near is None:
        near = particles_near(body, pos, 2.0 * radius)
    if body.structure.n_free == 0:
        return touch_rigid(body, link, dt, pos, vel, mass, radius, no_slip, near, acc, kick, gap)
    wilson = body.integrator
    # A particle's impulse m du_p/dt is half of its contact force (2m/dt^2) du_p times
    # dt. The solid takes that impulse as a hat-shaped load: rising over its step to half
    # the force at t + dt, falling to zero over the next step. The hat is continuous, as
    # Wilson-theta needs: its acceleration at t is in balance with the load at t, and a
    # jump in the state is what it cannot take. A velocity given to a mode with
    # omega dt >> 1 becomes a displacement of about 0.1 v dt whatever omega, and the
    # next step holds (omega dt)^2 / 4 times the jump's kinetic energy: the stiff
    # baffles gathered joules from micro-joules of work when the solid took the
    # difference below as a velocity jump (docs/soft_baffles.md).
    load_now = body.body_load(motion, kin_now, gravity)
    load_next = body.body_load(motion, kin_next, gravity)
    carried = link.contact_carried  # at t, falling to 0 at t + dt
    fluid = link.fluid_load  # the water's force through wall particles (if any), held
    factor, rhs = wilson.prepare(body.state, dt, load_now + fluid + carried, load_next + fluid)
    th = wilson.theta
    # Invaders are sought against the solid as it would be at t + dt: first without
    # contact (the surface may move into a particle that was outside at t), then as the
    # last solve moved it (contact elsewhere pushes it into other particles), until the
    # set of invaders stops changing. Each solve constrains the solid's motion relative
    # to the configuration its invaders were found in.
    known = wilson.known_increment(body.state, dt)
    # before the passes: a no-slip row matches the velocity the particle then has
    settled = settle_last_contact(link, dt, ids, vel, mass, acc, kick)
    faces = body.faces
    du_tau_free = factor.solve(rhs)
    # only particles near the solid can touch it: the searches below run on those
    x_now = body.positions()
    asm = body.structure.asm
    if COMPILED_PASSES and not no_slip and isinstance(factor, BandedCholesky):
        part, du_particles, du_structure, structure_load, inside = contact_passes(
            pos[near], x_now, faces, du_tau_free, known, asm.free, asm.free_index,
            factor.c, mass[near], dt, th, radius, contact_aim(radius, gap), INSIDE_TOLERANCE,
            MAX_CONTACT_PASSES, 20, gap,
        )  # fmt: skip
    else:
        part, du_particles, du_structure, structure_load, inside = reference_passes(
            body, factor, rhs, du_tau_free, known, x_now, faces, pos[near], vel[near],
            mass[near], dt, radius, no_slip, gap,
        )  # fmt: skip
    part = near[part]
    apply_corrections(pos, vel, acc, part, du_particles, dt, kick)
    link.last_contact_ids = part if ids is None else ids[part]
    link.last_contact_at = part  # where they are now, until the particles are renumbered
    link.last_contact_dv = du_particles / dt
    link.last_contact_dt = np.array([dt])
    u0 = body.state.u
    body.state = wilson.finish(body.state, dt, du_structure)
    # the last check saw the final configuration, unless equilibrium iterations moved it
    if wilson.iterations:
        link.left_inside = particles_inside(body, pos, radius, near)
    else:
        link.left_inside = near[inside]
    du = body.state.u - u0
    # work of loads linear over the step (trapezoid): the contact's from the carried load
    # at t to the new one at t + dt, half the 2m/dt^2 force (impulse F dt / 4 in this
    # step; the other F dt / 4 is owed by the next)
    new_load = 0.5 * structure_load
    body.work[0] += 0.5 * float((carried + new_load) @ du) + float(fluid @ du)
    body.work[1] += 0.5 * float((load_now + load_next) @ du)
    link.contact_carried = new_load
    # the impulse on the solid is minus the particles' (m du_p / dt each)
    link.impulse_window[:2] -= (mass[part] / dt) @ du_particles if len(part) else 0.0
    link.impulse_window[:2] -= settled
    link.impulse_window[:2] += link.fluid_force * dt
    link.impulse_window[2] += dt
    return len(part)


def settle_last_contact(link, dt, ids, vel, mass, acc, kick):
    """The last step's invaders were each given m du/dt_last; the solid takes half of that
    over the last step and, as the hat falls over this one, dt/dt_last of the other
    half. Where the steps differ (a step shortened to land on an output time, a CFL
    change), each of those particles is given back the difference, so that it has had
    what the solid took: -du/dt_last (1 - dt/dt_last) / 2, along its own contact
    correction. `ids`: the particles' identities now (None: the indices have not
    changed since the last step). Returns the momentum (x, y) given to them."""
    last_ids, last_dv = link.last_contact_ids, link.last_contact_dv
    dt_last = float(link.last_contact_dt[0])
    if len(last_ids) == 0 or dt == dt_last:
        return np.zeros(2)
    if ids is None:
        where = last_ids
    elif link.last_contact_at is not None and still_at(ids, last_ids, link.last_contact_at):
        where = link.last_contact_at  # not renumbered since: most steps
    else:
        where = indices_of(ids, last_ids)
    kept = where >= 0  # a particle removed since (spilled) takes its momentum with it
    where, dv = where[kept], -0.5 * (1.0 - dt / dt_last) * last_dv[kept]
    vel[where] += dv
    if acc is not None:
        acc[where] += dv / kick
    return mass[where] @ dv


@njit(cache=True)
def still_at(ids, wanted, at):
    """Whether the particles of identities `wanted` are still at indices `at` (ids[at] ==
    wanted): an O(len(wanted)) check that spares the inverse map of indices_of, an O(n)
    pass, in the steps between renumberings."""
    for q in range(wanted.shape[0]):
        if at[q] < 0 or at[q] >= ids.shape[0] or ids[at[q]] != wanted[q]:
            return False
    return True


@njit(cache=True)
def indices_of(ids, wanted):
    """The index in `ids` (distinct non-negative identities) of each of `wanted`, -1 for
    one not among them. Compiled: in NumPy its inverse map cost some 60 us a step."""
    size = 0
    for i in range(ids.shape[0]):
        size = max(size, ids[i] + 1)
    index_of = np.full(size, -1, dtype=np.int64)
    for i in range(ids.shape[0]):
        index_of[ids[i]] = i
    where = np.full(wanted.shape[0], -1, dtype=np.int64)
    for q in range(wanted.shape[0]):
        if wanted[q] < size:
            where[q] = index_of[wanted[q]]
    return where


def reference_passes(
    body, factor, rhs, du_tau_free, known, x_now, faces, pos_near, vel_near, mass_near, dt,
    radius, no_slip=False, gap=0.0,
):  # fmt: skip
    """The contact passes in NumPy, no-slip rows included; `passes.contact_passes` is the
    compiled frictionless path. Returns (part, du_particles, du_tau, contact load,
    particles left inside), particle indices into pos_near."""
    th = body.integrator.theta
    if no_slip:
        # the surface's velocity at t + dt is 3 / (theta^3 dt) du_tau + this
        st, tau = body.state, th * dt
        v_known = st.v + dt * st.a + 0.5 * dt * (-6.0 / tau * st.v - 3.0 * st.a) / th
        v_known = body.structure.asm.expand(v_known).reshape(-1, 2)
    du_tau_ref = du_tau_free
    candidate = np.zeros(len(pos_near), dtype=bool)  # found inside in some pass (passes.py)
    for _ in range(MAX_CONTACT_PASSES):
        du_ref = body.structure.asm.expand(du_tau_ref / th**3 + known).reshape(-1, 2)
        x = x_now + du_ref
        part, seg, eta, normal, invasion = find_invaders(pos_near, x, faces, radius, candidate, gap)
        candidate[part] = True
        target = invasion + contact_aim(radius, gap) * normal
        slip = None
        if no_slip:
            # t.(v_p + du_p/dt) = t.v_surface(t + dt), as a row in du_p and du_tau
            nodes = faces[seg]
            v_s = (1.0 - eta)[:, None] * v_known[nodes[:, 0]] + eta[:, None] * v_known[nodes[:, 1]]
            tangent = np.column_stack([-normal[:, 1], normal[:, 0]])
            rel = np.einsum("ij,ij->i", tangent, v_s - vel_near[part])
            slip = (dt * rel, 3.0 / th**3)
        res = contact_solve(
            factor,
            rhs,
            body.structure.asm.free_index,
            faces[seg],
            eta,
            normal,
            target,
            mass_near[part],
            dt,
            force_scale=0.5 * th,
            motion_scale=1.0 / th**3,
            motion_offset=-du_tau_ref / th**3,
            free_solution=du_tau_free,
            no_slip=slip,
        )
        if len(part) == 0 and du_tau_ref is du_tau_free:
            again, left = part, np.zeros((0, 2))  # nothing inside the contact-free prediction
            break
        moved = pos_near.copy()
        moved[part] += res.du_particles
        du_new = body.structure.asm.expand(res.du_structure / th**3 + known).reshape(-1, 2)
        x_new = x_now + du_new
        again, *_, left = find_invaders(moved, x_new, faces, radius)
        # done when no particle is left inside, or only those just held by an active row
        # (then by the second-order residue the hair covers)
        if set(again.tolist()) <= set(part[res.active].tolist()):
            break
        du_tau_ref = res.du_structure
    deep = np.linalg.norm(left, axis=1) > INSIDE_TOLERANCE * radius
    # the rows that touched: held by the contact, or within gap when their pass began
    touched = (res.kappa != 0.0) | (np.einsum("ij,ij->i", normal, invasion) + gap > 0.0)
    du_p = res.du_particles[touched]
    return part[touched], du_p, res.du_structure, res.structure_load, again[deep]


def touch_rigid(
    body, link, dt, pos, vel, mass, radius, no_slip=False, near=None, acc=None, kick=None,
    gap=0.0,
):  # fmt: skip
    """Contact with an immobile solid (every node clamped): with no structural unknowns
    the constraint rows decouple and each invader is moved along its normal onto the
    surface (the same aim as above), its half-step velocity by that over dt; with
    `no_slip` its tangential velocity is also brought to rest. `link`, `near`, `acc`,
    `kick`, `gap`: as in advance_coupled."""
    if near is None:
        near = particles_near(body, pos, 2.0 * radius)
    faces = body.faces
    part, _, _, normal, invasion = find_invaders(
        pos[near], body.mesh.nodes, faces, radius, None, gap
    )
    part = near[part]
    target = invasion + contact_aim(radius, gap) * normal
    du = normal * np.einsum("ij,ij->i", normal, target)[:, None]
    if no_slip:
        tangent = np.column_stack([-normal[:, 1], normal[:, 0]])
        du -= dt * tangent * np.einsum("ij,ij->i", tangent, vel[part])[:, None]
    apply_corrections(pos, vel, acc, part, du, dt, kick)
    link.left_inside = particles_inside(body, pos, radius, near)
    link.impulse_window[:2] -= (mass[part] / dt) @ du
    link.impulse_window[:2] += link.fluid_force * dt
    link.impulse_window[2] += dt
    return len(part)


@njit(cache=True)
def _apply_corrections(pos, vel, acc, part, du, dt, kick, with_acc):
    for q in range(part.shape[0]):
        i = part[q]
        for d in range(2):
            pos[i, d] += du[q, d]
            vel[i, d] += du[q, d] / dt
            if with_acc:
                acc[i, d] += du[q, d] / dt / kick


def apply_corrections(pos, vel, acc, part, du, dt, kick):
    """Particles `part` moved by du (k, 2) and their half-step velocities by du / dt,
    in place; with acc (and kick), acc by du / (dt kick) too."""
    with_acc = acc is not None
    _apply_corrections(
        pos, vel, acc if with_acc else vel, part, np.ascontiguousarray(du, dtype=float),
        float(dt), float(kick) if with_acc else 1.0, with_acc,
    )  # fmt: skip


def particles_inside(body, pos, radius, near=None):
    """Indices of the particles (of `near`, if given) inside the solid at its current
    configuration, deeper than the contact's tolerance (1e-4 radius: the linearised
    constraint leaves second-order residues of a few 1e-6 radius, which the 1e-3 radius
    aim usually covers)."""
    x = body.positions()
    near = np.arange(len(pos)) if near is None else near
    part, _, _, _, inv = find_invaders(pos[near], x, body.faces, radius)
    return near[part[np.linalg.norm(inv, axis=1) > INSIDE_TOLERANCE * radius]]


def particles_near(body, pos, reach):
    """Indices of the particles in the solid's box grown by `reach`."""
    return points_near(pos, body.positions(), reach)


def particles_through(body, old, new, radius, near=None):
    """Indices of the particles whose step old -> new went through the solid as it is now
    (in by one face, out by another: see contact.tunnelled), among those near it: `near`
    (indices that include every particle within radius of the solid), else found here."""
    x = body.positions()
    if near is None:
        near = particles_near(body, new, radius)
    return near[tunnelled(old, new, x, body.faces, radius, near)]
