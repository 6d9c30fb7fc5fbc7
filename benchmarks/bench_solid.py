"""One dynamic step of the paper's baffle: 3 mm x 80 mm, 4 x 50 quadrilaterals (200 elements).

Each Wilson-theta step assembles the condensed element tangents and internal
forces (Numba), factorises K^ = K_T + (6/tau^2) M (banded Cholesky), solves and
updates. The baffle is shaken as in the headline case (gravity plus the tank's
2.4 Hz, 10 mm sway as a body force) at the paper's step, dt = 0.016 ms. Prints
the median and mean step time per thread count; the last line is
`baffle_step_ms=<median>` for the last thread count.

    python benchmarks/bench_solid.py [--steps 3000] [--threads 1 2] [--young 1e8]
"""

import argparse
import time

import numba
import numpy as np

from sphfem.motion import HarmonicSignal
from sphfem.solid.dynamics import WilsonTheta
from sphfem.solid.mesh import plate_mesh
from sphfem.solid.model import Material, Structure
from sphfem.threads import one_blas_thread


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--young", type=float, default=1e8)
    ap.add_argument("--dt", type=float, default=1.6e-5)
    args = ap.parse_args()
    mesh = plate_mesh((0.15, 0.0), 0.08, 0.003, 50, 4)
    s = Structure(mesh, Material(args.young, 0.3, 7850.0), mesh.edge_nodes("start"))
    sway = HarmonicSignal(0.010, 2.4)

    def load(t):
        return s.body_force(-sway(t)[2], -9.81)

    median = None
    for th in args.threads:
        numba.set_num_threads(th)
        wt = WilsonTheta(s)
        st = wt.initial_state(load(0.0))
        for _ in range(20):  # warm-up
            st = wt.step(st, args.dt, load(st.t), load(st.t + args.dt))
        times = np.empty(args.steps)
        r_now = load(st.t)
        for k in range(args.steps):
            r_next = load(st.t + args.dt)
            t0 = time.perf_counter()
            st = wt.step(st, args.dt, r_now, r_next)
            times[k] = time.perf_counter() - t0
            r_now = r_next
        median = 1e3 * np.median(times)
        print(
            f"threads={th}: elements={len(mesh.elements)} dofs={s.n_free} "
            f"steps={args.steps} median={median:.3f} ms mean={1e3 * times.mean():.3f} ms "
            f"(E = {args.young:g} Pa, dt = {args.dt:g} s)"
        )
    print(f"baffle_step_ms={median:.4g}")


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
