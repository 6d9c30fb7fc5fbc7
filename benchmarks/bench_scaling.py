"""Cost per particle-step and memory per particle from 10^4 to 10^6 particles.

Martin & Moyce's dam break (examples/dam_break.toml's column, a wide and 2a high, in
its 8a x 4a tank) at dx = a/n for each n of `--sizes` (71: 10,082 particles; 224:
100,352; 707: 999,698), each in its own process so that its peak resident memory is its
own. Each times `--particle-steps` particle-steps (steps = that over the particle
count, at least 5) after 10 warm-up steps from rest, best of `--repeats`, with
`--threads` threads, and prints ns per particle-step, particle-steps per second and
its peak RSS; then the spread of the cost across the sizes and the memory each further
particle takes (the slope of peak RSS over the particle count, which leaves out the
interpreter's and the compiled code's fixed share).

Every size is timed at the same stage of the flow (the first steps from rest, on the
lattice), so the sizes differ only by how many particles the loops sweep.

    python benchmarks/bench_scaling.py [--sizes 71 224 707] [--threads 2]
        [--particle-steps 2e7] [--repeats 2]

The last line reads `cost_spread_percent=<(largest - smallest) / smallest cost>
bytes_per_particle=<slope>`.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from bench_fluid import steps  # the run's own step functions

A = 0.05715  # the column's width a [m] in the example
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dam_break.toml"


def case(per_a):
    """examples/dam_break.toml at dx = a / per_a."""
    from sphfem import load_case

    return load_case(
        EXAMPLE,
        {
            "resolution": {"spacing": A / per_a},
            "output": {"series_interval": 1.0, "snapshot_interval": 0.0},
        },
    )


def one_size(per_a, threads, particle_steps, repeats):
    """Time one size in this process; print its figures as one JSON line."""
    import numba

    from sphfem import Simulation

    numba.set_num_threads(threads)
    sim = Simulation(case(per_a))
    state = steps(sim, sim.state, 10)
    n = len(state.mass)
    k = max(5, round(particle_steps / n))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        steps(sim, state, k)
        best = min(best, time.perf_counter() - t0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    print(json.dumps({"particles": n, "steps": k, "wall": best, "rss": rss}))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[71, 224, 707])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--particle-steps", type=float, default=2e7)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one is not None:
        one_size(args.one, args.threads, args.particle_steps, args.repeats)
        return
    env = os.environ | {"NUMBA_NUM_THREADS": str(args.threads)}
    rows = []
    for per_a in args.sizes:
        cmd = [sys.executable, __file__, "--one", str(per_a), "--threads", str(args.threads)]
        cmd += ["--particle-steps", str(args.particle_steps), "--repeats", str(args.repeats)]
        out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        cost = r["wall"] / (r["particles"] * r["steps"])
        rows.append((r["particles"], cost, r["rss"]))
        print(
            f"particles={r['particles']} threads={args.threads} steps={r['steps']} "
            f"ns_per_particle_step={1e9 * cost:.1f} particle_steps/s={1 / cost:.3e} "
            f"peak_rss_MB={r['rss'] / 2**20:.0f}",
            flush=True,
        )
    costs = [c for _, c, _ in rows]
    spread = (max(costs) - min(costs)) / min(costs)
    (n0, _, m0), (n1, _, m1) = rows[0], rows[-1]
    per_particle = (m1 - m0) / (n1 - n0) if n1 != n0 else float("nan")
    print(f"cost_spread_percent={100 * spread:.1f} bytes_per_particle={per_particle:.0f}")


if __name__ == "__main__":
    main()
