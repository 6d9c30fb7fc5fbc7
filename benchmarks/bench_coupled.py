"""Cost of the coupling: the paper's tank with and without its baffle.

Times `--steps` steps of examples/headline_tank.toml (fluid only) and of
examples/headline_baffle.toml (fluid + baffle, coupled; by contact, and by wall
particles + contact), each from its own state developed for `--settle`
simulated seconds (with all threads; the timing uses `--threads`), the cases taking
turns, best of `--repeats`; prints wall ms per step, wall seconds per simulated second, the
share of the step in the fluid rates (blocked pairs and wall-particle terms
included), in the solid (Wilson-theta: assembly, factorisation, solves, update)
and in the contact and the rest (integration, walls, checks), and the couplings'
overheads over the fluid-only tank; the last line is the paper's coupling's.

    python benchmarks/bench_coupled.py [--settle 1.0] [--steps 200] [--threads 2]

The default settle, 1 s (2.4 forcing cycles), times the sloshing flow. Over the first
0.1 s the fluid-only tank's particles are still on their lattice, whose regular pairs
the neighbour loop's branches predict: its fluid rates then cost 3.8 ms a step with 1
thread against 5.2 ms at 1 s, while the baffle's tank is disordered near the baffle from
the start, and the coupling's overhead measured 46 % there against 28 % at 1 s.
"""

import argparse
import time
from pathlib import Path

import numba
import numpy as np

from sphfem import Simulation, load_case
from sphfem.coupling.step import solid_segments

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# name: (case file, overrides); the baffle's tank as tall as the fluid-only one (0.20 m; the
# example's is 0.30 m so that 5 s of sloshing stay inside), so that the two differ by the
# baffle alone (a taller tank has more cells to sort and to bin the blockers into)
SAME_TANK = {"tank": {"height": 0.20}}
CASES = {
    "headline_tank": ("headline_tank", {}),
    "headline_baffle": ("headline_baffle", {"coupling": {"method": "contact"}} | SAME_TANK),
    "headline_baffle_wall_particles": (
        "headline_baffle",
        {"coupling": {"method": "wall_particles"}} | SAME_TANK,
    ),
}


SOLID = {"t": 0.0}  # wall time inside the solids' Wilson-theta steps


def timed_solid(method):
    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        out = method(*args, **kwargs)
        SOLID["t"] += time.perf_counter() - t0
        return out

    return timed


def run_steps(sim, state, n, timings):
    solid0 = SOLID["t"]
    for _ in range(n):
        kin = sim.motion.kinematics(state.t)
        t0 = time.perf_counter()
        fld, vel_n, rho_n, acc, drho, xsph = sim.fluid_rates(state, kin)
        t1 = time.perf_counter()
        state = sim.advance(state, kin, vel_n, acc, drho, xsph, sim.time_step(vel_n, acc))
        t2 = time.perf_counter()
        timings["fluid"] += t1 - t0
        timings["advance"] += t2 - t1
    timings["solid"] = timings.get("solid", 0.0) + SOLID["t"] - solid0
    return state


def developed(case, settle):
    sim = Simulation(case)
    for body in sim.solids:  # assembly, factorisation, solves and update of Wilson-theta
        w = body.integrator
        w.prepare, w.finish, w.impulse = map(timed_solid, (w.prepare, w.finish, w.impulse))
    state = sim.state
    timings = {"fluid": 0.0, "advance": 0.0}
    while state.t < settle:
        state = run_steps(sim, state, 50, timings)
    return sim, state


def solid_snapshot(sim):
    return [{k: np.array(v, copy=True) for k, v in b.arrays().items()} for b in sim.solids]


def time_once(sim, state, solids, steps):
    """Time `steps` steps from the fluid `state` and the solids as `solids` holds them
    (each repeat must start from the same coupled state: a solid left where an earlier
    repeat took it would meet the fluid out of step)."""
    for body, arrays in zip(sim.solids, solids, strict=True):
        body.restore({k: v.copy() for k, v in arrays.items()}, state.t)
    timings = {"fluid": 0.0, "advance": 0.0}
    t0 = time.perf_counter()
    end = run_steps(sim, state, steps, timings)
    return time.perf_counter() - t0, end.t - state.t, timings


def blocker_cost(sim, state, repeats):
    """ms per call that the blocked-pair tests add to the fluid rates: the same field's
    rates with and without the solids' segments, best of `repeats` rounds of 10."""
    kin = sim.motion.kinematics(state.t)
    vel_n, rho_n = state.predicted()
    body = sim.motion.uniform_body_force(kin, sim.case.gravity)
    fld = sim.scheme.field(state.pos, vel_n, rho_n, state.mass, body)
    segments = np.concatenate([solid_segments(b) for b in sim.solids])
    best = {}
    for _ in range(repeats):
        for name, blockers in (("without", None), ("with", segments)):
            t0 = time.perf_counter()
            for _ in range(10):
                sim.scheme.rates(fld, blockers)
            best[name] = min(best.get(name, np.inf), (time.perf_counter() - t0) / 10)
    return 1e3 * (best["with"] - best["without"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--settle", type=float, default=1.0)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    runs = {
        name: developed(load_case(EXAMPLES / f"{file}.toml", extra), args.settle)
        for name, (file, extra) in CASES.items()
    }
    numba.set_num_threads(args.threads)
    snapshots = {name: solid_snapshot(sim) for name, (sim, _) in runs.items()}
    # the two cases take turns, so that a slow spell of this shared machine hits both
    best = {}
    for _ in range(args.repeats):
        for name, (sim, state) in runs.items():
            result = time_once(sim, state, snapshots[name], args.steps)
            if name not in best or result[0] < best[name][0]:
                best[name] = result
    for name, (wall, simulated, t) in best.items():
        share = {k: v / wall for k, v in t.items()}
        print(
            f"{name}: particles={len(runs[name][1].mass)} threads={args.threads} "
            f"steps={args.steps} ms_per_step={1e3 * wall / args.steps:.3f} "
            f"wall_s_per_sim_s={wall / simulated:.1f} "
            f"fluid_rates={100 * share['fluid']:.0f}% solid={100 * share['solid']:.0f}% "
            f"contact_and_rest={100 * (share['advance'] - share['solid']):.0f}%"
        )
    sim, state = runs["headline_baffle"]
    for body, arrays in zip(sim.solids, snapshots["headline_baffle"], strict=True):
        body.restore(arrays, state.t)
    cost = blocker_cost(sim, state, args.repeats)
    print(f"blocked_pair_tests_ms_per_step={cost:.3f}")
    per_step = {name: b[0] for name, b in best.items()}
    wall = per_step["headline_baffle_wall_particles"] / per_step["headline_tank"] - 1
    print(f"wall_particles_overhead_percent={100 * wall:.1f}")
    overhead = per_step["headline_baffle"] / per_step["headline_tank"] - 1
    print(f"coupling_overhead_percent={100 * overhead:.1f}")


if __name__ == "__main__":
    main()
