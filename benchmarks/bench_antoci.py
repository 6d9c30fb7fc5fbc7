"""Wall time of the Antoci gate (examples/antoci_gate.toml, dx = 2.5 mm) for its 0.4 s.

Runs the whole case (no output files) with 1 and with 2 Numba threads and prints
the wall time, particle-steps per second, wall seconds per simulated second and
the share of the step in the fluid rates and in the rest (integration, contact
and the two solids). Issue 4 compares with about 30 s on one core for a C++ SPH
code.

    python benchmarks/bench_antoci.py [--threads 1 2]
"""

import argparse
import time
from pathlib import Path

import numba

from sphfem import Simulation, load_case
from sphfem.threads import one_blas_thread

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_case(case):
    """The run loop of Simulation.run without outputs, timing the fluid rates apart."""
    sim = Simulation(case)
    state, fluid = sim.state, 0.0
    t0 = time.perf_counter()
    while state.t < case.end_time - 1e-12:
        kin = sim.motion.kinematics(state.t)
        t1 = time.perf_counter()
        _, vel_n, _, acc, drho, xsph = sim.fluid_rates(state, kin)
        fluid += time.perf_counter() - t1
        dt = min(sim.time_step(vel_n, acc), case.end_time - state.t)
        state = sim.advance(state, kin, vel_n, acc, drho, xsph, dt)
    return time.perf_counter() - t0, fluid, state


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    case = load_case(EXAMPLES / "antoci_gate.toml", {"output": {"snapshot_interval": 0.0}})
    run_case(load_case(EXAMPLES / "antoci_gate.toml", {"end_time": 0.002}))  # compile
    for n in args.threads:
        numba.set_num_threads(n)
        wall, fluid, state = run_case(case)
        particles = len(state.mass)
        print(
            f"antoci_gate: particles={particles} threads={n} steps={state.step} "
            f"wall_s={wall:.1f} particle_steps_per_s={particles * state.step / wall:.3g} "
            f"wall_s_per_sim_s={wall / case.end_time:.1f} fluid_rates={100 * fluid / wall:.0f}% "
            f"rest={100 * (1 - fluid / wall):.0f}%"
        )


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
