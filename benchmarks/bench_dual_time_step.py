"""Dual time stepping against single: the paper's tank with its baffle, in turns.

Develops examples/headline_baffle.toml (dx = 1.5 mm, 13,292 particles, the contact with
shifting) for `--settle` simulated seconds (or takes the state bench_coupled.py keeps in
`--states`), then, from that same state each round, runs `--steps` steps with
`[scheme] time_stepping` single and dual in turn, `--repeats` rounds, and prints each
one's median cost a step, wall seconds per simulated second, particle-steps per second
and, for dual, the share of its steps that were advection steps (full rate evaluations).
It also times, with 1 thread, the acoustic rates over the frozen pairs
(`sphfem.fluid.frozen`) against the pair loop on the same field, and the pair loop that
records its pairs (an advection step's).
What dual time stepping changes in the results is in docs/performance.md.

The last line reads `dual_over_single=<the single step's median cost over dual's>`.

    python benchmarks/bench_dual_time_step.py [--steps 200] [--repeats 5] [--threads 2]
        [--settle 0.3] [--states DIR]
"""

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_coupled import developed_once, restore_solids, run_steps, time_once  # noqa: E402

from sphfem.fluid.frozen import PairBuffers, acoustic_rates, frozen_pairs  # noqa: E402
from sphfem.threads import one_blas_thread  # noqa: E402


def loop_costs(sim, state, repeats, calls=10):
    """ms a call with 1 thread, best of `repeats` rounds in turns: the pair loop (the
    case's, with shifting), the same recording its pairs, the acoustic rates over them."""
    sch = sim.scheme
    kin = sim.motion.kinematics(state.t)
    vel_n, rho_n = state.predicted()
    body = sim.motion.uniform_body_force(kin, sim.case.gravity)
    fld = sch.field(state.pos, vel_n, rho_n, state.mass, body, state.divr)
    segments = sim.blocking_segments()
    blocking = sch.blocking(fld, segments)
    grid, prm = sch.grid.search, sch.pair_parameters
    buffers = PairBuffers()
    _, pairs = frozen_pairs(sch, fld, blocking)
    parts = {
        "pair loop": lambda: sch.rates(fld, segments),
        "pair loop recording its pairs": lambda: frozen_pairs(sch, fld, blocking, buffers),
        "acoustic rates": lambda: acoustic_rates(fld, pairs, grid, prm, 1),
    }
    for f in parts.values():
        f()  # compiled before timing
    best = dict.fromkeys(parts, np.inf)
    for _ in range(repeats):
        for name, f in parts.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                f()
            best[name] = min(best[name], 1e3 * (time.perf_counter() - t0) / calls)
    return best, pairs.count / len(fld.pos)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--settle", type=float, default=0.3)
    ap.add_argument("--states", default=None)
    args = ap.parse_args()
    sim, state, solids = developed_once("headline_baffle", args.settle, args.states)
    restore_solids(sim, solids, state.t)
    numba.set_num_threads(1)
    loops, pairs_per_particle = loop_costs(sim, state, args.repeats)
    print(f"headline_baffle: particles={len(state.mass)} threads=1 "
          f"pairs_per_particle={pairs_per_particle:.2f}")  # fmt: skip
    for name, ms in loops.items():
        print(f"  {name}: {ms:.3f} ms a call")
    numba.set_num_threads(args.threads)
    fluid = sim.fluid
    for dual in (False, True):  # compiled before timing
        fluid.dual, fluid.advection = dual, None
        restore_solids(sim, solids, state.t)
        run_steps(sim, state, 5, {"fluid": 0.0, "advance": 0.0})
    cost = {False: [], True: []}
    span = {False: [], True: []}
    advected = []
    for _ in range(args.repeats):
        for dual in (False, True):  # in turns, so that a slow spell hits both alike
            fluid.dual, fluid.advection = dual, None
            before = fluid.advection_steps
            wall, simulated, _ = time_once(sim, state, solids, args.steps)
            cost[dual].append(wall / args.steps)
            span[dual].append(wall / simulated)
            if dual:
                advected.append((fluid.advection_steps - before) / args.steps)
    n = len(state.mass)
    print(f"headline_baffle: particles={n} threads={args.threads} steps={args.steps} "
          f"repeats={args.repeats}")  # fmt: skip
    for dual, name in ((False, "single"), (True, "dual")):
        ms = float(np.median(cost[dual]))
        extra = f" advection_steps={np.median(advected):.3f} of the steps" if dual else ""
        print(f"  {name}: {1e3 * ms:.3f} ms/step, {np.median(span[dual]):.0f} wall s per "
              f"simulated s, {n / ms:.3g} particle-steps/s{extra}")  # fmt: skip
    print(f"dual_over_single={np.median(cost[False]) / np.median(cost[True]):.2f}")


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
