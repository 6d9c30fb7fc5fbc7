"""The time loop: one case from its initial state to end_time.

Each step (Monaghan's leap-frog, velocities and densities at half steps):

    v^n   = v^{n-1/2} + dt_{n-1}/2 a^{n-1}           (predicted, for the rates)
    a^n, drho^n, xsph^n = fluid rates at (r^n, v^n, rho^n) + body forces
    dt_n  = C min(h / (c0 + |v|max), sqrt(h / |a|max))   (docs/method.md section 2)
    v^{n+1/2} = v^{n-1/2} + (dt_{n-1} + dt_n)/2 a^n, likewise rho
    r^{n+1}   = r^n + dt_n (v^{n+1/2} + xsph^n) + shift^n

shift^n is the step's particle shifting ([scheme] shifting, sphfem.fluid.equations),
0 without; velocities and densities are carried to the shifted positions unchanged,
so shifting conserves mass and momentum exactly.

Measurements at t_n use the field of step n. The loop stops with
`SimulationUnstable` on a NaN or a particle outside the tank, after the
outputs written so far are flushed.
"""

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sphfem.case import Case, Harmonic, Record, lattice_points
from sphfem.coupling.contact import find_invaders
from sphfem.coupling.step import (
    advance_coupled,
    particles_near,
    particles_through,
    solid_segments,
)
from sphfem.coupling.wall_particles import WallParticles, water_wall_forces
from sphfem.estimate import check_fits
from sphfem.fluid.eos import compressive_energy, density_from_pressure
from sphfem.fluid.kernel import KERNELS
from sphfem.fluid.leapfrog import kick_drift, max_norm, predict
from sphfem.fluid.solver import FluidParameters, FluidScheme
from sphfem.fluid.walls import first_outside, reflect_into_tank
from sphfem.geometry import first_bad_node
from sphfem.motion import (
    HarmonicSignal,
    RecordSignal,
    TankMotion,
    ZeroSignal,
    add_body_forces,
    frame_power,
    read_record,
)
from sphfem.solid.body import SolidBody

# Particles are renumbered into cell order this often: as the flow mixes them,
# the neighbour loops would otherwise gather from all over memory (measured
# on the headline tank after 2.5 s of sloshing: 4.8 ms per step, 4.35 re-sorted).
REORDER_EVERY = 100


class SimulationUnstable(RuntimeError):
    """The run went unstable; the message says when and where. `reason` names the kind
    of stop in one word (status.json's reason): fluid_nan, left_tank, spill,
    inside_solid, through_solid, solid_nan, solid_left_tank, solid_unresolved."""

    def __init__(self, message, step, time, particle, position, reason="unstable"):
        super().__init__(message)
        self.step, self.time, self.particle, self.position = step, time, particle, position
        self.reason = reason


def clear_of(body, pos, gap):
    """True for points outside the solid's reference shape and at least `gap` from it."""
    d = np.full(len(pos), np.inf)
    x = body.mesh.nodes
    for a, b in body.mesh.boundary:
        e = x[b] - x[a]
        t = np.clip(((pos - x[a]) @ e) / (e @ e), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(x[a] + t[:, None] * e - pos, axis=1))
    radius = max(body.spec.thickness, gap)
    inside = np.zeros(len(pos), dtype=bool)
    inside[find_invaders(pos, x, body.mesh.boundary, radius)[0]] = True
    return ~inside & (d >= gap * (1 - 1e-9))


def land_on(event: float, t: float, dt: float) -> float:
    """Shorten dt so that steps land exactly on the next output time (never below dt/2)."""
    remaining = event - t
    if remaining <= dt:
        return remaining
    if remaining < 2.0 * dt:
        return 0.5 * remaining
    return dt


def motion_from_case(case: Case) -> TankMotion:
    def signal(spec, scale=1.0):
        if spec is None:
            return ZeroSignal()
        if isinstance(spec, Harmonic):
            return HarmonicSignal(spec.amplitude * scale, spec.frequency, spec.phase, spec.ramp)
        assert isinstance(spec, Record)
        t, v = read_record(spec.file, spec.time_column, spec.value_column)
        return RecordSignal(t, v * spec.scale * scale, spec.quantity)

    m = case.motion
    roll, pivot = ZeroSignal(), (0.0, 0.0)
    if m.roll is not None:
        roll = signal(m.roll.signal, math.pi / 180.0 if m.roll.unit == "deg" else 1.0)
        pivot = tuple(m.roll.pivot)
    return TankMotion(signal(m.x), signal(m.y), roll, pivot)


def scheme_from_case(case: Case) -> FluidScheme:
    s = case.scheme
    return FluidScheme(
        FluidParameters(
            dx=case.resolution.spacing,
            h=case.h,
            rho0=case.fluid.density,
            c0=case.sound_speed,
            alpha=s.alpha,
            beta=s.beta,
            eta2=s.eta2,
            xsph=s.xsph,
            delta_sph=s.delta_sph,
            tank_length=case.tank.length,
            tank_height=case.tank.height,
            lid=case.tank.lid,
            kernel=KERNELS[s.kernel],
            shift=case.shifting_coefficient,
            shift_r=s.shifting_r,
        )
    )


class Drift(NamedTuple):
    """What the rates add to a particle's step besides v dt: the XSPH velocity, the
    shifting's displacement, and div r (the shifting's surface test at the next step)."""

    xsph: np.ndarray
    shift: np.ndarray
    divr: np.ndarray


@dataclass
class FluidState:
    """Everything the integrator carries from one step to the next."""

    t: float
    step: int
    pos: np.ndarray  # r^n
    vel: np.ndarray  # v^{n-1/2}
    rho: np.ndarray  # rho^{n-1/2}
    mass: np.ndarray
    acc_prev: np.ndarray  # a^{n-1}
    drho_prev: np.ndarray
    ids: np.ndarray  # particle identity: the arrays are kept in cell order, see `reordered`
    divr: np.ndarray  # div r at the last step (the shifting's free-surface test)
    dt_prev: float = 0.0
    frame_work: float = 0.0
    wall_reflections: int = 0
    spilled: int = 0  # particles removed above an open tank's rim ([tank] spill = "remove")
    spilled_mass: float = 0.0
    spilled_energy: float = 0.0  # their kinetic + potential + compressive energy when removed

    ARRAYS = ("pos", "vel", "rho", "mass", "acc_prev", "drho_prev", "ids", "divr")
    SCALARS = (
        "t",
        "step",
        "dt_prev",
        "frame_work",
        "wall_reflections",
        "spilled",
        "spilled_mass",
        "spilled_energy",
    )

    def predicted(self):
        """(v^n, rho^n) from the half-step values."""
        return predict(self.vel, self.acc_prev, self.rho, self.drho_prev, 0.5 * self.dt_prev)

    def reordered(self, order) -> "FluidState":
        """The same state with the particles permuted (identity kept in `ids`)."""
        return replace(self, **{k: getattr(self, k)[order] for k in self.ARRAYS})


def initial_state(case: Case) -> FluidState:
    """Particles on the lattice, at rest, with hydrostatic density below each block's top."""
    if not case.fluid.blocks:  # a solid-only case: the state only keeps the clock
        e1, e2 = np.zeros(0), np.zeros((0, 2))
        return FluidState(
            t=0.0,
            step=0,
            pos=e2,
            vel=e2,
            rho=e1,
            mass=e1,
            acc_prev=e2,
            drho_prev=e1,
            ids=np.zeros(0, dtype=np.int64),
            divr=e1,
        )
    pos = lattice_points(case)
    rho0, c0, dx = case.fluid.density, case.sound_speed, case.resolution.spacing
    top = np.zeros(len(pos))
    for b in case.fluid.blocks:
        inside = (
            (pos[:, 0] > b.x[0])
            & (pos[:, 0] < b.x[1])
            & (pos[:, 1] > b.y[0])
            & (pos[:, 1] < b.y[1])
        )
        top[inside] = np.maximum(top[inside], b.y[1])
    rho = density_from_pressure(rho0 * case.gravity * (top - pos[:, 1]), rho0, c0)
    n = len(pos)
    return FluidState(
        t=0.0,
        step=0,
        pos=pos,
        vel=np.zeros((n, 2)),
        rho=rho,
        mass=rho * dx * dx,
        acc_prev=np.zeros((n, 2)),
        drho_prev=np.zeros(n),
        ids=np.arange(n, dtype=np.int64),
        divr=np.full(n, 2.0),  # as the full kernel's: the first step tests each itself
    )


@dataclass
class Result:
    series: dict[str, np.ndarray]
    state: FluidState
    out: Path | None = None
    wall_time: float = 0.0
    steps: int = 0
    particles: int = 0
    info: dict = field(default_factory=dict)


class Simulation:
    """One run of a case. Build it, optionally adjust `state`, then `run()`."""

    def __init__(self, case: Case):
        check_fits(case)  # a case too large for memory is refused before any allocation
        self.case = case
        self.scheme = scheme_from_case(case) if case.fluid.blocks else None
        self.motion = motion_from_case(case)
        self.state = initial_state(case)
        self.solids = [SolidBody(spec, case.solver, case.tank) for spec in case.solids]
        kin0 = self.motion.kinematics(0.0)
        for body in self.solids:
            body.start(self.motion, kin0, case.gravity)
        if self.solids and len(self.state.mass):
            # water blocks minus the solids: a particle's square of side dx may not
            # overlap a solid, so none starts closer than dx/2 to one (or on its face)
            keep = np.ones(len(self.state.mass), dtype=bool)
            for body in self.solids:
                keep &= clear_of(body, self.state.pos, 0.5 * case.resolution.spacing)
            self.state = self.state.reordered(np.nonzero(keep)[0])
        if self.solids and case.fluid.blocks and case.coupling.method == "wall_particles":
            for body in self.solids:
                body.walls = WallParticles(
                    body.mesh.nodes,
                    body.faces,
                    body.spec.thickness,
                    case.resolution.spacing,
                    case.h,
                )
        self.pressure_points = np.array(list(case.probes.pressure.values()), dtype=float).reshape(
            -1, 2
        )
        self.surface_probes = case.probes.surface_points(case.tank.length)
        self.surface_x = np.array(list(self.surface_probes.values()), dtype=float)
        self.energy0 = None

    # -- one step ------------------------------------------------------------------
    def fluid_rates(self, state: FluidState, kin):
        """Field and rates at t_n, body forces included."""
        g, pv = self.case.gravity, self.motion.pivot
        vel_n, rho_n = state.predicted()
        body = self.motion.uniform_body_force(kin, g)
        fld = self.scheme.field(state.pos, vel_n, rho_n, state.mass, body, state.divr)
        blockers = self.blocking_segments()
        acc, drho, xsph, shift, divr = self.scheme.rates(fld, blockers)
        add_body_forces(acc, state.pos, vel_n, body[0], body[1], kin.omega, kin.alpha, pv[0], pv[1])
        for solid in self.solids:
            if solid.walls is not None:
                self.wall_forces(solid, state, vel_n, rho_n, body, acc, drho)
        return fld, vel_n, rho_n, acc, drho, Drift(xsph, shift, divr)

    def blocking_segments(self):
        """The solids' boundary segments now (n, 4), which no SPH pair or probe sees
        across; None without solids."""
        return np.concatenate([solid_segments(b) for b in self.solids]) if self.solids else None

    def wall_forces(self, solid, state, vel_n, rho_n, body_force, acc, drho):
        """The water-wall particle terms of one solid (coupling method wall_particles): into
        acc, drho of the water, and their reaction as the solid's fluid load."""
        s = solid.structure
        x = solid.positions()
        v = s.asm.expand(solid.state.v).reshape(-1, 2)
        a = s.asm.expand(solid.state.a).reshape(-1, 2)
        near, da, dr, wforce = water_wall_forces(
            solid.walls, x, v, a, state.pos, vel_n, rho_n, state.mass, body_force, self.scheme.p
        )
        acc[near] += da
        drho[near] += dr
        solid.fluid_load = solid.walls.nodal_load(wforce, len(x))[s.asm.free]
        solid.fluid_force = wforce.sum(axis=0)

    def time_step(self, vel_n, acc):
        p = self.scheme.p
        vmax, amax = max_norm(vel_n), max_norm(acc)
        dt = p.h / (p.c0 + vmax)
        if amax > 0.0:
            dt = min(dt, math.sqrt(p.h / amax))
        return self.case.scheme.cfl * dt

    def integrate(self, state: FluidState, acc, drho, drift: Drift, dt, power) -> FluidState:
        kick = 0.5 * (state.dt_prev + dt)
        pos, vel, rho = kick_drift(
            state.pos, state.vel, state.rho, acc, drho, drift.xsph, drift.shift, kick, dt
        )
        return FluidState(
            t=state.t + dt,
            step=state.step + 1,
            pos=pos,
            vel=vel,
            rho=rho,
            mass=state.mass,
            acc_prev=acc,
            drho_prev=drho,
            ids=state.ids,
            divr=drift.divr,
            dt_prev=dt,
            frame_work=state.frame_work + power * dt,
            wall_reflections=state.wall_reflections,
            spilled=state.spilled,
            spilled_mass=state.spilled_mass,
            spilled_energy=state.spilled_energy,
        )

    def advance(self, state, kin, vel_n, acc, drho, drift, dt) -> FluidState:
        """From t_n to t_n + dt given the rates at t_n: integrate, contact with the solids,
        bounce wall touches (after the contact: a correction off a solid's face that meets
        a wall may cross it by a hair), check, keep cell order. `acc` becomes the new
        state's acc_prev, to which the contact adds its force (a copy cost 30 us a step)."""
        old_pos, kick = state.pos, 0.5 * (state.dt_prev + dt)
        state = self.integrate(state, acc, drho, drift, dt, self.frame_power(state, kin, vel_n))
        if self.solids:
            self.couple(state, kin, dt, old_pos, kick)
        tank = self.case.tank
        state.wall_reflections += reflect_into_tank(
            state.pos,
            state.vel,
            tank.length,
            tank.height,
            tank.lid,
            0.5 * self.case.resolution.spacing,
        )
        if self.removes_spill:
            state = self.remove_spilled(state, kin)
        self.check(state)
        if state.step % REORDER_EVERY == 0:
            state = state.reordered(self.scheme.cell_order(state.pos))
        return state

    def couple(self, state, kin, dt, old_pos, kick):
        """Contact of each solid with the predicted particles; the solids advance too. A
        particle left inside a solid, or whose step went through one, stops the run.
        `kick`: the step's velocity kick v^{n+1/2} = v^{n-1/2} + kick a^n."""
        kin_next = self.motion.kinematics(kin.t + dt)
        radius = self.case.h
        for body in self.solids:
            # the particles that can touch it (the solid moves far less than radius a step)
            near = particles_near(body, state.pos, 2.0 * radius)
            x_before = body.positions()
            # The contact force is a term of the particles' momentum equation (docs/method.md
            # section 4), so it belongs in a^n (acc), from which the next step predicts
            # v^{n+1} = v^{n+1/2} + a^n dt/2 for the rates. Left out, a particle held on a
            # face is predicted moving into it at a^n dt/2 every step: the continuity
            # equation counts that as expansion away from its neighbours, the face layer's
            # density drifts low, draws water in, and the water piles up and blows up.
            body.invaders = advance_coupled(
                body,
                self.motion,
                kin,
                kin_next,
                self.case.gravity,
                dt,
                state.pos,
                state.vel,
                state.mass,
                radius,
                no_slip=self.case.coupling.contact == "no_slip",
                near=near,
                acc=state.acc_prev,
                kick=kick,
                gap=self.case.coupling.gap * self.case.resolution.spacing,
                ids=state.ids,
            )
            self.check_solid(body, state.step, state.t, x_before)
            body.went_through = particles_through(body, old_pos, state.pos, radius, near)
            for bad, what, reason in (
                (body.left_inside, "is inside solid {} after the contact correction",
                 "inside_solid"),
                (body.went_through, "went through solid {} in this step", "through_solid"),
            ):  # fmt: skip
                if len(bad):
                    what = f"{what.format(body.name)} ({len(bad)} in all; the first)"
                    raise self.unstable_particle(state, int(bad[0]), what, reason)

    def advance_solids(self, kin, dt, step=-1):
        """Each solid from t to t + dt (the step numbered `step`) under gravity, frame
        forces and its own loads."""
        kin_next = self.motion.kinematics(kin.t + dt)
        for body in self.solids:
            body.advance(self.motion, kin, kin_next, self.case.gravity, dt)
            self.check_solid(body, step, kin.t + dt)

    def check_solid(self, body, step, t, x_before=None):
        """Stop the run if the solid's displacement is not finite, if a node has left the
        tank (a solid has no contact with the tank's walls), or, with `x_before` (its
        nodes at the start of a coupled step), if a node moved farther than h in the
        step: the contact only sees particles up to h inside the surface, so such a
        step may carry the surface past water unseen."""
        x = body.positions()
        tank = self.case.tank
        tol = 1e-9 * max(tank.length, tank.height)
        if x_before is None:  # no step to check (a solid-only case has no h)
            x_before, reach = x, np.inf
        else:
            reach = self.case.h
        failed, k = first_bad_node(x, x_before, tank.length, tank.height, tank.lid, tol, reach)
        if failed == 0:
            return
        where = f"unstable at step {step}, t = {t:.6g} s: solid {body.name}"
        if failed == 1:
            raise SimulationUnstable(
                f"{where} has a NaN/inf displacement", step, t, -1, (np.nan,) * 2, "solid_nan"
            )
        if failed == 2:
            raise SimulationUnstable(
                f"{where} left the tank: node {k} at (x, y) = ({x[k, 0]:.6g}, {x[k, 1]:.6g}) m "
                "(solids have no contact with the tank's walls)",
                step, t, -1, (float(x[k, 0]), float(x[k, 1])), "solid_left_tank",
            )  # fmt: skip
        moved = float(np.hypot(*(x[k] - x_before[k])))
        raise SimulationUnstable(
            f"{where} moved {moved:.3g} m in one step at node {k}, (x, y) = "
            f"({x[k, 0]:.6g}, {x[k, 1]:.6g}) m: more than the contact's reach h = "
            f"{self.case.h:.3g} m, so its motion is not resolved (the structure went "
            "unstable; [solver] iterations or a stiffer solid may help)",
            step, t, -1, (float(x[k, 0]), float(x[k, 1])), "solid_unresolved",
        )  # fmt: skip

    @property
    def removes_spill(self) -> bool:
        return not self.case.tank.lid and self.case.tank.spill == "remove"

    def remove_spilled(self, state: FluidState, kin) -> FluidState:
        """The state without the particles above the open tank's rim (y > height), which
        are counted with their mass and energy (the ledger keeps them: `measure_fluid`)."""
        out = np.nonzero(state.pos[:, 1] > self.case.tank.height)[0]
        if len(out) == 0:
            return state
        energy = self.particle_energy(state.pos[out], state.vel[out], state.rho[out],
                                      state.mass[out], kin)  # fmt: skip
        state = replace(
            state,
            spilled=state.spilled + len(out),
            spilled_mass=state.spilled_mass + float(np.sum(state.mass[out])),
            spilled_energy=state.spilled_energy + energy,
        )
        keep = np.ones(len(state.mass), dtype=bool)
        keep[out] = False
        return state.reordered(np.nonzero(keep)[0])

    def particle_energy(self, pos, vel, rho, mass, kin) -> float:
        """Kinetic (relative to the tank) + potential + compressive energy of particles."""
        (gx, gy), _ = self.motion.gravity_in_frame(kin, self.case.gravity)
        kinetic = 0.5 * float(np.sum(mass * np.einsum("ij,ij->i", vel, vel)))
        potential = -float(np.sum(mass * (gx * pos[:, 0] + gy * pos[:, 1])))
        rho0, c0 = self.case.fluid.density, self.case.sound_speed
        return kinetic + potential + compressive_energy(rho, mass, rho0, c0)

    def check(self, state: FluidState):
        L, H = self.case.tank.length, self.case.tank.height
        i = first_outside(state.pos, state.vel, state.rho, L, H)
        if i < 0:
            return
        x, y = state.pos[i]
        if not np.all(np.isfinite([x, y, *state.vel[i], state.rho[i]])):
            what, reason = "became NaN/inf", "fluid_nan"
        elif y > H and not self.case.tank.lid:
            what, reason = "left the tank over the top (open lid: spill)", "spill"
        elif y > H:
            what, reason = "left the tank over the top", "left_tank"
        else:
            what, reason = "left the tank through a wall", "left_tank"
        raise self.unstable_particle(state, i, what, reason)

    @staticmethod
    def unstable_particle(state, i, what, reason) -> SimulationUnstable:
        """The error for particle i (array index) of `state`, saying when and where."""
        x, y = state.pos[i]
        return SimulationUnstable(
            f"unstable at step {state.step}, t = {state.t:.6g} s: particle {state.ids[i]} "
            f"{what} at (x, y) = ({x:.6g}, {y:.6g}) m",
            state.step,
            state.t,
            int(state.ids[i]),
            (float(x), float(y)),
            reason,
        )

    # -- measurements --------------------------------------------------------------
    def series_columns(self) -> dict[str, str]:
        cols = {
            "t": "s",
            "dt": "s",  # the step that led to this row
            "step": "",
            "x_tank": "m",
            "y_tank": "m",
            "vx_tank": "m/s",
            "vy_tank": "m/s",
            "ax_tank": "m/s^2",
            "ay_tank": "m/s^2",
            "roll": "rad",
            "roll_rate": "rad/s",
            "roll_acc": "rad/s^2",
        }
        if self.scheme is not None:
            cols |= self.fluid_columns()
        for body in self.solids:
            cols |= body.columns()
        return cols

    def fluid_columns(self) -> dict[str, str]:
        cols = {
            "particles": "",
            "kinetic": "J/m",
            "potential": "J/m",
            "compressive": "J/m",
            "frame_work": "J/m",
            "dissipated": "J/m",
            "max_speed": "m/s",
            "max_density_error": "",
            "closest_pair": "m",  # far below dx: particles paired up (docs/coupling_plan.md)
            "wall_reflections": "",
        }
        if self.removes_spill:
            cols |= {"spilled": "", "spilled_mass": "kg/m"}
        cols |= {f"p_{n}": "Pa" for n in self.case.probes.pressure}
        cols |= {f"eta_{n}": "m" for n in self.surface_probes}
        return cols

    def measure(self, state, kin, fld, vel_n, rho_n) -> dict[str, float]:
        row = {
            "t": state.t,
            "dt": state.dt_prev,
            "step": state.step,
            "x_tank": kin.x,
            "y_tank": kin.y,
            "vx_tank": kin.vx,
            "vy_tank": kin.vy,
            "ax_tank": kin.ax,
            "ay_tank": kin.ay,
            "roll": kin.theta,
            "roll_rate": kin.omega,
            "roll_acc": kin.alpha,
        }
        solid_rows = [body.measure() for body in self.solids]
        if self.scheme is not None:
            solid_energy = sum(
                r[f"{b.name}_kinetic"] + r[f"{b.name}_strain"]
                for b, r in zip(self.solids, solid_rows, strict=True)
            )
            row |= self.measure_fluid(state, kin, fld, vel_n, rho_n, solid_energy)
        for r in solid_rows:
            row |= r
        return row

    def measure_fluid(self, state, kin, fld, vel_n, rho_n, solid_energy=0.0) -> dict[str, float]:
        m, rho0, c0 = state.mass, self.case.fluid.density, self.case.sound_speed
        (gx, gy), _ = self.motion.gravity_in_frame(kin, self.case.gravity)
        kinetic = 0.5 * float(np.sum(m * np.einsum("ij,ij->i", vel_n, vel_n)))
        potential = -float(np.sum(m * (gx * state.pos[:, 0] + gy * state.pos[:, 1])))
        compressive = compressive_energy(rho_n, m, rho0, c0)
        # the ledger closes over the fluid and the solids: the solids' energy is kinetic +
        # strain, their gravity and frame forces count as work done on them; water removed
        # over the rim takes its energy with it
        energy = kinetic + potential + compressive + solid_energy + state.spilled_energy
        work = state.frame_work + sum(b.work[1] for b in self.solids)
        if self.energy0 is None:
            self.energy0 = energy - work
        row = {
            "particles": len(m),
            "kinetic": kinetic,
            "potential": potential,
            "compressive": compressive,
            "frame_work": state.frame_work,
            "dissipated": work - (energy - self.energy0),
            "max_speed": max_norm(vel_n),
            "max_density_error": float(np.max(np.abs(rho_n / rho0 - 1.0))),
            "closest_pair": self.scheme.closest_pair(fld),
            "wall_reflections": state.wall_reflections,
        }
        if self.removes_spill:
            row |= {"spilled": state.spilled, "spilled_mass": state.spilled_mass}
        # the probes do not see across a solid, as the SPH pairs do not
        blockers = self.blocking_segments()
        pressures = self.scheme.pressure(fld, self.pressure_points, blockers)
        for name, p in zip(self.case.probes.pressure, pressures, strict=True):
            row[f"p_{name}"] = p
        heights = self.scheme.surface(fld, self.surface_x, blockers)
        for name, e in zip(self.surface_probes, heights, strict=True):
            row[f"eta_{name}"] = e
        return row

    def frame_power(self, state, kin, vel_n):
        g, pv = self.case.gravity, self.motion.pivot
        fx, fy = self.motion.uniform_body_force(kin, g)
        (gx, gy), (dgx, dgy) = self.motion.gravity_in_frame(kin, g)
        return frame_power(
            state.pos,
            vel_n,
            state.mass,
            fx - gx,
            fy - gy,
            kin.omega,
            kin.alpha,
            pv[0],
            pv[1],
            dgx,
            dgy,
        )

    # -- the loop --------------------------------------------------------------------
    def run(self, out=None, force=False, resume=False, progress=None) -> Result:
        """Run to end_time. With `out`, write series, snapshots, checkpoints there."""
        from sphfem.output.runner import Outputs  # the loop drives outputs, physics does not

        case = self.case
        outputs = Outputs(self, out, force=force, resume=resume)
        state = outputs.start_state(self.state)
        wall0 = time.perf_counter()
        steps0 = state.step
        try:
            while True:
                kin = self.motion.kinematics(state.t)
                if self.scheme is not None:
                    fld, vel_n, rho_n, acc, drho, drift = self.fluid_rates(state, kin)
                    dt_max = self.time_step(vel_n, acc)
                else:
                    fld = vel_n = rho_n = None
                    dt_max = case.solver.time_step
                finished = state.t >= case.end_time - 1e-12
                outputs.at_step(state, kin, fld, vel_n, rho_n, final=finished)
                if finished:
                    break
                dt = land_on(outputs.next_event(case.end_time), state.t, dt_max)
                if self.scheme is None:
                    self.advance_solids(kin, dt, state.step + 1)
                if self.scheme is not None:
                    state = self.advance(state, kin, vel_n, acc, drho, drift, dt)
                else:
                    state = replace(state, t=state.t + dt, step=state.step + 1, dt_prev=dt)

                outputs.after_step(state)
                if progress is not None:
                    progress(state)
        except BaseException as exc:
            # every stop leaves its reason, time, step and place in status.json
            outputs.close(stop=exc, state=state)
            self.state = state
            raise
        outputs.close()
        self.state = state
        return Result(
            series=outputs.series.arrays(),
            state=state,
            out=outputs.folder,
            wall_time=time.perf_counter() - wall0,
            steps=state.step - steps0,
            particles=len(state.mass),
        )


def run(case: Case, out=None, force=False, resume=False, progress=None) -> Result:
    """Run a case; see `Simulation.run`."""
    return Simulation(case).run(out=out, force=force, resume=resume, progress=progress)
