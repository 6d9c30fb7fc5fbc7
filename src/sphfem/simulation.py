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

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sphfem.build import (
    coupling_from_case,
    fluid_stepper_from_case,
    initial_state,
    motion_from_case,
    perturbed_start,
    solids_from_case,
    water_clear_of_solids,
)
from sphfem.case import Case
from sphfem.coupling.step import solid_segments
from sphfem.estimate import check_fits
from sphfem.fluid.eos import compressive_energy, tait_pressure
from sphfem.fluid.leapfrog import max_norm
from sphfem.fluid.stepper import Drift, FluidState
from sphfem.fluid.walls import first_outside, reflect_into_tank
from sphfem.geometry import first_bad_node
from sphfem.laps import Laps
from sphfem.threads import one_blas_thread

__all__ = ["Drift", "FluidState", "Result", "Simulation", "SimulationUnstable", "run"]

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


def land_on(event: float, t: float, dt: float) -> float:
    """Shorten dt so that steps land exactly on the next output time (never below dt/2)."""
    remaining = event - t
    if remaining <= dt:
        return remaining
    if remaining < 2.0 * dt:
        return 0.5 * remaining
    return dt


@dataclass
class Result:
    series: dict[str, np.ndarray]
    state: FluidState
    out: Path | None = None
    wall_time: float = 0.0
    steps: int = 0
    particles: int = 0
    info: dict = field(default_factory=dict)


class Column(NamedTuple):
    """A series column: its name, its unit, and how a row measures it (from RowData)."""

    name: str
    unit: str
    value: Callable[["RowData"], float]


class RowData(NamedTuple):
    """What a series row at t_n is measured from."""

    state: FluidState
    kin: object  # motion.Kinematics
    fld: object  # solver.ParticleField (None without water)
    vel_n: np.ndarray
    rho_n: np.ndarray
    ledger: tuple = ()  # Simulation.ledger's (kinetic, potential, compressive, energy, work)
    energy0: float = 0.0
    pressures: np.ndarray | None = None  # at the pressure probes
    heights: np.ndarray | None = None  # of the free surface at the surface probes


class Simulation:
    """One run of a case. Build it, optionally adjust `state`, then `run()`.

    The parts, built from the case by sphfem.build: `motion` (the tank's), `fluid` (the
    water's stepper, or NoFluid), `solids`, and `coupling` (coupling.methods)."""

    def __init__(self, case: Case):
        check_fits(case)  # a case too large for memory is refused before any allocation
        self.case = case
        self.motion = motion_from_case(case)
        self.fluid = fluid_stepper_from_case(case, self.motion)
        self.solids = solids_from_case(case, self.motion)
        water = water_clear_of_solids(case, initial_state(case), self.solids)
        self.state = perturbed_start(case, water, self.motion)
        self.coupling = coupling_from_case(case, self.solids)
        self.pressure_points = np.array(list(case.probes.pressure.values()), dtype=float).reshape(
            -1, 2
        )
        self.surface_probes = case.probes.surface_points(case.tank.length)
        self.surface_x = np.array(list(self.surface_probes.values()), dtype=float)
        self.energy0 = None  # the energy ledger's start (`start_ledger`)
        self.columns = self.declared_columns()
        self.laps = Laps()  # where the loop's wall time goes (`Result.info`)

    @property
    def scheme(self):
        """The fluid's SPH scheme (solver.FluidScheme); None without water."""
        return self.fluid.scheme

    # -- one step ------------------------------------------------------------------
    def fluid_rates(self, state: FluidState, kin, fresh=False):
        """(field, v^n, rho^n, acc, drho, drift) at t_n, body forces and the coupling's
        terms included; `fresh`: the field must be the present one (a row measures it; with
        dual time stepping, an advection step)."""
        if self.scheme is None:
            return self.fluid.rates(state, kin)
        advected = self.fluid.advection_steps
        rates = self.fluid.rates(state, kin, self.blocking_segments(), fresh=fresh)
        if not self.fluid.dual:
            self.laps.lap("fluid rates")
        elif self.fluid.advection_steps > advected:
            self.laps.lap("fluid rates, advection steps")
        else:
            self.laps.lap("fluid rates, acoustic steps")
        body_force = self.motion.uniform_body_force(kin, self.case.gravity)
        self.coupling.add_rates(
            self.scheme, state, rates.vel_n, rates.rho_n, body_force, rates.acc, rates.drho
        )
        self.laps.lap("coupling's rates")
        return rates

    def blocking_segments(self):
        """The solids' boundary segments now (n, 4), which no SPH pair or probe sees
        across; None without solids."""
        return np.concatenate([solid_segments(b) for b in self.solids]) if self.solids else None

    def time_step(self, vel_n, acc):
        return self.fluid.time_step(vel_n, acc)

    def integrate(self, state: FluidState, acc, drho, drift: Drift, dt, power) -> FluidState:
        return self.fluid.integrate(state, acc, drho, drift, dt, power)

    def frame_power(self, state, kin, vel_n):
        return self.fluid.frame_power(state, kin, vel_n)

    def advance(self, state, kin, vel_n, acc, drho, drift, dt) -> FluidState:
        """From t_n to t_n + dt given the rates at t_n: integrate, couple with the solids
        (which advance), bounce wall touches (after the contact: a correction off a
        solid's face that meets a wall may cross it by a hair), check, keep cell order.
        `acc` becomes the new state's acc_prev, to which the contact adds its force (a
        copy cost 30 us a step)."""
        old_pos, kick = state.pos, 0.5 * (state.dt_prev + dt)
        state = self.integrate(state, acc, drho, drift, dt, self.frame_power(state, kin, vel_n))
        self.laps.lap("integration")
        self.couple(state, kin, dt, old_pos, kick)
        self.laps.lap("contact and solids")
        if self.scheme is None:
            return state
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
        self.laps.lap("checks and cell order")
        return state

    def couple(self, state, kin, dt, old_pos, kick):
        """The coupling's correction after the fluid's step, which advances the solids; a
        solid gone unstable, a particle left inside a solid or whose step went through
        one, stops the run. `kick`: the step's velocity kick v^{n+1/2} = v^{n-1/2} +
        kick a^n."""
        kin_next = self.motion.kinematics(kin.t + dt)
        coupled = self.coupling.links  # a coupled step is checked against the contact's reach
        x_before = [b.positions() if coupled else None for b in self.solids]
        self.coupling.advance(state, self.motion, kin, kin_next, self.case.gravity, dt,
                              old_pos, kick)  # fmt: skip
        for body, x0 in zip(self.solids, x_before, strict=True):
            self.check_solid(body, state.step, state.t, x0)
        for body, bad, what, reason in self.coupling.strays():
            if len(bad):
                what = f"{what.format(body.name)} ({len(bad)} in all; the first)"
                raise self.unstable_particle(state, int(bad[0]), what, reason)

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
        are counted with their mass and energy (the energy ledger keeps them: `ledger`)."""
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

    def water_energies(self, pos, vel, rho, mass, kin):
        """(kinetic relative to the tank, potential, compressive) energy of particles."""
        (gx, gy), _ = self.motion.gravity_in_frame(kin, self.case.gravity)
        kinetic = 0.5 * float(np.sum(mass * np.einsum("ij,ij->i", vel, vel)))
        potential = -float(np.sum(mass * (gx * pos[:, 0] + gy * pos[:, 1])))
        rho0, c0 = self.case.fluid.density, self.case.sound_speed
        return kinetic, potential, compressive_energy(rho, mass, rho0, c0)

    def particle_energy(self, pos, vel, rho, mass, kin) -> float:
        """Kinetic (relative to the tank) + potential + compressive energy of particles."""
        kinetic, potential, compressive = self.water_energies(pos, vel, rho, mass, kin)
        return kinetic + potential + compressive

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
    def declared_columns(self) -> list[Column]:
        """The tank's and the water's series columns, each with its unit and how it is
        measured from a row's `RowData`. The solids and the coupling declare their own
        (`columns`, `measure`)."""
        cols = [
            Column("t", "s", lambda r: r.state.t),
            Column("dt", "s", lambda r: r.state.dt_prev),  # the step that led to this row
            Column("step", "", lambda r: r.state.step),
            Column("x_tank", "m", lambda r: r.kin.x),
            Column("y_tank", "m", lambda r: r.kin.y),
            Column("vx_tank", "m/s", lambda r: r.kin.vx),
            Column("vy_tank", "m/s", lambda r: r.kin.vy),
            Column("ax_tank", "m/s^2", lambda r: r.kin.ax),
            Column("ay_tank", "m/s^2", lambda r: r.kin.ay),
            Column("roll", "rad", lambda r: r.kin.theta),
            Column("roll_rate", "rad/s", lambda r: r.kin.omega),
            Column("roll_acc", "rad/s^2", lambda r: r.kin.alpha),
        ]
        if self.scheme is None:
            return cols
        rho0 = self.case.fluid.density
        cols += [
            Column("particles", "", lambda r: len(r.state.mass)),
            Column("kinetic", "J/m", lambda r: r.ledger[0]),
            Column("potential", "J/m", lambda r: r.ledger[1]),
            Column("compressive", "J/m", lambda r: r.ledger[2]),
            Column("frame_work", "J/m", lambda r: r.state.frame_work),
            # work done less the energy gained since the start
            Column("dissipated", "J/m", lambda r: r.ledger[4] - (r.ledger[3] - r.energy0)),
            Column("max_speed", "m/s", lambda r: max_norm(r.vel_n)),
            Column("max_density_error", "", lambda r: float(np.max(np.abs(r.rho_n / rho0 - 1.0)))),
            # far below dx: particles paired up (docs/soft_baffles.md)
            Column("closest_pair", "m", lambda r: self.scheme.closest_pair(r.fld)),
            Column("wall_reflections", "", lambda r: r.state.wall_reflections),
        ]
        if self.removes_spill:
            cols += [
                Column("spilled", "", lambda r: r.state.spilled),
                Column("spilled_mass", "kg/m", lambda r: r.state.spilled_mass),
            ]
        cols += [
            Column(f"p_{n}", "Pa", lambda r, k=k: r.pressures[k])
            for k, n in enumerate(self.case.probes.pressure)
        ]
        cols += [
            Column(f"eta_{n}", "m", lambda r, k=k: r.heights[k])
            for k, n in enumerate(self.surface_probes)
        ]
        return cols

    def series_columns(self) -> dict[str, str]:
        cols = {c.name: c.unit for c in self.columns}
        for body in self.solids:
            cols |= body.columns()
        return cols | self.coupling.columns()

    def measure(self, state, kin, fld, vel_n, rho_n) -> dict[str, float]:
        """The series row at t_n (measuring changes nothing)."""
        solid_rows = [body.measure() for body in self.solids]
        data = RowData(state, kin, fld, vel_n, rho_n)
        if self.scheme is not None:
            solid_energy = sum(
                r[f"{b.name}_kinetic"] + r[f"{b.name}_strain"]
                for b, r in zip(self.solids, solid_rows, strict=True)
            )
            ledger = self.ledger(state, kin, vel_n, rho_n, solid_energy)
            # the probes do not see across a solid, as the SPH pairs do not
            blockers = self.blocking_segments()
            data = data._replace(
                ledger=ledger,
                energy0=ledger[3] - ledger[4] if self.energy0 is None else self.energy0,
                pressures=self.scheme.pressure(fld, self.pressure_points, blockers),
                heights=self.scheme.surface(fld, self.surface_x, blockers),
            )
        row = {c.name: c.value(data) for c in self.columns}
        for r in solid_rows:
            row |= r
        return row | self.coupling.measure()

    def ledger(self, state, kin, vel_n, rho_n, solid_energy):
        """The energy ledger at t_n: (kinetic, potential, compressive) of the water, the
        energy of water and solids, and the work done on them. It closes over the fluid
        and the solids: the solids' energy is kinetic + strain, their gravity and frame
        forces count as work done on them; water removed over the rim takes its energy
        with it."""
        kinetic, potential, compressive = self.water_energies(
            state.pos, vel_n, rho_n, state.mass, kin
        )
        energy = kinetic + potential + compressive + solid_energy + state.spilled_energy
        work = state.frame_work + sum(b.work[1] for b in self.solids)
        return kinetic, potential, compressive, energy, work

    def start_ledger(self, state):
        """The ledgers' start, energy less work at the run's first row, of the whole run
        and of each solid (a resumed run's come from its checkpoint)."""
        for body in self.solids:
            body.start_ledger()
        if self.scheme is None:
            return
        vel_n, rho_n = state.predicted()
        kin = self.motion.kinematics(state.t)
        solid_energy = sum(b.energy() for b in self.solids)
        *_, energy, work = self.ledger(state, kin, vel_n, rho_n, solid_energy)
        self.energy0 = energy - work

    # -- what the outputs are handed ----------------------------------------------------
    def row_written(self):
        """A series row was written: the parts that report means over a row's interval
        start the next."""
        self.coupling.row_written()

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        """The solids' and the coupling's state, for a checkpoint (the fluid's state is
        the FluidState)."""
        out = {}
        for body in self.solids:
            out |= body.arrays()
        return out | self.coupling.arrays()

    def checkpoint_scalars(self) -> dict[str, float]:
        return {"energy0": self.energy0 if self.energy0 is not None else 0.0}

    def restore(self, arrays, scalars, t):
        """The solids', the coupling's and the ledger's state from a checkpoint at t."""
        self.energy0 = float(scalars["energy0"])
        for body in self.solids:
            body.restore(arrays, t)
        self.coupling.restore(arrays)

    def snapshot(self, state, vel_n, rho_n):
        """What a snapshot shows at t_n: the particles (positions, fields; None without
        water) and each solid (nodal positions, fields, cells)."""
        solids = [
            (
                b.positions(),
                {"displacement": b.displacement()},
                (b.structure.element.vtk_cell, b.mesh.elements),
            )
            for b in self.solids
        ]
        if self.scheme is None:
            return None, solids
        p = self.scheme.p
        fields = {
            "velocity": vel_n,
            "density": rho_n,
            "pressure": tait_pressure(rho_n, p.rho0, p.c0),
            "id": state.ids,
        }
        return (state.pos, fields), solids

    # -- the loop --------------------------------------------------------------------
    def run(self, out=None, force=False, resume=False, progress=None) -> Result:
        """Run to end_time. With `out`, write series, snapshots, checkpoints there."""
        from sphfem.output.runner import Outputs  # the loop drives outputs, physics does not

        case = self.case
        outputs = Outputs(self, out, force=force, resume=resume)
        state = outputs.start_state(self.state)
        if not resume:
            self.start_ledger(state)
        wall0 = time.perf_counter()
        steps0 = state.step
        self.laps.start()
        try:
            with one_blas_thread():  # the step's small linear algebra (sphfem.threads)
                while True:
                    kin = self.motion.kinematics(state.t)
                    finished = state.t >= case.end_time - 1e-12
                    fresh = outputs.measures_at(state.t, finished)
                    self.laps.lap("other")
                    fld, vel_n, rho_n, acc, drho, drift = self.fluid_rates(state, kin, fresh)
                    dt_max = self.time_step(vel_n, acc)
                    self.laps.lap("integration")
                    outputs.at_step(state, kin, fld, vel_n, rho_n, final=finished)
                    self.laps.lap("outputs")
                    if finished:
                        break
                    dt = land_on(outputs.next_event(case.end_time), state.t, dt_max)
                    state = self.advance(state, kin, vel_n, acc, drho, drift, dt)
                    outputs.after_step(state)
                    self.laps.lap("outputs")
                    if state.step == steps0 + 1:  # its own part: it compiles the loops
                        self.laps.fold("first step")
                    if progress is not None:
                        progress(state)
        except BaseException as exc:
            # every stop leaves its reason, time, step and place in status.json
            outputs.close(stop=exc, state=state)
            self.state = state
            raise
        wall = time.perf_counter() - wall0  # the loop's, which its parts add up to
        info = self.run_info()
        outputs.close(info=info)
        self.state = state
        return Result(
            series=outputs.series.arrays(),
            state=state,
            out=outputs.folder,
            wall_time=wall,
            steps=state.step - steps0,
            particles=len(state.mass),
            info=info,
        )

    def run_info(self) -> dict:
        """What the run's status.json and `sphfem run` report of its cost: the wall
        seconds of the loop's parts, the Numba threads and, with dual time stepping, its
        advection steps."""
        import numba

        # a run is deterministic for its input and its thread count: the count is kept
        info = {"wall_s_by_part": self.laps.shares(), "threads": numba.get_num_threads()}
        if self.fluid.dual:
            info["advection_steps"] = self.fluid.advection_steps
        return info


def run(case: Case, out=None, force=False, resume=False, progress=None) -> Result:
    """Run a case; see `Simulation.run`."""
    return Simulation(case).run(out=out, force=force, resume=resume, progress=progress)
