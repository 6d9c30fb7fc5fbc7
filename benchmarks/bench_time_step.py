"""What a larger CFL number buys: the paper's tank with its baffle at several C, in turns.

Develops examples/headline_baffle.toml (dx = 1.5 mm, 13,292 particles, the contact with
shifting) for `--settle` simulated seconds at the case's C = 0.25 (or takes the state
bench_coupled.py keeps in `--states`), then, from that same state each round, runs
`--steps` steps at each C of `--cfl` in turn, `--repeats` rounds, and prints for each C
its median cost a step, wall seconds per simulated second and particle-steps per second.
A larger C takes fewer, longer steps, with more invaders for the contact in each
(the particles move farther into the baffle in one). What the larger steps change in
the results is in docs/performance.md (the sweep in docs/study/time_step).

The steps run with one BLAS thread, as `Simulation.run` takes them (sphfem.threads);
`--blas both` also runs each C with the BLAS libraries' own thread counts, in turns.

    python benchmarks/bench_time_step.py [--cfl 0.25 0.4] [--steps 200] [--repeats 5]
        [--threads 2] [--settle 0.3] [--states DIR] [--blas one|both]
"""

import argparse
import contextlib
import sys
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_coupled import developed_once, restore_solids, run_steps, time_once  # noqa: E402

from sphfem.threads import one_blas_thread  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cfl", type=float, nargs="+", default=[0.25, 0.4])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--settle", type=float, default=0.3)
    ap.add_argument("--states", default=None)
    ap.add_argument("--blas", choices=("one", "both"), default="one")
    args = ap.parse_args()
    sim, state, solids = developed_once("headline_baffle", args.settle, args.states)
    numba.set_num_threads(args.threads)
    restore_solids(sim, solids, state.t)
    with one_blas_thread():
        run_steps(sim, state, 5, {"fluid": 0.0, "advance": 0.0})  # compiled before timing
    blas = ("one",) if args.blas == "one" else ("one", "default")
    runs = [(c, b) for c in args.cfl for b in blas]
    cost = {r: [] for r in runs}
    span = {r: [] for r in runs}
    for _ in range(args.repeats):
        for c, b in runs:  # in turns, so that a slow spell of the machine hits all alike
            sim.fluid.cfl = c
            with one_blas_thread() if b == "one" else contextlib.nullcontext():
                wall, simulated, _ = time_once(sim, state, solids, args.steps)
            cost[c, b].append(wall / args.steps)
            span[c, b].append(wall / simulated)
    n = len(state.mass)
    print(f"headline_baffle: particles={n} threads={args.threads} steps={args.steps} "
          f"repeats={args.repeats} from t={state.t:.3f} s")  # fmt: skip
    for c, b in runs:
        ms, ws = 1e3 * float(np.median(cost[c, b])), float(np.median(span[c, b]))
        print(f"  C={c:.2f} BLAS threads {b}: {ms:.2f} ms/step (spread "
              f"{1e3 * min(cost[c, b]):.2f}-{1e3 * max(cost[c, b]):.2f}), {ws:.0f} wall s "
              f"per simulated s, {n / (1e-3 * ms):.3g} particle-steps/s")  # fmt: skip
    base = runs[0]
    for c, b in runs[1:]:
        gain = np.median(span[base]) / np.median(span[c, b])
        print(f"  C={c:.2f} BLAS {b} against C={base[0]:.2f} BLAS {base[1]}: {gain:.2f} times "
              "less wall time a simulated s")  # fmt: skip


if __name__ == "__main__":
    main()
