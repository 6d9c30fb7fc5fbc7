"""Throughput of the fluid solver on the headline tank (no baffle).

0.30 m x 0.10 m of water at dx = 1.5 mm (13,200 particles) in the 0.30 x 0.20 m
tank, shaken as in the paper (10 mm, 2.4 Hz). Runs a fixed number of steps
with 1 and 2 Numba threads after a warm-up, and prints particle-steps per
second and wall seconds per simulated second. The last line is
`particle_steps_per_s=<number> threads=<n> particles=<n>` for the largest
thread count, for scripts.

    python benchmarks/bench_fluid.py [--steps 400] [--threads 1 2] [--repeats 3]
"""

import argparse
import time
from pathlib import Path

import numba

from sphfem.case import load_case
from sphfem.simulation import Simulation

HEADLINE = Path(__file__).resolve().parents[1] / "examples" / "headline_tank.toml"


def measure(case, steps, threads, repeats):
    """Best of `repeats` timings of `steps` steps (the machine is shared: the best is the
    least disturbed), continuing one run."""
    numba.set_num_threads(threads)
    sim = Simulation(case)
    state = sim.state
    # warm-up (compilation is cached, but the first calls still page in code)
    for _ in range(5):
        kin = sim.motion.kinematics(state.t)
        fld, vel_n, rho_n, acc, drho, xsph = sim.fluid_rates(state, kin)
        state = sim.integrate(state, acc, drho, xsph, sim.time_step(vel_n, acc), 0.0)
    best = None
    for _ in range(repeats):
        t_sim0 = state.t
        t0 = time.perf_counter()
        for _ in range(steps):
            kin = sim.motion.kinematics(state.t)
            fld, vel_n, rho_n, acc, drho, xsph = sim.fluid_rates(state, kin)
            dt = sim.time_step(vel_n, acc)
            power = sim.frame_power(state, kin, vel_n)
            state = sim.integrate(state, acc, drho, xsph, dt, power)
            sim.check(state)
        wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, state.t - t_sim0)
    wall, simulated = best
    n = len(state.mass)
    return n, n * steps / wall, wall / simulated, simulated / steps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    case = load_case(HEADLINE)
    print(f"case {HEADLINE.name}: dx = {case.resolution.spacing} m, c0 = {case.sound_speed} m/s")
    last = None
    for th in args.threads:
        n, rate, wps, dt = measure(case, args.steps, th, args.repeats)
        print(
            f"threads={th}: particles={n} steps={args.steps} mean_dt={dt:.3e} s "
            f"particle_steps/s={rate:.3e} wall_s_per_sim_s={wps:.1f}"
        )
        last = (rate, th, n)
    print(f"particle_steps_per_s={last[0]:.4g} threads={last[1]} particles={last[2]}")


if __name__ == "__main__":
    main()
