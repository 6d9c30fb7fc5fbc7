"""sphfem against PySPH on the same 2D dam break, in one invocation.

Martin & Moyce's column (a = 57.15 mm wide, 2a high, examples/dam_break.toml) at two
resolutions, dx = a/80 (12,800 particles) and a/226 (102,152), in sphfem and in PySPH's
WCSPH scheme (`pysph.sph.scheme.WCSPHScheme`, OpenMP on), with the same fluid particles
at rest on the same lattice, the same cubic-spline kernel and h = 1.33 dx, the same
Tait equation (gamma 7, c0 = 10 sqrt(2 g 2a)), the same Monaghan viscosity (alpha 0.2,
beta 1, eta^2 = 0.01, PySPH's fixed value) and XSPH (eps 0.05), no delta-SPH, no
shifting, and the same thread count. Each code is timed over `--steps` steps after
`--warmup` steps from t = 0 (best of `--repeats`), and prints fluid particle-steps
per second; the ratio is sphfem's over PySPH's.

What differs and cannot be made the same, stated with the figures:
- the walls: sphfem mirrors the fluid across them (ghosts made each step), PySPH
  carries three layers of fixed boundary particles whose density follows the continuity
  equation (its dam-break examples' boundary). The particle-steps counted are the fluid's
  in both;
- the time step: PySPH's WCSPH integrator is a predictor-corrector that evaluates the
  rates twice a step (`PECIntegrator`), sphfem's kick-drift-kick leapfrog once. Each is
  timed at its own scheme's step; the rate evaluations per second are printed too;
- the step's length: each code's own (sphfem: CFL 0.25 on h/(c0 + |v|max) and the force
  bound; PySPH: its scheme's 0.25 h / c0, fixed).

So that the work compared is the same, both codes then run the 12,800-particle column
to T = t sqrt(2 g / a) = 2 and their surge fronts (the farthest fluid particle on the
floor, plus half a spacing) are compared with each other and with Martin & Moyce's
(tests/data/martin_moyce1952_a2.25in.dat).

    pip install -e .[bench]          # PySPH, from source (Cython)
    python benchmarks/bench_vs_pysph.py [--threads 2] [--steps 200] [--sizes 80 226]

The last line reads `ratio_vs_pysph=<the smaller of the sizes' ratios>`. Without PySPH
the benchmark says how to install it and exits with status 0.
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from bench_fluid import steps as advance  # the run's own step functions

ROOT = Path(__file__).resolve().parents[1]
A = 0.05715  # the column's width a [m] in examples/dam_break.toml
G = 9.81
C0 = 10.0 * np.sqrt(2.0 * G * 2.0 * A)
H_FACTOR = 1.33
ALPHA, BETA, ETA2, XSPH = 0.2, 1.0, 0.01, 0.05
TANK_L, TANK_H = 8.0 * A, 4.0 * A  # the example's tank
T_FRONT = 2.0 / np.sqrt(2.0 * G / A)  # T = 2


def sphfem_case(per_a: int, end_time: float):
    """examples/dam_break.toml at dx = a / per_a, with the scheme both codes share."""
    from sphfem import load_case

    return load_case(
        ROOT / "examples" / "dam_break.toml",
        {
            "end_time": end_time,
            "fluid": {"sound_speed": C0},
            "resolution": {"spacing": A / per_a, "h_factor": H_FACTOR},
            "scheme": {"alpha": ALPHA, "beta": BETA, "eta2": ETA2, "xsph": XSPH,
                       "delta_sph": 0.0, "shifting": "none", "kernel": "cubic_spline"},
            "output": {"series_interval": end_time, "snapshot_interval": 0.0},
        },
    )  # fmt: skip


def time_sphfem(per_a, threads, warmup, steps, repeats):
    """(fluid particles, best wall seconds for `steps` steps, mean dt)."""
    import numba

    from sphfem import Simulation

    numba.set_num_threads(threads)
    sim = Simulation(sphfem_case(per_a, 1.0))
    state = advance(sim, sim.state, warmup)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        end = advance(sim, state, steps)
        best = min(best, time.perf_counter() - t0)
    return len(state.mass), best, (end.t - state.t) / steps


def front_sphfem(per_a):
    from sphfem import Simulation

    sim = Simulation(sphfem_case(per_a, T_FRONT))
    state = sim.state
    while state.t < T_FRONT:
        state = advance(sim, state, 1)
    return surge_front(state.pos, A / per_a), state.t


def surge_front(pos, dx):
    """The farthest fluid particle within 2 dx of the floor, plus dx/2 [m]."""
    low = pos[:, 1] < 2.0 * dx
    return float(pos[low, 0].max()) + 0.5 * dx


def pysph_app(per_a, tf):
    """A PySPH Application of the same column (WCSPHScheme, three layers of boundary
    particles on the floor and the side walls); `run_pysph` drives it."""
    from pysph.base.utils import get_particle_array_wcsph
    from pysph.solver.application import Application
    from pysph.sph.basic_equations import XSPHCorrection
    from pysph.sph.scheme import WCSPHScheme

    dx = A / per_a
    h = H_FACTOR * dx

    class DamBreak(Application):
        def create_particles(self):
            nx, ny = per_a, 2 * per_a
            x, y = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dx)
            x, y = x.ravel(), y.ravel()
            rho = np.full_like(x, 1000.0)
            fluid = get_particle_array_wcsph(
                name="fluid", x=x, y=y, m=rho * dx * dx, rho=rho, h=np.full_like(x, h)
            )
            # three layers below the floor and outside each side wall, to the tank's top
            layers = (np.arange(3) + 0.5) * dx
            wx = np.arange(-3, round(TANK_L / dx) + 3) + 0.5
            bx, by = [], []
            for d in layers:  # floor
                bx.append(wx * dx)
                by.append(np.full_like(wx, -d))
            wy = (np.arange(round(TANK_H / dx)) + 0.5) * dx
            for d in layers:  # side walls
                bx += [np.full_like(wy, -d), np.full_like(wy, TANK_L + d)]
                by += [wy, wy]
            bx, by = np.concatenate(bx), np.concatenate(by)
            rb = np.full_like(bx, 1000.0)
            solid = get_particle_array_wcsph(
                name="solid", x=bx, y=by, m=rb * dx * dx, rho=rb, h=np.full_like(bx, h)
            )
            self.scheme.setup_properties([fluid, solid])
            return [fluid, solid]

        def create_scheme(self):
            return WCSPHScheme(
                ["fluid"], ["solid"], dim=2, rho0=1000.0, c0=C0, h0=h, hdx=H_FACTOR,
                gy=-G, alpha=ALPHA, beta=BETA, gamma=7.0,
            )  # fmt: skip

        def configure_scheme(self):
            self.scheme.configure_solver(
                dt=0.25 * h / C0, tf=tf, adaptive_timestep=False, pfreq=10**9
            )

        def create_equations(self):
            eqs = self.scheme.get_equations()
            for group in eqs:
                for eq in group.equations:
                    if isinstance(eq, XSPHCorrection):
                        eq.eps = XSPH
            return eqs

    return DamBreak


def run_pysph(per_a, tf, max_steps=None):
    """(the app after its run, wall seconds of the solve alone). PySPH's OpenMP threads
    are OMP_NUM_THREADS (main sets it)."""
    import tempfile

    argv = ["--openmp", "--disable-output", "-q", "--no-adaptive-timestep"]
    if max_steps:
        argv += ["--max-steps", str(max_steps)]
    with tempfile.TemporaryDirectory(prefix="pysph_bench_") as out:
        app = pysph_app(per_a, tf)(fname="dam_break_vs_pysph", output_dir=out)
        app.setup(argv)
        t0 = time.perf_counter()
        app.solver.solve(show_progress=False)
        wall = time.perf_counter() - t0
    if max_steps and app.solver.count != max_steps:
        raise RuntimeError(f"PySPH ran {app.solver.count} steps, not {max_steps}")
    return app, wall


def time_pysph(per_a, warmup, steps, repeats):
    """(fluid particles, boundary particles, best wall seconds for `steps` steps, dt);
    each repeat is a fresh run of warmup + steps steps less a run of warmup steps."""
    best = np.inf
    for _ in range(repeats):
        _, w_warm = run_pysph(per_a, 1.0, max_steps=warmup)
        app, w_all = run_pysph(per_a, 1.0, max_steps=warmup + steps)
        best = min(best, w_all - w_warm)
    fluid, boundary = (p.get_number_of_particles() for p in app.particles)
    return fluid, boundary, best, app.solver.dt


def front_pysph(per_a):
    app, _ = run_pysph(per_a, T_FRONT)
    fluid = app.particles[0]
    pos = np.column_stack([fluid.x, fluid.y])
    return surge_front(pos, A / per_a), app.solver.t


def martin_moyce_front(T):
    data = np.loadtxt(ROOT / "tests" / "data" / "martin_moyce1952_a2.25in.dat")
    return float(np.interp(T, data[:, 0], data[:, 1])) * A


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[80, 226],
        help="particles across the column's width a (80: 12,800; 226: 102,152)",
    )
    ap.add_argument("--no-front", action="store_true", help="skip the surge-front check")
    args = ap.parse_args()
    # both codes' OpenMP pools get the same count
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))
    try:
        import pysph  # noqa: F401
    except ImportError:
        print("PySPH is not installed: pip install -e '.[bench]' (it builds from source)")
        return 0
    ratios = []
    for per_a in args.sizes:
        n, wall, dt = time_sphfem(per_a, args.threads, args.warmup, args.steps, args.repeats)
        rate = n * args.steps / wall
        print(
            f"sphfem: particles={n} threads={args.threads} steps={args.steps} "
            f"particle_steps/s={rate:.3e} rate_evaluations/s={rate:.3e} "
            f"wall_s_per_sim_s={wall / (dt * args.steps):.1f} (mean dt {dt:.3e} s)",
            flush=True,
        )
        pn, boundary, pwall, pdt = time_pysph(per_a, args.warmup, args.steps, args.repeats)
        prate = pn * args.steps / pwall
        print(
            f"pysph:  particles={pn} threads={args.threads} steps={args.steps} "
            f"particle_steps/s={prate:.3e} rate_evaluations/s={2 * prate:.3e} "
            f"wall_s_per_sim_s={pwall / (pdt * args.steps):.1f} (dt {pdt:.3e} s; "
            f"{boundary} boundary particles besides)",
            flush=True,
        )
        ratios.append(rate / prate)
        print(
            f"particles={n}: ratio_particle_steps={rate / prate:.2f} "
            f"ratio_per_rate_evaluation={rate / (2 * prate):.2f} "
            f"ratio_per_simulated_second={(pwall / pdt) / (wall / dt):.2f}",
            flush=True,
        )
    if not args.no_front:
        per_a = min(args.sizes)
        ours, t_ours = front_sphfem(per_a)
        theirs, t_theirs = front_pysph(per_a)
        T = T_FRONT * np.sqrt(2 * G / A)
        print(
            f"surge front at T = {T:.2f}: sphfem {ours / A:.3f} a (t = {t_ours:.4f} s), "
            f"pysph {theirs / A:.3f} a (t = {t_theirs:.4f} s), "
            f"difference {100 * (ours / theirs - 1):+.1f} %; "
            f"Martin & Moyce {martin_moyce_front(T) / A:.3f} a"
        )
    print(f"ratio_vs_pysph={min(ratios):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
