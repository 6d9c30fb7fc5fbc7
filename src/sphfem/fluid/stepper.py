"""The fluid's stepper: its state from step to step, its rates with the body forces, its
time step and its leap-frog update (the scheme: sphfem.simulation's docstring).

`FluidStepper` advances water; `NoFluid` stands in for it in a run without water (a
solid alone), so that the loop is the same for every run.
"""

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numba
import numpy as np

from sphfem.fluid.frozen import FrozenPairs, PairBuffers, acoustic_rates, frozen_pairs
from sphfem.fluid.leapfrog import kick_drift, max_norm, predict
from sphfem.motion import add_body_forces, frame_power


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


def empty_state() -> FluidState:
    """The state of a run without water: it only keeps the clock."""
    e1, e2 = np.zeros(0), np.zeros((0, 2))
    return FluidState(
        t=0.0, step=0, pos=e2, vel=e2, rho=e1, mass=e1, acc_prev=e2, drho_prev=e1,
        ids=np.zeros(0, dtype=np.int64), divr=e1,
    )  # fmt: skip


class FluidRates(NamedTuple):
    """The fluid at t_n: its field, predicted velocity and density, and its rates, body
    forces included."""

    field: object  # solver.ParticleField
    vel_n: np.ndarray
    rho_n: np.ndarray
    acc: np.ndarray
    drho: np.ndarray
    drift: Drift


class Advection(NamedTuple):
    """What dual time stepping keeps of its last advection step: the field, its ghosts
    and pairs (frozen), the fluid's positions and identities, div r, the time and the
    shifting's displacement then."""

    field: object  # solver.ParticleField
    ghosts: object  # solver.Ghosts
    pairs: FrozenPairs
    pos: np.ndarray
    ids: np.ndarray
    divr: np.ndarray
    t: float
    shift: np.ndarray


# The speed that bounds an advection step's span besides the particles' own, in c0: the
# sound speed is chosen some 10 times the flow's largest, and with frozen pairs nothing
# holds particles against drifting apart between advection steps (a resting tank whose
# pairs stayed frozen for 430 steps gained 0.69 J/m of kinetic energy; renewed every 45
# steps, none)
REFERENCE_SPEED = 0.1


class FluidStepper:
    """Water: the scheme's rates (solver.FluidScheme) with the tank frame's body forces,
    the CFL step and Monaghan's leap-frog. With `dual`, dual time stepping (docs/method.md
    section 2): a full rate evaluation (an advection step) only once a particle has moved
    `advection_reach` h since the last one, or a particle at c0/10 would have, and the
    acoustic rates over its frozen pairs (`sphfem.fluid.frozen`) in the steps between."""

    def __init__(self, scheme, motion, gravity, cfl, dual=False, advection_reach=0.25):
        self.scheme, self.motion, self.gravity, self.cfl = scheme, motion, gravity, cfl
        self.dual, self.advection_reach = dual, advection_reach
        self.advection: Advection | None = None
        self.pair_buffers = PairBuffers()  # what advection steps record their pairs into
        self.advection_steps = 0  # full rate evaluations taken (dual time stepping)

    def rates(self, state: FluidState, kin, blockers=None, fresh=False) -> FluidRates:
        """Field and rates at t_n, body forces included; `blockers`: the segments no pair
        sees across (solver.FluidScheme.rates). With dual time stepping, `fresh` asks for
        an advection step (a series row measures the field; a checkpoint restarts from
        one, so that a resumed run steps as the uninterrupted one)."""
        g, pv = self.gravity, self.motion.pivot
        vel_n, rho_n = state.predicted()
        body = self.motion.uniform_body_force(kin, g)
        if self.dual and not fresh and self.holds(state):
            adv = self.advection
            sch = self.scheme
            fld = sch.refreshed(adv.field, adv.ghosts, vel_n, rho_n, body)
            acc, drho, xsph = acoustic_rates(
                fld, adv.pairs, sch.grid.search, sch.pair_parameters, numba.get_num_threads()
            )
            # the advection step's shift, at each step as at single steps (its strength is
            # a step's): without it the paper's case's closest pair fell to 0.037 dx
            # (single steps: 0.117) and its surface parted from theirs (docs/performance.md)
            drift = Drift(xsph, adv.shift, adv.divr)
        else:
            fld, ghosts = self.scheme.field_and_ghosts(
                state.pos, vel_n, rho_n, state.mass, body, state.divr
            )
            blocking = self.scheme.blocking(fld, blockers)
            if self.dual:  # an advection step: the pair loop keeps its pairs
                rates, pairs = frozen_pairs(self.scheme, fld, blocking, self.pair_buffers)
            else:
                rates = self.scheme.rates(fld, blocking=blocking)
            acc, drho, xsph, shift, divr = rates
            drift = Drift(xsph, shift, divr)
            if self.dual:
                self.advection = Advection(
                    fld, ghosts, pairs, state.pos.copy(), state.ids, divr, state.t, shift
                )
                self.advection_steps += 1
        add_body_forces(acc, state.pos, vel_n, body[0], body[1], kin.omega, kin.alpha, pv[0], pv[1])
        return FluidRates(fld, vel_n, rho_n, acc, drho, drift)

    def holds(self, state: FluidState) -> bool:
        """Whether the last advection step's pairs still serve: the same particles in the
        same order (the cell order is renewed, water spilled, a run resumed: not), none
        moved farther than advection_reach h since, nor as long gone as a particle at
        REFERENCE_SPEED c0 takes for it."""
        adv = self.advection
        if adv is None or len(adv.ids) != len(state.ids):
            return False
        if adv.ids is not state.ids and not np.array_equal(adv.ids, state.ids):
            return False
        p = self.scheme.p
        reach = self.advection_reach * p.h
        if state.t - adv.t >= reach / (REFERENCE_SPEED * p.c0):
            return False
        return max_norm(state.pos - adv.pos) <= reach

    def time_step(self, vel_n, acc):
        """dt_n = C min(h / (c0 + |v|max), sqrt(h / |a|max)) (docs/method.md section 2)."""
        p = self.scheme.p
        vmax, amax = max_norm(vel_n), max_norm(acc)
        dt = p.h / (p.c0 + vmax)
        if amax > 0.0:
            dt = min(dt, math.sqrt(p.h / amax))
        return self.cfl * dt

    def frame_power(self, state, kin, vel_n):
        """The power of the tank frame's forces on the water (its energy ledger)."""
        g, pv = self.gravity, self.motion.pivot
        fx, fy = self.motion.uniform_body_force(kin, g)
        (gx, gy), (dgx, dgy) = self.motion.gravity_in_frame(kin, g)
        return frame_power(
            state.pos, vel_n, state.mass, fx - gx, fy - gy, kin.omega, kin.alpha, pv[0], pv[1],
            dgx, dgy,
        )  # fmt: skip

    def integrate(self, state: FluidState, acc, drho, drift: Drift, dt, power) -> FluidState:
        """r^{n+1}, v^{n+1/2}, rho^{n+1/2} from the rates at t_n; `power`: the frame's."""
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


class NoFluid:
    """The fluid stepper of a run without water: no rates, the solver's own time step, and
    a step that only moves the clock."""

    scheme = None
    dual = False
    advection_steps = 0

    def __init__(self, time_step):
        self.dt = time_step

    def rates(self, state, kin, blockers=None, fresh=False):
        return FluidRates(None, None, None, None, None, None)

    def time_step(self, vel_n, acc):
        return self.dt

    def frame_power(self, state, kin, vel_n):
        return 0.0

    def integrate(self, state, acc, drho, drift, dt, power):
        return replace(state, t=state.t + dt, step=state.step + 1, dt_prev=dt)
