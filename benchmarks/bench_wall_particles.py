"""Cost of the wall-particle terms (coupling method wall_particles) in the paper's tank.

Develops examples/headline_baffle.toml (wall particles, dx = 1.5 mm) for `--settle`
simulated seconds, then times `water_wall_forces` (the wall particles' kinematics,
pressures, the water's rates and the walls' reactions) on that state, best of
`--repeats` rounds of 200 calls, and prints microseconds per call with the particle
counts and the thread count.

    python benchmarks/bench_wall_particles.py [--settle 0.05] [--threads 1]
"""

import argparse
import time

import numba
from bench_coupled import EXAMPLES, developed

from sphfem import load_case
from sphfem.coupling.wall_particles import water_wall_forces
from sphfem.threads import one_blas_thread


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--settle", type=float, default=0.05)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    case = load_case(EXAMPLES / "headline_baffle.toml", {"coupling": {"method": "wall_particles"}})
    sim, state = developed(case, args.settle)
    solid = sim.solids[0]
    asm = solid.structure.asm
    x = solid.mesh.nodes + solid.displacement()
    v = asm.expand(solid.state.v).reshape(-1, 2)
    a = asm.expand(solid.state.a).reshape(-1, 2)
    kin = sim.motion.kinematics(state.t)
    vel_n, rho_n = state.predicted()
    body = sim.motion.uniform_body_force(kin, sim.case.gravity)
    walls = sim.coupling.walls[0]
    call = (walls, x, v, a, state.pos, vel_n, rho_n, state.mass, body, sim.scheme.p)
    near = water_wall_forces(*call)[0]
    best = float("inf")
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(200):
            water_wall_forces(*call)
        best = min(best, (time.perf_counter() - t0) / 200)
    print(
        f"water_wall_forces: wall_particles={len(walls.seg)} water_near={len(near)} "
        f"particles={len(state.mass)} threads={args.threads} us_per_call={1e6 * best:.1f}"
    )


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
