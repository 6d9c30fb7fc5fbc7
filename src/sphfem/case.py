"""Case files: a TOML description of one run, validated before any work starts.

A case is data. `load_case` reads the TOML, checks every field with pydantic
(unknown keys are errors, ranges are checked, record files must exist, water
must lie inside the tank) and returns a `Case`. Errors come as one `CaseError`
whose message names each offending field and the allowed range.
"""

import copy
import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from sphfem.coupling.methods import COUPLINGS

# the allowed [coupling] method values: the registry's keys
CouplingMethod = Literal[tuple(COUPLINGS)]


class CaseError(ValueError):
    """A case file that cannot be run; the message names the fields."""


class Strict(BaseModel):
    # NaN and inf are no measure of anything a case holds
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
Point = tuple[float, float]


class Tank(Strict):
    """The rigid tank: 0 <= x <= length, 0 <= y <= height in its own frame; its walls are
    free-slip mirrors."""

    length: Positive = Field(description="inner length L [m]; the tank is 0 <= x <= L")
    height: Positive = Field(description="inner height H [m]; 0 <= y <= H")
    lid: bool = Field(
        False, description="closed top wall (false: an open top, y = height is its rim)"
    )
    spill: Literal["stop", "remove"] = Field(
        "stop",
        description="water above the rim of an open tank: stop (the run stops there, saying "
        "when and where: the results of a tank that loses water are not those of the case "
        "asked for) or remove (the particles are taken out and counted in the series' "
        "spilled and spilled_mass, and the run goes on)",
    )


class Block(Strict):
    """A rectangle of water, filled with particles on a square lattice."""

    x: Point = Field(description="[low, high] extent along x [m]")
    y: Point = Field(description="[low, high] extent along y [m]")

    @field_validator("x", "y")
    @classmethod
    def _ordered(cls, v):
        if not v[0] < v[1]:
            raise ValueError(f"must be [low, high] with low < high, got {list(v)}")
        return v


class Fluid(Strict):
    """The water: weakly compressible, Tait's equation of state."""

    density: Positive = Field(1000.0, description="reference density rho0 [kg/m^3]")
    sound_speed: Annotated[float, Field(ge=1e-3)] | None = Field(
        None,
        description="c0 [m/s], at least 1 mm/s; default 10 sqrt(2 g H_water) (10x the "
        "fastest free fall); `sphfem check` warns below that",
    )
    blocks: list[Block] = Field(
        default_factory=list, description="rectangles of water (their union is filled)"
    )


class Resolution(Strict):
    """The particles' spacing and the kernel's smoothing length."""

    spacing: Positive = Field(description="particle spacing dx [m]")
    h_factor: Annotated[float, Field(ge=1.0, le=2.0)] = Field(
        1.33, description="smoothing length h = h_factor * dx"
    )


class Scheme(Strict):
    """WCSPH parameters (docs/method.md, the fluid); defaults follow the paper."""

    alpha: NonNegative = Field(0.2, description="linear artificial viscosity")
    beta: NonNegative = Field(1.0, description="quadratic artificial viscosity")
    eta2: Annotated[float, Field(gt=0.0, le=1.0)] = Field(0.001, description="eta^2 in mu_ij")
    xsph: Annotated[float, Field(ge=0.0, le=1.0)] = Field(0.05, description="XSPH epsilon")
    cfl: Annotated[float, Field(gt=0.0, le=1.0)] = Field(0.25, description="CFL number C")
    delta_sph: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        0.0, description="delta-SPH density diffusion (0 = off, as in the paper; 0.1 usual)"
    )
    kernel: Literal["cubic_spline", "wendland_c2"] = Field(
        "cubic_spline", description="smoothing kernel, support 2h (the paper's: cubic_spline)"
    )
    shifting: Literal["none", "delta_plus"] | None = Field(
        None,
        description="particle shifting against pairing (Sun et al. 2017's delta+-SPH, with "
        "the free-surface and solid-face treatment): none is the paper's scheme; not given: "
        "delta_plus for water coupled to solids by contact, none otherwise",
    )
    shifting_strength: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        0.1,
        description="S of the shift dr = -S h^2 sum_j [1 + R (W_ij/W(dx))^4] V_j grad W_ij "
        "per step (Sun et al.: 4 CFL Ma, 0.1 at CFL 0.25 and Ma 0.1)",
    )
    shifting_r: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        0.2, description="R, the shift's anti-clumping weight (Sun et al.: 0.2)"
    )
    time_stepping: Literal["single", "dual"] = Field(
        "single",
        description="single: every step evaluates all the rates; dual: dual time stepping, "
        "the neighbours and the shifting once an advection step, the acoustic terms over its "
        "frozen pairs in the steps between (faster; docs/performance.md gives its cost and "
        "accuracy)",
    )
    advection_reach: Annotated[float, Field(gt=0.0, le=0.5)] = Field(
        0.25,
        description="dual time stepping: a new advection step once a particle has moved "
        "this many h since the last, or once a particle at a tenth of the sound speed would "
        "have",
    )


class Harmonic(Strict):
    """A harmonic signal, optionally ramped in."""

    type: Literal["harmonic"] = Field(description="a harmonic signal")
    amplitude: float = Field(description="[m] for translation; the roll's unit for a roll")
    frequency: Positive = Field(description="[Hz]")
    phase: float = Field(0.0, description="[rad]; the signal is amplitude sin(2 pi f t + phase)")
    ramp: NonNegative = Field(0.0, description="duration of a smooth start [s]")


class Record(Strict):
    """A measured signal read from a text file, linear between its rows."""

    type: Literal["record"] = Field(description="a signal read from a file")
    file: Path = Field(description="text file of (time, value) rows; relative to the case file")
    quantity: Literal["displacement", "acceleration"] = Field(
        "displacement",
        description="what the values are: displacement (differentiated through a cubic "
        "spline) or acceleration (integrated exactly, piecewise linear)",
    )
    scale: float = Field(1.0, description="multiplies the values (e.g. mm to m)")
    time_column: Annotated[int, Field(ge=0)] = Field(0, description="column of the time [s]")
    value_column: Annotated[int, Field(ge=0)] = Field(1, description="column of the value")

    @field_validator("file")
    @classmethod
    def _exists(cls, v: Path, info: ValidationInfo):
        base = (info.context or {}).get("base_dir")
        path = v if v.is_absolute() or base is None else Path(base) / v
        if not path.is_file():
            raise ValueError(f"record file not found: {path}")
        return path.resolve()


Signal = Annotated[Harmonic | Record, Field(discriminator="type")]


class Roll(Strict):
    """Roll of the tank about a pivot fixed in it."""

    pivot: Point = Field(description="roll axis in tank coordinates [m]")
    unit: Literal["deg", "rad"] = Field("deg", description="unit of the signal's values")
    signal: Signal = Field(description="the roll angle: a harmonic or a record")


class Motion(Strict):
    """The tank's motion; the run is computed in the tank's frame (frame forces included)."""

    x: Signal | None = Field(None, description="horizontal motion of the tank; none: at rest")
    y: Signal | None = Field(None, description="vertical motion of the tank; none: at rest")
    roll: Roll | None = Field(None, description="roll about a pivot; none: no roll")


class Probes(Strict):
    """Where the series records pressure and the free surface (fixed in the tank)."""

    pressure: dict[str, Point] = Field(
        default_factory=dict,
        description="name = [x, y] [m]: pressure there, in the series as p_<name>",
    )
    surface: dict[str, float] = Field(
        default_factory=dict,
        description="name = x [m]: the free surface's height there, in the series as eta_<name>",
    )
    profile: Annotated[int, Field(ge=0, le=1000)] = Field(
        0,
        description="N > 1: the free surface's height at N points equally spaced across the "
        "tank, x_k = k L / (N - 1), in the series as eta_profile_<k> (the surface along the "
        "whole tank at every row); 0: none",
    )

    def surface_points(self, length: float) -> dict[str, float]:
        """Every free-surface probe, name -> x: the named ones, then the profile's."""
        n = self.profile
        profile = {f"profile_{k:03d}": k * length / (n - 1) for k in range(n)} if n > 1 else {}
        return {**self.surface, **profile}


class Initial(Strict):
    """The water's state at t = 0 (docs/method.md, the start)."""

    water: Literal["at_rest_in_tank", "at_rest_on_ground"] = Field(
        "at_rest_in_tank",
        description="at_rest_in_tank: the water moves with the tank at t = 0; "
        "at_rest_on_ground: it stands still while the tank already moves (in the tank's "
        "frame it starts with minus the tank's velocity), as in a code that moves its walls "
        "through still water; the same where the tank starts at rest (a ramped motion)",
    )
    perturbation: Annotated[float, Field(ge=0.0, le=0.01)] = Field(
        0.0,
        description="each particle's start moved by up to this many spacings dx along x "
        "and y, uniformly at random (0: the lattice itself); 1e-6 makes an ensemble's "
        "member: a change far below anything physical that a near-resonant flow still "
        "amplifies (`sphfem study --members`)",
    )
    seed: Annotated[int, Field(ge=0)] = Field(
        0, description="the perturbation's random seed: one member of an ensemble a seed"
    )


class Output(Strict):
    """What a run writes into its folder, and how often."""

    series_interval: Positive = Field(0.005, description="time between series rows [s]")
    snapshot_interval: NonNegative = Field(0.0, description="time between VTK files [s]; 0 = none")
    checkpoint_interval: NonNegative = Field(
        0.0, description="time between checkpoints [s]; 0 = none"
    )


class SolidMaterial(Strict):
    """St Venant-Kirchhoff material (docs/method.md, the solid)."""

    young: Positive = Field(description="Young's modulus E [Pa]")
    poisson: Annotated[float, Field(ge=0.0, lt=0.5)] = Field(0.3, description="Poisson's ratio nu")
    density: Positive = Field(7850.0, description="rho_s [kg/m^3]")
    plane: Literal["strain", "stress"] = Field(
        "strain", description="2D idealisation: plane strain (a wide plate) or plane stress"
    )


class PointLoad(Strict):
    """A force on the node nearest a point of the plate."""

    type: Literal["point"] = Field(description="a force at one node")
    at: Point = Field(description="the node nearest to this reference point [m]")
    force: Point = Field(description="(fx, fy) per unit width [N/m], fixed direction")


class PressureLoad(Strict):
    """A pressure on one face of the plate's mesh."""

    type: Literal["pressure"] = Field(description="a pressure on one face of the mesh")
    face: Literal["lower", "upper", "end", "start"] = Field(
        description="mesh face: lower/upper run along the plate, start/end across it"
    )
    pressure: float = Field(description="[Pa] pushing into the solid, on the reference geometry")


Load = Annotated[PointLoad | PressureLoad, Field(discriminator="type")]


MIN_ELEMENT_SIZE = 1e-6  # m: below it an element's Jacobian is lost to round-off


class Solid(Strict):
    """A rectangular elastic plate meshed with four-node quadrilaterals."""

    name: str = Field(
        pattern=r"^[A-Za-z_][A-Za-z0-9_]*$",
        description="names its series columns (<name>_ux_<point>, ...) and snapshots",
    )
    base: Point = Field(description="centre of the plate's start edge [m]")
    direction: Point = Field((0.0, 1.0), description="along the plate; (0, 1) = upward")
    length: Positive = Field(description="along the plate [m]")
    thickness: Positive = Field(description="across the plate [m]")
    elements_along: Annotated[int, Field(ge=1, le=10000)] = Field(
        50, description="quadrilaterals along the length"
    )
    elements_through: Annotated[int, Field(ge=1, le=100)] = Field(
        4, description="quadrilaterals through the thickness"
    )
    element: Literal["q4i", "q4"] = Field(
        "q4i",
        description="q4i: four-node quadrilateral with Wilson's incompatible modes, free of "
        "locking in bending; q4: the plain bilinear quadrilateral (the paper's), which locks "
        "in bending with few elements through a thin solid (docs/method.md, the solid)",
    )
    clamp: Literal["start", "end", "both", "none", "all"] = Field(
        "start",
        description="clamped edge(s): start (a cantilever baffle), both (a plate), none (free); "
        "all fixes every node (a rigid, immobile obstacle)",
    )
    material: SolidMaterial = Field(description="its elastic material")
    damping: NonNegative = Field(0.0, description="mu in C = mu M [1/s]")
    lumped_mass: bool = Field(
        False,
        description="row-sum (lumped) mass matrix instead of the consistent one: a solid "
        "lighter than the water's particles needs it under contact (docs/soft_baffles.md)",
    )
    points: dict[str, Point] = Field(
        default_factory=dict, description="name -> reference point; records its displacement"
    )
    loads: list[Load] = Field(default_factory=list, description="loads of its own")

    @model_validator(mode="after")
    def _elements_resolvable(self):
        for what, size in (
            ("length", self.length / self.elements_along),
            ("thickness", self.thickness / self.elements_through),
        ):
            if size < MIN_ELEMENT_SIZE:
                raise ValueError(
                    f"{what} = {getattr(self, what):g} m makes elements {size:.3g} m across; "
                    f"allowed: at least {MIN_ELEMENT_SIZE:g} m (length / elements_along, "
                    "thickness / elements_through)"
                )
        return self

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, v):
        norm = math.hypot(*v)  # no overflow where a squared length would have one
        if norm == 0.0:
            raise ValueError("must not be the zero vector")
        return (v[0] / norm, v[1] / norm)  # only its direction counts


class Coupling(Strict):
    """How the water touches the solids (docs/method.md, the coupling)."""

    method: CouplingMethod = Field(
        "contact",
        description="; ".join(f"{name}: {c.summary}" for name, c in COUPLINGS.items()),
    )
    contact: Literal["frictionless", "no_slip"] = Field(
        "frictionless",
        description="frictionless: normal contact only (the paper); no_slip: an invader also "
        "leaves with the surface's tangential velocity",
    )
    gap: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        0.0,
        description="distance the contact holds particles off a solid's faces, in fluid "
        "spacings: 0 (the paper's) holds them on the faces; 0.5 keeps the first layer half "
        "a spacing off, where it starts. Experimental: 0.5 runs soft baffles that 0 does "
        "not and keeps a resting column at rest, but is several times slower where water "
        "rests on a face, and fails two of the coupling's tests by small margins "
        "(docs/method.md, the coupling)",
    )


class StructuralSolver(Strict):
    """The solids' time integration: Wilson-theta (docs/method.md, the solid)."""

    theta: Annotated[float, Field(ge=1.37, le=2.0)] = Field(
        1.42, description="Wilson theta; >= 1.37 is unconditionally stable"
    )
    iterations: Annotated[int, Field(ge=0, le=50)] = Field(
        0, description="Newton iterations on equilibrium at t + theta dt"
    )
    time_step: Positive | None = Field(None, description="dt of a case without fluid [s]")


class Case(Strict):
    name: str = Field("case", description="the case's name, printed at the start of a run")
    end_time: Positive = Field(description="simulated time [s]")
    gravity: NonNegative = Field(9.81, description="[m/s^2], acting along -y of the tank at rest")
    tank: Tank = Field(description="the rigid tank, in whose frame the run is computed")
    fluid: Fluid = Field(Fluid(), description="the water")
    resolution: Resolution | None = Field(None, description="required with water")
    solids: list[Solid] = Field(default_factory=list, description="elastic plates")
    solver: StructuralSolver = Field(StructuralSolver(), description="the solids' time stepping")
    coupling: Coupling = Field(Coupling(), description="how water and solids interact")
    scheme: Scheme = Field(Scheme(), description="the SPH scheme's parameters")
    motion: Motion = Field(Motion(), description="the tank's motion")
    probes: Probes = Field(Probes(), description="pressures and free-surface heights to record")
    output: Output = Field(Output(), description="what a run writes, and how often")
    initial: Initial = Field(Initial(), description="the water's state at t = 0")

    @model_validator(mode="after")
    def _geometry(self):
        L, H = self.tank.length, self.tank.height
        problems = _solid_problems(self) + _motion_problems(self)
        if not self.fluid.blocks:
            if not self.solids:
                problems.append("fluid.blocks and solids: the case has neither water nor a solid")
            elif self.solver.time_step is None:
                problems.append("solver.time_step: required for a case without fluid")
            if problems:
                raise ValueError("; ".join(problems))
            return self
        if self.resolution is None:
            raise ValueError("resolution: required for a case with fluid")
        dx = self.resolution.spacing

        for k, b in enumerate(self.fluid.blocks):
            for axis, (lo, hi), top in (("x", b.x, L), ("y", b.y, H)):
                if lo < 0 or hi > top:
                    problems.append(
                        f"fluid.blocks[{k}].{axis} = {[lo, hi]}: water outside the tank, "
                        f"allowed 0 <= {axis} <= {top}"
                    )
            if min(b.x[1] - b.x[0], b.y[1] - b.y[0]) < dx:
                problems.append(f"fluid.blocks[{k}]: thinner than one spacing dx = {dx}")
        if dx > min(L, H) / 4:
            problems.append(
                f"resolution.spacing = {dx}: too coarse, allowed 0 < dx <= {min(L, H) / 4}"
            )
        if self.solids:
            problems += COUPLINGS[self.coupling.method].case_problems(self)
        for name, (x, y) in self.probes.pressure.items():
            if not (0 <= x <= L and 0 <= y <= H):
                problems.append(
                    f"probes.pressure.{name} = {[x, y]}: outside the tank [0, {L}] x [0, {H}]"
                )
            for k, s in enumerate(self.solids):
                if _depth_inside(s, (x, y)) > 1e-9 * s.length:
                    problems.append(
                        f"probes.pressure.{name} = {[x, y]}: inside solids[{k}] ({s.name}); "
                        "allowed: in the water or on a solid's face"
                    )
        if self.probes.profile == 1:
            problems.append("probes.profile = 1: allowed 0 (none) or at least 2 points")
        for name, x in self.probes.surface.items():
            if not 0 <= x <= L:
                problems.append(
                    f"probes.surface.{name} = {x}: outside the tank, allowed 0 <= x <= {L}"
                )
        if problems:
            raise ValueError("; ".join(problems))
        return self

    # Derived quantities -------------------------------------------------
    @property
    def shifting(self) -> str:
        """The particle shifting the run uses: [scheme] shifting, or its default."""
        if self.scheme.shifting is not None:
            return self.scheme.shifting
        if self.solids and self.fluid.blocks:  # the coupling's (coupling.methods)
            return COUPLINGS[self.coupling.method].default_shifting
        return "none"

    def warnings(self) -> list[str]:
        """What in a valid case is likely not what its author meant (printed by
        `sphfem check` and at the start of `sphfem run`)."""
        return sound_speed_warnings(self) + self_weight_warnings(self)

    @property
    def shifting_coefficient(self) -> float:
        """S of the shifting, 0 for none."""
        return self.scheme.shifting_strength if self.shifting == "delta_plus" else 0.0

    @property
    def h(self) -> float:
        return self.resolution.h_factor * self.resolution.spacing

    @property
    def water_height(self) -> float:
        return max((b.y[1] for b in self.fluid.blocks), default=0.0)

    @property
    def free_fall_speed(self) -> float:
        """sqrt(2 g H_water): the fastest the water moves falling its own height (g at
        least 1e-12 m/s^2, so that a case without gravity keeps a sound speed)."""
        return math.sqrt(2.0 * max(self.gravity, 1e-12) * self.water_height)

    @property
    def sound_speed(self) -> float:
        if self.fluid.sound_speed is not None:
            return self.fluid.sound_speed
        return 10.0 * self.free_fall_speed

    def resolved(self) -> dict:
        """The case with every default filled in, as plain data (TOML-writable)."""
        data = self.model_dump(mode="json", exclude_none=True)
        if self.fluid.blocks:
            data["fluid"]["sound_speed"] = self.sound_speed
            data["scheme"]["shifting"] = self.shifting
        return data


def _motion_problems(case) -> list[str]:
    problems = []
    for axis in ("x", "y"):
        sig = getattr(case.motion, axis)
        if isinstance(sig, Record):
            problems += _record_problems(sig, f"motion.{axis}", case.end_time)
    if case.motion.roll is not None and isinstance(case.motion.roll.signal, Record):
        problems += _record_problems(case.motion.roll.signal, "motion.roll.signal", case.end_time)
    return problems


def sound_speed_warnings(case) -> list[str]:
    """A sound speed below 10 times the fastest free fall, sqrt(2 g H), lets the water
    compress by more than about 1 % ((v / c0)^2) where it falls from its full height:
    weakly compressible SPH then no longer stands for a liquid (docs/method.md)."""
    fall, c0 = case.free_fall_speed, case.sound_speed
    if fall == 0.0 or c0 >= 10.0 * fall:
        return []
    return [
        f"fluid.sound_speed = {c0:g} m/s is below 10 sqrt(2 g H) = {10.0 * fall:.3g} m/s "
        f"(H = {case.water_height:g} m of water): the water may compress by "
        f"{100.0 * min(1.0, (fall / c0) ** 2):.3g} % where it falls that far"
    ]


# Greenhill (1881): a cantilever column of weight q per length buckles under it when
# q L^3 / EI exceeds 7.837 (Timoshenko & Gere, Theory of Elastic Stability, 2.10)
GREENHILL = 7.837


def self_weight_buckling_height(solid: "Solid", gravity: float) -> float:
    """The height [m] above which a plate standing on its clamped edge buckles under its
    own weight (dry: no buoyancy), by Greenhill's formula with EI = E t^3/12 per width
    (divided by 1 - nu^2 in plane strain) and q = rho g t."""
    m = solid.material
    stiffness = m.young * solid.thickness**2 / 12.0
    if m.plane == "strain":
        stiffness /= 1.0 - m.poisson**2
    return (GREENHILL * stiffness / (m.density * gravity)) ** (1.0 / 3.0)


def self_weight_warnings(case) -> list[str]:
    """A warning for each solid clamped at one end that its own weight, along its length
    towards the clamp, would buckle (Greenhill): such a baffle collapses before the water
    moves (sloshing with a soft baffle: choose a lighter material)."""
    out = []
    for k, s in enumerate(case.solids):
        if s.clamp not in ("start", "end") or case.gravity == 0.0:
            continue
        d = np.asarray(s.direction, dtype=float)
        up = d[1] / np.hypot(*d) * (1.0 if s.clamp == "start" else -1.0)
        if up <= 0.0:  # hanging from its clamp, or lying: weight does not compress it
            continue
        critical = self_weight_buckling_height(s, case.gravity * up)
        if s.length > critical:
            out.append(
                f"solids[{k}] ({s.name}): {1e3 * s.length:.4g} mm standing on its clamp "
                f"buckles under its own weight above {1e3 * critical:.3g} mm (Greenhill, dry, "
                f"E = {s.material.young:.3g} Pa, density {s.material.density:.4g} kg/m^3): "
                f"it stands with solids.{k}.material.density below "
                f"{s.material.density * (critical / s.length) ** 3:.4g} kg/m^3"
            )
    return out


def _solid_problems(case) -> list[str]:

    problems = []
    L, H = case.tank.length, case.tank.height
    names = [s.name for s in case.solids]
    if len(set(names)) != len(names):
        problems.append(f"solids: names must be unique, got {names}")
    for k, s in enumerate(case.solids):
        if any(
            not (-1e-12 <= c[0] <= L + 1e-12 and -1e-12 <= c[1] <= H + 1e-12)
            for c in _plate_corners(s)
        ):
            problems.append(
                f"solids[{k}] ({s.name}): the plate leaves the tank [0, {L}] x [0, {H}]"
            )
        if s.thickness > s.length:
            problems.append(f"solids[{k}].thickness = {s.thickness}: larger than its length")
        # a point or a point load goes to the node nearest to it: one off the plate would
        # silently record or load a node far from where it was asked for
        reach = 0.5 * min(s.length / s.elements_along, s.thickness / s.elements_through)
        named = [(f"points.{name}", at) for name, at in s.points.items()]
        named += [(f"loads[{j}].at", ld.at) for j, ld in enumerate(s.loads) if ld.type == "point"]
        for field, at in named:
            off = _distance_to_plate(s, at)
            if off > reach:
                problems.append(
                    f"solids[{k}].{field} = {list(at)}: {off:.3g} m off the plate; allowed: "
                    f"on it, within {reach:.3g} m (half an element)"
                )
    # the contact acts between water and solids, not between solids: they may touch
    # (a gate hanging from its support), not overlap
    for k, a in enumerate(case.solids):
        for j, b in enumerate(case.solids[:k]):
            if _plates_overlap(a, b):
                problems.append(
                    f"solids[{k}] ({a.name}) overlaps solids[{j}] ({b.name}): solids may "
                    "touch but not overlap (there is no contact between solids)"
                )
    return problems


def _plate_axes(s):
    """(base, unit vector along the plate, unit normal) of a solid plate."""
    d = np.asarray(s.direction, dtype=float) / math.hypot(*s.direction)
    return np.asarray(s.base, dtype=float), d, np.array([-d[1], d[0]])


def _plate_corners(s):
    base, d, n = _plate_axes(s)
    return [base + a * s.length * d + b * 0.5 * s.thickness * n for a in (0, 1) for b in (-1, 1)]


def _plate_coordinates(s, point):
    """(along the plate from its base, distance across from its mid-line) of `point`."""
    base, d, n = _plate_axes(s)
    rel = np.asarray(point, dtype=float) - base
    return rel @ d, abs(rel @ n)


def _distance_to_plate(s, point):
    """Distance from `point` to the plate's rectangle (0 on or inside it)."""
    along, across = _plate_coordinates(s, point)
    return math.hypot(max(0.0, -along, along - s.length), max(0.0, across - 0.5 * s.thickness))


def _depth_inside(s, point):
    """How deep `point` lies inside the plate (0 or less: on its boundary or outside)."""
    along, across = _plate_coordinates(s, point)
    return min(along, s.length - along, 0.5 * s.thickness - across)


def _plates_overlap(a, b):
    """Whether two plates share area (separating axes: the rectangles' four edge
    directions); touching along an edge or at a corner is not overlap."""
    ca, cb = np.array(_plate_corners(a)), np.array(_plate_corners(b))
    tol = 1e-9 * max(a.length, b.length)
    for axis in (*_plate_axes(a)[1:], *_plate_axes(b)[1:]):
        pa, pb = ca @ axis, cb @ axis
        if min(pa.max(), pb.max()) - max(pa.min(), pb.min()) <= tol:
            return False
    return True


def _record_problems(rec: Record, where: str, end_time: float) -> list[str]:

    from sphfem.motion import read_record

    try:
        t, _ = read_record(rec.file, rec.time_column, rec.value_column)
    except (ValueError, IndexError) as exc:
        return [f"{where}.file: {exc}"]
    if t[-1] < end_time:
        return [f"{where}.file: record ends at t = {t[-1]:g} s, before end_time = {end_time:g} s"]
    return []


def _format_errors(exc: ValidationError, source: str) -> str:
    lines = [f"invalid case {source}:"]
    for err in exc.errors():
        loc = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in err["loc"])
        loc = loc.replace(".[", "[")
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        lines.append(f"  {loc or '(case)'}: {msg}")
    return "\n".join(lines)


def case_from_dict(data: dict, base_dir: Path | str | None = None, source: str = "") -> Case:
    """Validate plain data as a case; relative record paths are taken from base_dir."""
    try:
        return Case.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise CaseError(_format_errors(exc, source)) from None


def load_case(path: str | Path, overrides: dict | None = None, settings=None) -> Case:
    """Read and validate a TOML case file. `overrides` are merged on top (nested dicts),
    then `settings` (KEY=VALUE texts, see `apply_settings`) applied."""
    path = Path(path)
    if not path.is_file():
        raise CaseError(f"case file not found: {path}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"invalid case {path}: not valid TOML: {exc}") from None
    if overrides:
        data = merge(data, overrides)
    if settings:
        data = apply_settings(data, settings)
    return case_from_dict(data, base_dir=path.parent, source=str(path))


def split_setting(item: str) -> tuple[str, str]:
    """(dotted key, value text) of one KEY=VALUE setting."""
    key, sep, text = (part.strip() for part in item.partition("="))
    if not sep or not key:
        raise CaseError(f"--set takes KEY=VALUE (a dotted key of the case file), not {item!r}")
    return key, text


def apply_settings(data: dict, settings) -> dict:
    """The case data with KEY=VALUE settings applied (the command line's --set), as new
    data. KEY is a dotted path through the case's tables and arrays of tables
    (solids.0.material.young), VALUE a TOML value (1e9, "stress", [0.1, 0.2]). A key
    that the case does not know is left for the validation to name."""
    out = copy.deepcopy(data)
    for item in settings:
        key, text = split_setting(item)
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError as exc:
            raise CaseError(f"--set {key}: {text!r} is not a TOML value ({exc})") from None
        parts = key.split(".")
        node = out
        for depth, part in enumerate(parts):
            where = ".".join(parts[:depth]) or "the case"
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise CaseError(
                        f"--set {key}: {where} holds {len(node)} "
                        f"{'entry' if len(node) == 1 else 'entries'}, allowed indices "
                        f"0 to {len(node) - 1}"
                    )
                part = int(part)
            elif not isinstance(node, dict):
                raise CaseError(f"--set {key}: {where} is a value, not a table")
            if depth == len(parts) - 1:
                node[part] = value
            else:
                node = node[part] if isinstance(node, list) else node.setdefault(part, {})
    return out


def merge(base: dict, extra: dict) -> dict:
    """Nested dict update, returning a new dict."""
    out = dict(base)
    for k, v in extra.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def lattice_points(case: Case) -> np.ndarray:
    """Particle centres of the fluid blocks: a square lattice of spacing dx.

    The lattice is aligned with the tank walls (centres dx/2 from a wall), so
    that mirror ghosts continue it; a point covered by two blocks is kept once.
    """
    dx = case.resolution.spacing
    pts = []
    for b in case.fluid.blocks:
        i0, i1 = round(b.x[0] / dx), round(b.x[1] / dx)
        j0, j1 = round(b.y[0] / dx), round(b.y[1] / dx)
        ii, jj = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1), indexing="xy")
        pts.append(np.stack([ii.ravel(), jj.ravel()], axis=1))
    cells = np.unique(np.concatenate(pts), axis=0)
    # sort row by row (y, then x) for a readable particle numbering
    cells = cells[np.lexsort((cells[:, 0], cells[:, 1]))]
    return (cells + 0.5) * dx
