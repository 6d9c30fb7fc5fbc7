"""Cost of the particle shifting: whole steps with and without it, fluid-only and coupled.

From a state of the paper's tank (examples/headline_tank.toml, fluid only) and of its
baffle tank (examples/headline_baffle.toml, contact) developed for `--settle` simulated
seconds with shifting, times `--steps` whole steps (rates, integration, contact, checks)
with [scheme] shifting = "none" and "delta_plus" in turns, `--repeats` rounds with each
thread count, and prints the best round's wall ms per step of each, particle-steps per
second, and what the shifting adds to the step. The last line is the coupled step's
increase with the last thread count.

    python benchmarks/bench_shifting.py [--settle 0.3] [--steps 100] [--repeats 5]
        [--threads 1 2]
"""

import argparse
import time
from pathlib import Path

import numba
from bench_fluid import steps  # the same whole steps (this folder is on the path)

from sphfem import Simulation, load_case
from sphfem.threads import one_blas_thread

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# the baffle's tank as tall as the fluid-only one (as bench_coupled.py)
CASES = {"headline_tank": {}, "headline_baffle": {"tank": {"height": 0.20}}}


def simulation(name, shifting):
    overrides = CASES[name] | {"scheme": {"shifting": shifting}}
    return Simulation(load_case(EXAMPLES / f"{name}.toml", overrides))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--settle", type=float, default=0.3)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    numba.set_num_threads(max(args.threads))
    last = None
    for name in CASES:
        sims = {s: simulation(name, s) for s in ("none", "delta_plus")}
        dev = sims["delta_plus"]
        state = dev.state
        t0 = time.perf_counter()
        while state.t < args.settle:
            state = steps(dev, state, 100)
        n = len(state.mass)
        print(
            f"{name}: {n} particles, developed to t = {state.t:.3f} s with shifting in "
            f"{time.perf_counter() - t0:.0f} s"
        )
        developed = {k: v.copy() for b in dev.solids for k, v in b.arrays().items()}
        for th in args.threads:
            numba.set_num_threads(th)
            best = {}
            for rnd in range(args.repeats + 1):  # round 0 warms up
                for s, sim in sims.items():
                    for body in sim.solids:
                        body.restore(developed, state.t)
                    w0 = time.perf_counter()
                    steps(sim, state, args.steps)
                    wall = time.perf_counter() - w0
                    if rnd:
                        best[s] = min(best.get(s, wall), wall)
            ms = {s: 1e3 * w / args.steps for s, w in best.items()}
            added = ms["delta_plus"] / ms["none"] - 1
            print(
                f"  threads={th}: none {ms['none']:.3f} ms/step "
                f"({n * args.steps / best['none']:.3e} particle-steps/s), delta_plus "
                f"{ms['delta_plus']:.3f} ms/step ({n * args.steps / best['delta_plus']:.3e}"
                f" particle-steps/s): shifting adds {100 * added:+.1f} %"
            )
            last = (name, th, added)
    print(f"shifting_added={100 * last[2]:.1f}% case={last[0]} threads={last[1]}")


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
