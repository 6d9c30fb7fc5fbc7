"""How the water and the solids exchange momentum: the coupling methods and their registry.

The loop (sphfem.simulation) builds one coupling from the case ([coupling] method, a key
of COUPLINGS; `Uncoupled` where a run has no water or no solid) and calls its hooks:

- `add_rates(fluid, state, vel_n, rho_n, body_force, acc, drho)`: terms it adds to the
  fluid's rates before the fluid's step (the wall particles' pressure and viscosity);
- `advance(state, motion, kin, kin_next, gravity, dt, old_pos, kick)`: after the fluid's
  step, the correction it makes to the particles (the contact), advancing the solids
  with it; `strays()` then names the particles it left inside a solid or let through;
- `arrays()` / `restore(arrays)`: its state, for checkpoints;
- `columns()` / `measure()`: its series columns (measuring changes nothing), and
  `row_written()`, told when a series row has been written.

A new coupling method is a class here and an entry in COUPLINGS: the case schema
(sphfem.case) takes its allowed `[coupling] method` values, their descriptions
(`summary`), the checks a case must pass with it (`case_problems`) and the particle
shifting it runs by default (`default_shifting`) from the registry. The state a coupling
keeps for each solid between steps is a `SolidLink`, not the solid's.
"""

import numpy as np

from sphfem.coupling.step import advance_coupled, particles_near, particles_through
from sphfem.coupling.wall_particles import WallParticles, water_wall_forces


class SolidLink:
    """The contact's state for one solid between steps."""

    # checkpointed, under the solid's name (the names older checkpoints used)
    LEDGERS = (
        "contact_carried",
        "last_contact_ids",
        "last_contact_dv",
        "last_contact_dt",
        "impulse_window",
    )

    def __init__(self, body):
        n_free = body.structure.n_free
        self.body = body
        self.invaders = 0  # the last step's (a diagnostic)
        # particles left inside after the last step's contact, or gone through the solid
        # in it (indices into the fluid arrays of that step): must stay empty
        self.left_inside = np.zeros(0, dtype=np.int64)
        self.went_through = np.zeros(0, dtype=np.int64)
        # the water's force through wall particles (coupling method wall_particles), at t
        self.fluid_load = np.zeros(n_free)
        self.fluid_force = np.zeros(2)
        # contact impulse (x, y) on the solid and the time it was gathered over, since the
        # last series row: the per-step contact force is impulsive (a few invaders, on and
        # off), its mean over a row's interval is what the structure feels
        self.impulse_window = np.zeros(3)
        # the contact load at t, which falls to 0 over the next step (free dofs; see
        # coupling.step)
        self.contact_carried = np.zeros(n_free)
        # the last coupled step's invaders (identities), their velocity corrections and
        # the step's length: settled in the next step (coupling.step.settle_last_contact)
        self.last_contact_ids = np.zeros(0, dtype=np.int64)
        self.last_contact_dv = np.zeros((0, 2))
        self.last_contact_dt = np.zeros(1)
        self.last_contact_at = None  # their indices then (a hint, not kept in checkpoints)

    def contact_owed(self) -> np.ndarray:
        """The contact impulse the solid is still owed for the last step's contact (free
        dofs): the falling half of its hat load, as if the next step were as long."""
        return 0.5 * self.contact_carried * float(self.last_contact_dt[0])

    def columns(self) -> dict[str, str]:
        name = self.body.name
        return {
            f"{name}_invaders": "",
            f"{name}_through": "",  # inside or through it after a step: always 0
            f"{name}_contact_fx": "N/m",  # mean over the row's interval
            f"{name}_contact_fy": "N/m",
        }

    def measure(self) -> dict[str, float]:
        name = self.body.name
        jx, jy, elapsed = self.impulse_window
        return {
            f"{name}_invaders": self.invaders,
            f"{name}_through": len(self.left_inside) + len(self.went_through),
            f"{name}_contact_fx": jx / elapsed if elapsed > 0 else 0.0,
            f"{name}_contact_fy": jy / elapsed if elapsed > 0 else 0.0,
        }

    def arrays(self) -> dict[str, np.ndarray]:
        name = self.body.name
        # the last step's invader count: the series row at the checkpoint's time reports it
        out = {f"{name}/invaders": np.array([self.invaders])}
        return out | {f"{name}/{k}": getattr(self, k) for k in self.LEDGERS}

    def restore(self, arrays):
        name = self.body.name
        for k in self.LEDGERS:
            if f"{name}/{k}" in arrays:  # absent from older checkpoints
                setattr(self, k, np.array(arrays[f"{name}/{k}"]))
        if f"{name}/invaders" in arrays:
            self.invaders = int(arrays[f"{name}/invaders"][0])


class Uncoupled:
    """No exchange: the solids (if any) advance under their own loads, the water (if any)
    sees none. The coupling of a run with no water or no solid."""

    summary = "no exchange"
    # the shifting a run with water and solids uses unless [scheme] shifting says otherwise
    default_shifting = "none"

    @classmethod
    def case_problems(cls, case) -> list[str]:
        """What in a case with solids this coupling cannot run, each naming the field and
        what is allowed (sphfem.case's validator collects them)."""
        return []

    def __init__(self, options, solids, spacing=0.0, h=0.0):
        self.solids = solids
        self.links = []

    def add_rates(self, fluid, state, vel_n, rho_n, body_force, acc, drho):
        pass

    def advance(self, state, motion, kin, kin_next, gravity, dt, old_pos, kick):
        for body in self.solids:
            body.advance(motion, kin, kin_next, gravity, dt)

    def strays(self):
        """(solid, particle indices, what, reason) of particles the coupling left inside a
        solid or let through one in the last step."""
        return []

    def columns(self) -> dict[str, str]:
        return {}

    def measure(self) -> dict[str, float]:
        return {}

    def row_written(self):
        pass

    def arrays(self) -> dict[str, np.ndarray]:
        return {}

    def restore(self, arrays):
        pass


class ContactCoupling(Uncoupled):
    """The paper's coupling (docs/method.md section 4): the water near a solid has no
    neighbours across its face, and the contact stops it; the contact impulses, equal and
    opposite, advance the solid (coupling.step)."""

    summary = "the paper's coupling, contact alone"
    # the contact holds particles on the faces, where they pair up; wall particles
    # complete the kernel there (and with shifting a column resting on a plate through
    # them sinks 6.3 mm/s, against 0.65 without: docs/soft_baffles.md)
    default_shifting = "delta_plus"

    def __init__(self, options, solids, spacing=0.0, h=0.0):
        super().__init__(options, solids, spacing, h)
        self.no_slip = options.contact == "no_slip"
        self.gap = options.gap * spacing
        self.radius = h
        self.links = [SolidLink(body) for body in solids]

    def advance(self, state, motion, kin, kin_next, gravity, dt, old_pos, kick):
        """Contact of each solid with the particles after the fluid's step; the solids
        advance with it. `kick`: the step's velocity kick v^{n+1/2} = v^{n-1/2} + kick a^n."""
        radius = self.radius
        for link in self.links:
            body = link.body
            # the particles that can touch it (the solid moves far less than radius a step)
            near = particles_near(body, state.pos, 2.0 * radius)
            # The contact force is a term of the particles' momentum equation (docs/method.md
            # section 4), so it belongs in a^n (acc), from which the next step predicts
            # v^{n+1} = v^{n+1/2} + a^n dt/2 for the rates. Left out, a particle held on a
            # face is predicted moving into it at a^n dt/2 every step: the continuity
            # equation counts that as expansion away from its neighbours, the face layer's
            # density drifts low, draws water in, and the water piles up and blows up.
            link.invaders = advance_coupled(
                body, motion, kin, kin_next, gravity, dt, state.pos, state.vel, state.mass,
                radius, no_slip=self.no_slip, near=near, acc=state.acc_prev, kick=kick,
                gap=self.gap, ids=state.ids, link=link,
            )  # fmt: skip
            link.went_through = particles_through(body, old_pos, state.pos, radius, near)

    def strays(self):
        inside = "is inside solid {} after the contact correction"
        through = "went through solid {} in this step"
        out = []
        for link in self.links:
            out.append((link.body, link.left_inside, inside, "inside_solid"))
            out.append((link.body, link.went_through, through, "through_solid"))
        return out

    def columns(self) -> dict[str, str]:
        return {k: v for link in self.links for k, v in link.columns().items()}

    def measure(self) -> dict[str, float]:
        return {k: v for link in self.links for k, v in link.measure().items()}

    def row_written(self):
        """A row's mean contact force is over the interval since the last row."""
        for link in self.links:
            link.impulse_window[:] = 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: v for link in self.links for k, v in link.arrays().items()}

    def restore(self, arrays):
        for link in self.links:
            link.restore(arrays)


class WallParticleCoupling(ContactCoupling):
    """The solid seen by SPH as a moving wall of particles (coupling.wall_particles): the
    water's pressure goes onto the FE nodes; the contact stays as the guard."""

    summary = (
        "the solid's faces also carry SPH wall particles (pressure onto the FE nodes), "
        "contact as a guard"
    )
    default_shifting = "none"

    @classmethod
    def case_problems(cls, case) -> list[str]:
        if case.scheme.kernel != "cubic_spline":
            return [
                f'scheme.kernel = "{case.scheme.kernel}": the wall particles\' sums use the '
                'cubic spline; allowed with coupling.method = "wall_particles": "cubic_spline"'
            ]
        return []

    def __init__(self, options, solids, spacing=0.0, h=0.0):
        super().__init__(options, solids, spacing, h)
        self.walls = [
            WallParticles(b.mesh.nodes, b.faces, b.spec.thickness, spacing, h) for b in solids
        ]

    def add_rates(self, fluid, state, vel_n, rho_n, body_force, acc, drho):
        """The water-wall particle terms of each solid: into acc, drho of the water, and
        their reaction as the solid's fluid load."""
        for link, walls in zip(self.links, self.walls, strict=True):
            body = link.body
            s = body.structure
            x = body.positions()
            v = s.asm.expand(body.state.v).reshape(-1, 2)
            a = s.asm.expand(body.state.a).reshape(-1, 2)
            near, da, dr, wforce = water_wall_forces(
                walls, x, v, a, state.pos, vel_n, rho_n, state.mass, body_force, fluid.p
            )
            acc[near] += da
            drho[near] += dr
            link.fluid_load = walls.nodal_load(wforce, len(x))[s.asm.free]
            link.fluid_force = wforce.sum(axis=0)


COUPLINGS = {"contact": ContactCoupling, "wall_particles": WallParticleCoupling}
