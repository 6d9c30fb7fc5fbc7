"""What a case will cost before it runs: particles, elements, memory, time step, wall time.

`estimate(case)` computes it from the case alone (nothing is allocated), `check_fits`
refuses a case that cannot fit in this machine's memory, naming `resolution.spacing`
and the smallest spacing that would fit.
"""

import math
import os
from dataclasses import dataclass
from pathlib import Path

from sphfem.case import Case, CaseError

# Resident memory a particle costs: 520-560 bytes measured (the growth of the peak RSS
# from 30,000 to 480,000 particles of the headline tank, with and without its baffle,
# over the first steps), doubled for a disordered flow's longer neighbour lists.
BYTES_PER_PARTICLE = 1100
# The interpreter with NumPy, SciPy, Numba's compiled code and the run's buffers:
# 210-290 MB measured at 7,500-120,000 particles.
BASE_BYTES = 300e6
# The leap-frog's step in a developed flow against CFL h / c0 (0.88 measured over the
# headline case's 5 s at dx = 1.5 mm: 159,172 steps).
STEP_FRACTION = 0.88
# Throughput range for the wall-time estimate, particle-steps per second: the headline
# case measured 0.6e6-1.2e6 per second with 1-2 threads on a 2.0 GHz Xeon and 2e6-3.4e6
# on a faster 2-core machine (docs/performance.md).
RATE_RANGE = (0.6e6, 3.4e6)
# What a machine's first run spends compiling the loops before its first step, which
# later runs load from Numba's cache: 93-114 s for the paper's case on a 2.0 GHz EPYC
# (benchmarks/bench_compile.py, docs/performance.md)
FIRST_RUN_COMPILING = "1-2 minutes"


@dataclass(frozen=True)
class Estimate:
    particles: int  # an upper bound: the water blocks' lattices, solids not cut out
    elements: int
    memory_bytes: float
    time_step: float | None  # s, the first step (fluid) or the solver's (solid only)
    steps: int
    wall_seconds: tuple[float, float]  # fastest, slowest

    def lines(self) -> list[str]:
        parts = [f"{self.particles:,} particles" if self.particles else "no water"]
        if self.elements:
            parts.append(f"{self.elements:,} solid elements")
        lo, hi = self.wall_seconds
        out = [
            ", ".join(parts) + f"; memory about {_size(self.memory_bytes)}",
            f"time step about {self.time_step:.3g} s, about {self.steps:,} steps",
        ]
        if self.particles:
            out.append(
                f"wall time about {_duration(lo)} to {_duration(hi)} "
                f"(at {RATE_RANGE[1] / 1e6:.2g} to {RATE_RANGE[0] / 1e6:.2g} million "
                f"particle-steps/s), and on a machine's first run {FIRST_RUN_COMPILING} compiling"
            )
        return out


def lattice_count(case: Case) -> int | float:
    """The particles the water blocks' lattices hold (overlaps counted twice)."""
    if not case.fluid.blocks:
        return 0
    dx = case.resolution.spacing
    n = 0
    for b in case.fluid.blocks:
        nx = round(b.x[1] / dx) - round(b.x[0] / dx)
        ny = round(b.y[1] / dx) - round(b.y[0] / dx)
        n += max(nx, 0) * max(ny, 0)
    return n if n < 2**62 else math.inf  # beyond any machine (a spacing of 1e-300 m)


def solid_bytes(case: Case) -> float:
    """The solids' matrices: the band storages of K, M and the factor, with the element
    work arrays (nodes numbered through the thickness: half-bandwidth 2 (through + 2))."""
    total = 0.0
    for s in case.solids:
        nodes = (s.elements_along + 1) * (s.elements_through + 1)
        band = 2 * (s.elements_through + 2) + 1
        total += 8.0 * (2 * nodes) * band * 8 + 4096.0 * s.elements_along * s.elements_through
    return total


def estimate(case: Case) -> Estimate:
    n = lattice_count(case)
    elements = sum(s.elements_along * s.elements_through for s in case.solids)
    memory = BASE_BYTES + BYTES_PER_PARTICLE * n + solid_bytes(case)
    if n:
        dt = case.scheme.cfl * case.h / case.sound_speed
        steps = math.ceil(case.end_time / (STEP_FRACTION * dt))
    else:
        dt = case.solver.time_step
        steps = math.ceil(case.end_time / dt)
    work = n * steps
    wall = (work / RATE_RANGE[1], work / RATE_RANGE[0])
    return Estimate(n, elements, memory, dt, steps, wall)


def machine_memory() -> tuple[float, float | None]:
    """(physical memory, memory available now or None where unknown), bytes."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    available = None
    meminfo = Path("/proc/meminfo")
    if meminfo.is_file():
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                available = 1024.0 * float(line.split()[1])
    return float(total), available


def check_fits(case: Case, total: float | None = None) -> Estimate:
    """The case's estimate; a CaseError naming resolution.spacing (or the solid's mesh)
    if it cannot fit in `total` bytes (this machine's memory by default)."""
    est = estimate(case)
    if total is None:
        total = machine_memory()[0]
    if est.memory_bytes <= total:
        return est
    fluid = BYTES_PER_PARTICLE * est.particles
    room = total - BASE_BYTES - solid_bytes(case)
    if fluid > 0 and room > 0:
        # the spacing at which the blocks' lattices would fill the room
        area = sum((b.x[1] - b.x[0]) * (b.y[1] - b.y[0]) for b in case.fluid.blocks)
        dx = math.sqrt(BYTES_PER_PARTICLE * area / room)
        raise CaseError(
            f"resolution.spacing = {case.resolution.spacing:g}: {est.particles:,.0f} particles "
            f"need about {_size(est.memory_bytes)}, more than this machine's "
            f"{_size(total)}; allowed: spacing >= {_round_up(dx):g} m"
        )
    raise CaseError(
        f"solids: {est.elements:,} elements need about {_size(est.memory_bytes)}, more than "
        f"this machine's {_size(total)}; allowed: fewer solids.N.elements_along or "
        "elements_through"
    )


def _round_up(x: float) -> float:
    """x rounded up to 2 significant digits."""
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.ceil(x / scale) * scale


def _size(b: float) -> str:
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= f:
            return f"{b / f:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 2 * 86400:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.0f} days"
