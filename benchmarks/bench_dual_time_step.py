"""What dual time stepping could buy at most: the paper's tank with its baffle.

Dual time stepping (as SPHinXsys does it) finds the neighbours, and takes the advective
terms (here the particle shifting), once an advection step, Dt = 0.25 h / |v|max, and
takes several acoustic steps within it, dt = C h / (c0 + |v|max), on the pairs and kernel
gradients of the advection step's start. sphfem does not implement it; this script
measures the ceiling of what it could give, from the parts it would keep:

- the acoustic pair loop: continuity, momentum, Monaghan's viscosity and XSPH over a
  frozen pair list (the pairs the pair loop keeps, with their r_ij, |r_ij|^2, grad W
  and W), the same pair terms (`sphfem.fluid.pair_terms`); checked against the pair
  loop without shifting at the list's instant, then timed against the pair loop
  (with and without shifting) and against building the list, 1 thread, in turns;
- the coupled step (`--threads`), timed whole and by part: the pair loop, and the
  neighbour search an acoustic step would skip (ghosts, cell sort, blockers). The
  contact, the solid, the integration, the gathering of the particles' values and the
  Python between them stay in every acoustic step;
- the share of advection steps, mean(|v|max) / (c0 + mean(|v|max)) over a run's series
  (`--series`, a series.csv; without it, the state's own |v|max).

The ceiling takes the acoustic step's pair loop as cheap as the serial loop here makes
it, and an advection step as a full step plus building the list. Its last line reads
`dual_time_step_ceiling=<the step's cost now over the projected one>`.

    python benchmarks/bench_dual_time_step.py [--states DIR] [--series FILE]
        [--settle 0.3] [--steps 200] [--repeats 5] [--threads 2]
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_coupled import developed_once, restore_solids, run_steps  # noqa: E402

import sphfem.fluid.solver as solver  # noqa: E402
from sphfem.fluid.equations import allocate_rates, blocked_pair, pair_rates_of  # noqa: E402
from sphfem.fluid.kernel import dwdr_of, w_of  # noqa: E402
from sphfem.fluid.neighbours import stencil  # noqa: E402
from sphfem.fluid.pair_terms import (  # noqa: E402
    artificial_viscosity,
    continuity,
    momentum,
    xsph_weight,
)
from sphfem.threads import one_blas_thread  # noqa: E402

# a pair's frozen geometry: r_ij (x, y), |r_ij|^2, f = (dW/dr)/|r_ij|, W
GX, GY, GR2, GF, GW = range(5)


@njit(cache=True)
def frozen_pairs(pos, order, n_fluid, cell_start, grid, h, kernel, blocking):
    """The pairs the pair loop keeps (half stencil, within 2h, not of two ghosts, not
    blocked), as a list by first particle: pairs start[k]:start[k+1] of sorted particle
    k are (k, other[q]) with geometry[q] (GX ... GW)."""
    x0, y0, cell_size, nx, ny, reach = grid
    n = pos.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    cap = 64 * n
    other = np.empty(cap, dtype=np.int64)
    geometry = np.empty((cap, 5))
    c = 0
    for k in range(n):
        xi, yi = pos[k, 0], pos[k, 1]
        jx0, jx1, _, jy1 = stencil(xi, yi, x0, y0, cell_size, nx, ny, reach)
        cy = min(max(int((yi - y0) / cell_size), 0), ny - 1)
        for jy in range(cy, jy1 + 1):
            m0 = k + 1 if jy == cy else cell_start[jy * nx + jx0]
            for m in range(m0, cell_start[jy * nx + jx1 + 1]):
                dx, dy = xi - pos[m, 0], yi - pos[m, 1]
                r2 = dx * dx + dy * dy
                if r2 >= 4.0 * h * h or r2 == 0.0:
                    continue
                if order[k] >= n_fluid and order[m] >= n_fluid:
                    continue
                if blocked_pair(xi, yi, pos[m, 0], pos[m, 1], blocking, k, m):
                    continue
                r = math.sqrt(r2)
                other[c] = m
                geometry[c, GX], geometry[c, GY], geometry[c, GR2] = dx, dy, r2
                geometry[c, GF] = dwdr_of(kernel, r, h) / r
                geometry[c, GW] = w_of(kernel, r, h)
                c += 1
        start[k + 1] = c
    return start, other[:c].copy(), geometry[:c].copy()


@njit(cache=True, fastmath=True)
def acoustic_rates(start, other, geometry, vel, rho, pres, mass, sound, h, eta2h2, alpha,
                   beta, sums):  # fmt: skip
    """drho, acc and the XSPH sum (sums' columns 0, 1-2, 3-4) of every sorted particle
    over the frozen pairs, with the particles' present velocity, density and pressure;
    each pair's terms go to both its particles, as in the pair loop."""
    n = rho.shape[0]
    sums[:] = 0.0
    for k in range(n):
        ui, wi, mi, rhoi, ci = vel[k, 0], vel[k, 1], mass[k], rho[k], sound[k]
        pk = pres[k] / (rhoi * rhoi)
        dr = ax = ay = sx = sy = 0.0
        for q in range(start[k], start[k + 1]):
            j = other[q]
            dx, dy, r2 = geometry[q, GX], geometry[q, GY], geometry[q, GR2]
            fr, w = geometry[q, GF], geometry[q, GW]
            du, dw = ui - vel[j, 0], wi - vel[j, 1]
            vdotr = du * dx + dw * dy
            inv_rhobar = 2.0 / (rhoi + rho[j])
            pj = pres[j] / (rho[j] * rho[j])
            visc = artificial_viscosity(vdotr, r2, h, eta2h2, alpha, beta,
                                        0.5 * (ci + sound[j]), inv_rhobar)  # fmt: skip
            coef_i = momentum(mass[j], pk, pj, visc, fr)
            coef_j = momentum(mi, pj, pk, visc, fr)
            si, sj = xsph_weight(mass[j], inv_rhobar, w), xsph_weight(mi, inv_rhobar, w)
            dr += continuity(mass[j], vdotr, fr)
            ax += coef_i * dx
            ay += coef_i * dy
            sx -= si * du
            sy -= si * dw
            sums[j, 0] += continuity(mi, vdotr, fr)
            sums[j, 1] -= coef_j * dx
            sums[j, 2] -= coef_j * dy
            sums[j, 3] += sj * du
            sums[j, 4] += sj * dw
        sums[k, 0] += dr
        sums[k, 1] += ax
        sums[k, 2] += ay
        sums[k, 3] += sx
        sums[k, 4] += sy
    return sums


def field_of(sim, state):
    """The field, its blocking lists and the pair parameters of the state."""
    kin = sim.motion.kinematics(state.t)
    vel_n, rho_n = state.predicted()
    body = sim.motion.uniform_body_force(kin, sim.case.gravity)
    fld = sim.scheme.field(state.pos, vel_n, rho_n, state.mass, body, state.divr)
    return fld, sim.scheme.blocking(fld, sim.blocking_segments())


def check_against_pair_loop(sim, fld, blk, lists):
    """The acoustic loop at the list's instant against the pair loop without shifting:
    the largest difference of drho, acc and XSPH over their largest size."""
    prm, grid = sim.scheme.pair_parameters, sim.scheme.grid.search
    out = allocate_rates(fld.n_fluid)
    pair_rates_of(prm.kernel, False, prm.delta_coef > 0.0)(fld, grid, prm, blk, out, 1)
    sums = acoustic(fld, prm, lists)
    fluid = fld.order < fld.n_fluid
    i = fld.order[fluid]
    worst = 0.0
    for ref, got in ((out.drho, sums[fluid, 0]), (out.acc, sums[fluid, 1:3]),
                     (out.xsph, prm.xsph * sums[fluid, 3:5])):  # fmt: skip
        worst = max(worst, float(np.max(np.abs(ref[i] - got)) / np.max(np.abs(ref))))
    return worst


def acoustic(fld, prm, lists, sums=None):
    sums = np.empty((len(fld.rho), 5)) if sums is None else sums
    return acoustic_rates(*lists, fld.vel, fld.rho, fld.pres, fld.mass, fld.sound, prm.h,
                          prm.eta2h2, prm.alpha, prm.beta, sums)  # fmt: skip


def loop_costs(sim, fld, blk, repeats, calls=10):
    """ms a call, 1 thread, best of `repeats` rounds in turns: the pair loop with and
    without shifting, the acoustic loop on the frozen list, building the list."""
    prm, grid = sim.scheme.pair_parameters, sim.scheme.grid.search
    diffusing = prm.delta_coef > 0.0
    out = allocate_rates(fld.n_fluid)
    sums = np.empty((len(fld.rho), 5))
    lists = frozen_pairs(fld.pos, fld.order, fld.n_fluid, fld.cell_start, grid, prm.h,
                         prm.kernel, blk)  # fmt: skip
    parts = {
        "pair loop, shifting": lambda: pair_rates_of(prm.kernel, True, diffusing)(
            fld, grid, prm, blk, out, 1),
        "pair loop, no shifting": lambda: pair_rates_of(prm.kernel, False, diffusing)(
            fld, grid, prm, blk, out, 1),
        "acoustic loop": lambda: acoustic(fld, prm, lists, sums),
        "building the list": lambda: frozen_pairs(fld.pos, fld.order, fld.n_fluid,
                                                  fld.cell_start, grid, prm.h, prm.kernel, blk),
    }  # fmt: skip
    for f in parts.values():
        f()  # compiled before timing
    best = dict.fromkeys(parts, np.inf)
    for _ in range(repeats):
        for name, f in parts.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                f()
            best[name] = min(best[name], 1e3 * (time.perf_counter() - t0) / calls)
    return best, lists


SEARCH = ("mirror_ghosts", "sort_into_cells", "particle_blockers", "bin_blockers")


def step_costs(sim, state, solids, steps, repeats):
    """ms a coupled step (best of `repeats` rounds of `steps` steps), and within it the
    pair loop and the neighbour search an acoustic step skips, each timed by a wrapper."""
    spent = {"pair loop": 0.0, "search": 0.0}

    def timed(fn, key):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            out = fn(*a, **k)
            spent[key] += time.perf_counter() - t0
            return out

        return wrapper

    # the names as sphfem.fluid.solver imported them, which its calls look up
    saved = {name: getattr(solver, name) for name in ("pair_rates", *SEARCH)}
    solver.pair_rates = timed(saved["pair_rates"], "pair loop")
    for name in SEARCH:
        setattr(solver, name, timed(saved[name], "search"))
    best = None
    try:
        restore_solids(sim, solids, state.t)
        run_steps(sim, state, 5, {"fluid": 0.0, "advance": 0.0})
        for _ in range(repeats):
            restore_solids(sim, solids, state.t)
            spent.update({"pair loop": 0.0, "search": 0.0})
            t0 = time.perf_counter()
            run_steps(sim, state, steps, {"fluid": 0.0, "advance": 0.0})
            wall = time.perf_counter() - t0
            row = {"step": wall, **spent}
            if best is None or row["step"] < best["step"]:
                best = row
    finally:
        for name, fn in saved.items():
            setattr(solver, name, fn)
    return {k: 1e3 * v / steps for k, v in best.items()}


def advection_share(series, state, c0):
    """mean(|v|max) / (c0 + mean(|v|max)): advection steps (0.25 h / |v|max) over
    acoustic ones (0.25 h / (c0 + |v|max)) in a run, from a series.csv's max_speed
    column (rows evenly spaced in time), or the state's |v|max."""
    if series:
        lines = [ln for ln in Path(series).read_text().splitlines() if not ln.startswith("#")]
        header = [c.split(" [")[0] for c in lines[0].split(",")]
        data = np.genfromtxt(lines[1:], delimiter=",")
        v = float(np.mean(data[:, header.index("max_speed")]))
    else:
        v = float(np.max(np.hypot(*state.predicted()[0].T)))
    return v / (c0 + v), v


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--settle", type=float, default=0.3)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--states", default=None)
    ap.add_argument("--series", default=None, help="a run's series.csv (its max_speed)")
    args = ap.parse_args()
    sim, state, solids = developed_once("headline_baffle", args.settle, args.states)
    restore_solids(sim, solids, state.t)
    numba.set_num_threads(1)
    fld, blk = field_of(sim, state)
    loops, lists = loop_costs(sim, fld, blk, args.repeats)
    error = check_against_pair_loop(sim, fld, blk, lists)
    n = len(fld.rho)
    print(f"headline_baffle: particles={fld.n_fluid} ghosts={fld.n_ghost} "
          f"pairs_per_particle={len(lists[1]) / n:.2f} threads=1")  # fmt: skip
    for name, ms in loops.items():
        print(f"  {name}: {ms:.3f} ms a call")
    print(f"  acoustic loop against the pair loop without shifting: largest difference "
          f"{error:.1e} of the rates' size")  # fmt: skip
    acoustic_share = loops["acoustic loop"] / loops["pair loop, shifting"]
    build_share = loops["building the list"] / loops["pair loop, shifting"]
    numba.set_num_threads(args.threads)
    step = step_costs(sim, state, solids, args.steps, args.repeats)
    share, vmean = advection_share(args.series, state, sim.case.sound_speed)
    pair = step["pair loop"]
    acoustic_step = step["step"] - pair - step["search"] + acoustic_share * pair
    advection_step = step["step"] + build_share * pair
    projected = (1.0 - share) * acoustic_step + share * advection_step
    print(f"coupled step, threads={args.threads}: {step['step']:.3f} ms, of which the pair "
          f"loop {pair:.3f} ms and the neighbour search {step['search']:.3f} ms")  # fmt: skip
    print(f"  acoustic step (its pair loop {acoustic_share:.2f} of the pair loop's cost, no "
          f"search): {acoustic_step:.3f} ms; advection step (and the list, "
          f"{build_share:.2f} of the pair loop): {advection_step:.3f} ms")  # fmt: skip
    print(f"  advection steps: {share:.3f} of the steps (mean |v|max {vmean:.2f} m/s, "
          f"c0 {sim.case.sound_speed:g} m/s); projected {projected:.3f} ms a step")  # fmt: skip
    print(f"dual_time_step_ceiling={step['step'] / projected:.2f}")


if __name__ == "__main__":
    with one_blas_thread():  # as Simulation.run steps (sphfem.threads)
        main()
