"""Where a step's time goes: the paper's tank with its baffle, function by function.

Develops examples/headline_baffle.toml (dx = 1.5 mm, 13,292 particles, the contact)
for `--settle` simulated seconds (or takes the state bench_coupled.py keeps in
`--states`), then runs `--steps` steps of the run's own loop body under cProfile with
`--threads` threads and prints each function's own time per step and its share of the
step (compiled functions count as one call each: their insides are theirs), grouped
as neighbour search (ghosts, cell sort, the gather in cell order, the blockers),
pair sums, integration, contact and solid, and the rest (Python between them).

    python benchmarks/bench_breakdown.py [--settle 0.3] [--steps 200] [--threads 2]
        [--states DIR]
"""

import argparse
import cProfile
import pstats
import sys
from pathlib import Path

import numba

from sphfem.threads import one_blas_thread

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_coupled import developed_once, restore_solids, run_steps  # noqa: E402

GROUPS = {
    "neighbour search": ("mirror_ghosts", "sort_into_cells", "_gather_values",
                         "particle_blockers", "bin_blockers", "mirror_images", "no_blockers"),
    "pair sums": ("pair_rates",),
    "contact and solid": ("contact", "coupled", "invaders", "tunnelled", "passes",
                          "particles_near", "particles_through", "settle", "solve",
                          "prepare", "finish", "known_increment", "assemble", "element",
                          "factor", "banded", "wilson", "points_near", "segment"),
    "integration and checks": ("integrate", "kick", "drift", "reflect_into_tank",
                               "first_outside", "time_step", "check", "reordered"),
}  # fmt: skip


def group_of(name):
    for group, keys in GROUPS.items():
        if any(k in name for k in keys):
            return group
    return "the rest (Python between them)"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--settle", type=float, default=0.3)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--states", default=None)
    ap.add_argument("--top", type=int, default=15)
    args = ap.parse_args()
    sim, state, solids = developed_once("headline_baffle", args.settle, args.states)
    numba.set_num_threads(args.threads)
    restore_solids(sim, solids, state.t)
    run_steps(sim, state, 5, {"fluid": 0.0, "advance": 0.0})  # compiled before profiling
    restore_solids(sim, solids, state.t)
    prof = cProfile.Profile()
    prof.enable()
    run_steps(sim, state, args.steps, {"fluid": 0.0, "advance": 0.0})
    prof.disable()
    stats = pstats.Stats(prof).stats
    own = {}
    for (file, line, name), (_, _, tottime, _, _) in stats.items():
        label = f"{name} ({Path(file).name}:{line})" if line else name
        own[label] = own.get(label, 0.0) + tottime
    total = sum(own.values())
    print(
        f"headline_baffle: particles={len(state.mass)} threads={args.threads} "
        f"steps={args.steps} ms_per_step={1e3 * total / args.steps:.3f} (under the profiler)"
    )
    for label, t in sorted(own.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"  {1e3 * t / args.steps:7.3f} ms  {100 * t / total:5.1f} %  {label}")
    groups = {}
    for label, t in own.items():
        groups[group_of(label)] = groups.get(group_of(label), 0.0) + t
    for g, t in sorted(groups.items(), key=lambda kv: -kv[1]):
        print(f"group: {g}: {1e3 * t / args.steps:.3f} ms_per_step {100 * t / total:.1f} %")


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
