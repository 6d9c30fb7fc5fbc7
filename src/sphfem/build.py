"""From a case (its data, sphfem.case) to the runtime parts of a run, in one place: the
tank's motion, the fluid's scheme and stepper, its initial state, the solids and the
coupling. The physics modules never read the case schema; this module does.
"""

import math
from dataclasses import replace

import numpy as np

from sphfem.case import Case, Harmonic, Record, lattice_points
from sphfem.coupling.contact import find_invaders
from sphfem.coupling.methods import COUPLINGS, Uncoupled
from sphfem.fluid.eos import density_from_pressure
from sphfem.fluid.kernel import KERNELS
from sphfem.fluid.solver import FluidParameters, FluidScheme
from sphfem.fluid.stepper import FluidState, FluidStepper, NoFluid, empty_state
from sphfem.motion import HarmonicSignal, RecordSignal, TankMotion, ZeroSignal, read_record
from sphfem.solid.body import SolidBody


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


def fluid_stepper_from_case(case: Case, motion: TankMotion):
    """The water's stepper, or NoFluid for a case without water."""
    if not case.fluid.blocks:
        return NoFluid(case.solver.time_step)
    s = case.scheme
    return FluidStepper(
        scheme_from_case(case), motion, case.gravity, s.cfl,
        dual=s.time_stepping == "dual", advection_reach=s.advection_reach,
    )  # fmt: skip


def initial_state(case: Case) -> FluidState:
    """Particles on the lattice, at rest, with hydrostatic density below each block's top."""
    if not case.fluid.blocks:  # a solid-only case: the state only keeps the clock
        return empty_state()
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


def perturbed_start(case: Case, state: FluidState, motion: TankMotion) -> FluidState:
    """The state as [initial] asks: each particle moved by up to `perturbation` dx along
    x and y (uniform, from `seed`: an ensemble's member), and, for water at rest on the
    ground, the velocity it has in the tank's frame while the tank already moves:
    u = -R^T v_tank - omega z x (r - pivot). Applied after the water is cleared of the
    solids, so that a member keeps the same particles."""
    init = case.initial
    n = len(state.mass)
    if not n or (init.perturbation == 0.0 and init.water == "at_rest_in_tank"):
        return state
    pos, vel = state.pos.copy(), state.vel.copy()
    if init.perturbation > 0.0:
        rng = np.random.default_rng(init.seed)
        pos += rng.uniform(-1.0, 1.0, size=(n, 2)) * init.perturbation * case.resolution.spacing
    if init.water == "at_rest_on_ground":
        k = motion.kinematics(0.0)
        c, s = math.cos(k.theta), math.sin(k.theta)
        px, py = motion.pivot
        vel[:, 0] -= c * k.vx + s * k.vy - k.omega * (pos[:, 1] - py)
        vel[:, 1] -= -s * k.vx + c * k.vy + k.omega * (pos[:, 0] - px)
    return replace(state, pos=pos, vel=vel)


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


def solids_from_case(case: Case, motion: TankMotion) -> list[SolidBody]:
    """The case's solids, each started in equilibrium with its loads at t = 0."""
    solids = [SolidBody(spec, case.solver, case.tank) for spec in case.solids]
    kin0 = motion.kinematics(0.0)
    for body in solids:
        body.start(motion, kin0, case.gravity)
    return solids


def water_clear_of_solids(case: Case, state: FluidState, solids) -> FluidState:
    """The water blocks minus the solids: a particle's square of side dx may not overlap a
    solid, so none starts closer than dx/2 to one (or on its face)."""
    if not solids or not len(state.mass):
        return state
    keep = np.ones(len(state.mass), dtype=bool)
    for body in solids:
        keep &= clear_of(body, state.pos, 0.5 * case.resolution.spacing)
    return state.reordered(np.nonzero(keep)[0])


def coupling_from_case(case: Case, solids):
    """The coupling of [coupling] method (coupling.methods.COUPLINGS); Uncoupled where the
    run has no water or no solid."""
    if not solids or not case.fluid.blocks:
        return Uncoupled(case.coupling, solids)
    method = COUPLINGS[case.coupling.method]
    return method(case.coupling, solids, spacing=case.resolution.spacing, h=case.h)
