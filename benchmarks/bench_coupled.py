"""Cost of the coupling: the paper's tank with and without its baffle.

Times `--steps` steps of examples/headline_tank.toml (fluid only) and of
examples/headline_baffle.toml (fluid + baffle, coupled; by contact, and by wall
particles + contact), each from its own state developed for `--settle`
simulated seconds (with all threads; the timing uses `--threads`), the cases taking
turns, `--repeats` rounds; prints the best round's wall ms per step, wall seconds per
simulated second, the share of the step in the fluid rates (blocked pairs and wall-particle terms
included), in the solid (Wilson-theta: assembly, factorisation, solves, update)
and in the contact and the rest (integration, walls, checks), and the couplings'
overheads over the fluid-only tank, from the best rounds, from the medians and as the
median of each round against the tank's round before it (this shared machine's slow
spells hit single rounds: the best round is the cost of the step, the medians show the
spread); the last line is the paper's coupling's.

    python benchmarks/bench_coupled.py [--settle 1.0] [--steps 100] [--repeats 15]
        [--threads 2] [--states DIR]

Developing the three states takes some six minutes; `--states DIR` keeps them in DIR
(one pickle per case and settle time) and later runs start from them.

The default settle, 1 s (2.4 forcing cycles), times the sloshing flow. Over the first
0.1 s the fluid-only tank's particles are still on their lattice, whose regular pairs
the neighbour loop's branches predict: its fluid rates then cost 3.8 ms a step with 1
thread against 5.2 ms at 1 s, while the baffle's tank is disordered near the baffle from
the start, and the coupling's overhead measured 46 % there against 28 % at 1 s.
"""

import argparse
import pickle
import time
from pathlib import Path

import numba
import numpy as np

from sphfem import Simulation, load_case
from sphfem.coupling.step import solid_segments
from sphfem.threads import one_blas_thread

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
    timed_solids(sim)
    state = sim.state
    timings = {"fluid": 0.0, "advance": 0.0}
    while state.t < settle:
        state = run_steps(sim, state, 50, timings)
    return sim, state


def developed_once(name, settle, states):
    """(Simulation, developed state, solids' snapshot) of case `name`, from `states`
    (a folder) when it holds them for this settle time, else developed (and kept there)."""
    file, extra = CASES[name]
    case = load_case(EXAMPLES / f"{file}.toml", extra)
    kept = None if states is None else Path(states) / f"{name}_settle{settle:g}.pkl"
    if kept is not None and kept.exists():
        sim = Simulation(case)
        timed_solids(sim)
        with open(kept, "rb") as f:
            state, snapshot = pickle.load(f)
        return sim, state, snapshot
    sim, state = developed(case, settle)
    snapshot = solid_snapshot(sim)
    if kept is not None:
        kept.parent.mkdir(parents=True, exist_ok=True)
        with open(kept, "wb") as f:
            pickle.dump((state, snapshot), f)
    return sim, state, snapshot


def timed_solids(sim):
    for body in sim.solids:  # assembly, factorisation, solves and update of Wilson-theta
        w = body.integrator
        w.prepare, w.finish, w.known_increment = map(
            timed_solid, (w.prepare, w.finish, w.known_increment)
        )


def solid_snapshot(sim):
    """The solids' and the coupling's state (what a checkpoint keeps besides the fluid)."""
    return {k: np.array(v, copy=True) for k, v in sim.checkpoint_arrays().items()}


def restore_solids(sim, arrays, t):
    for body in sim.solids:
        body.restore({k: v.copy() for k, v in arrays.items()}, t)
    sim.coupling.restore({k: v.copy() for k, v in arrays.items()})


def time_once(sim, state, solids, steps):
    """Time `steps` steps from the fluid `state` and the solids as `solids` holds them
    (each repeat must start from the same coupled state: a solid left where an earlier
    repeat took it would meet the fluid out of step)."""
    restore_solids(sim, solids, state.t)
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
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--states", default=None, help="folder keeping the developed states")
    args = ap.parse_args()
    runs, snapshots = {}, {}
    for name in CASES:
        sim, state, snapshots[name] = developed_once(name, args.settle, args.states)
        runs[name] = (sim, state)
    numba.set_num_threads(args.threads)
    # the cases take turns, so that a slow spell of this shared machine hits all of them
    best, walls = {}, {name: [] for name in runs}
    for _ in range(args.repeats):
        for name, (sim, state) in runs.items():
            result = time_once(sim, state, snapshots[name], args.steps)
            walls[name].append(result[0])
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
    restore_solids(sim, snapshots["headline_baffle"], state.t)
    cost = blocker_cost(sim, state, args.repeats)
    print(f"blocked_pair_tests_ms_per_step={cost:.3f}")
    median = {name: np.median(w) for name, w in walls.items()}
    print(
        "median_ms_per_step: "
        + " ".join(f"{name}={1e3 * m / args.steps:.3f}" for name, m in median.items())
    )
    per_step = {name: b[0] for name, b in best.items()}
    for label, case in (
        ("wall_particles", "headline_baffle_wall_particles"),
        ("coupling", "headline_baffle"),
    ):
        over = per_step[case] / per_step["headline_tank"] - 1
        over_median = median[case] / median["headline_tank"] - 1
        # each round's case against the tank's round just before it: a slow spell of some
        # seconds hits both, where the best and the median rounds may come from different
        # spells
        paired = np.median(np.array(walls[case]) / np.array(walls["headline_tank"])) - 1
        print(
            f"{label}_overhead_percent={100 * over:.1f} (medians: {100 * over_median:.1f}, "
            f"paired rounds' median: {100 * paired:.1f})"
        )


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
