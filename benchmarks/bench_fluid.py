"""Throughput of the fluid solver on the headline tank (no baffle).

0.30 m x 0.10 m of water at dx = 1.5 mm (13,400 particles) in the 0.30 x 0.20 m
tank, shaken as in the paper (10 mm, 2.4 Hz). The flow is first developed for
`--settle` simulated seconds (a tank at rest runs faster than a sloshing one:
its pair loop sees ordered particles and predictable branches); then, from
that same state, `--steps` steps of the run's own step functions are timed
with each thread count, best of `--repeats`. Prints particle-steps per second
and wall seconds per simulated second. The last line is
`particle_steps_per_s=<number> threads=<n> particles=<n>` for the last thread
count, for scripts.

    python benchmarks/bench_fluid.py [--settle 0.5] [--steps 300] [--threads 1 2] [--repeats 3]
"""

import argparse
import time
from pathlib import Path

import numba

from sphfem.case import load_case
from sphfem.simulation import Simulation
from sphfem.threads import one_blas_thread

HEADLINE = Path(__file__).resolve().parents[1] / "examples" / "headline_tank.toml"


def steps(sim, state, n):
    for _ in range(n):
        kin = sim.motion.kinematics(state.t)
        fld, vel_n, rho_n, acc, drho, xsph = sim.fluid_rates(state, kin)
        state = sim.advance(state, kin, vel_n, acc, drho, xsph, sim.time_step(vel_n, acc))
    return state


def measure(sim, state, n, threads, repeats):
    """Best of `repeats` timings of n steps from `state` (the machine is shared: the
    best is the least disturbed)."""
    numba.set_num_threads(threads)
    steps(sim, state, 5)  # warm-up
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        end = steps(sim, state, n)
        wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, end.t - state.t)
    wall, simulated = best
    particles = len(state.mass)
    return particles * n / wall, wall / simulated, simulated / n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--settle", type=float, default=0.5, help="simulated seconds before timing")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    case = load_case(HEADLINE)
    sim = Simulation(case)
    state = sim.state
    t0 = time.perf_counter()
    numba.set_num_threads(max(args.threads))
    while state.t < args.settle:
        state = steps(sim, state, 100)
    n = len(state.mass)
    print(
        f"case {HEADLINE.name}: {n} particles, dx = {case.resolution.spacing} m, "
        f"c0 = {case.sound_speed} m/s; flow developed to t = {state.t:.3f} s "
        f"in {time.perf_counter() - t0:.0f} s"
    )
    last = None
    for th in args.threads:
        rate, wps, dt = measure(sim, state, args.steps, th, args.repeats)
        print(
            f"threads={th}: particles={n} steps={args.steps} mean_dt={dt:.3e} s "
            f"particle_steps/s={rate:.3e} wall_s_per_sim_s={wps:.1f}"
        )
        last = (rate, th, n)
    print(f"particle_steps_per_s={last[0]:.4g} threads={last[1]} particles={last[2]}")


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
