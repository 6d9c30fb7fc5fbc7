"""What a run's results owe to its time step: runs of one case that differ in their CFL
number (or in anything else) set beside a reference run of it, row by row.

    python validation/time_step.py REF RUN [RUN ...] [--after 1.0]

Each argument is a run's folder (its series.csv or series.h5 and case.toml). For each run
it prints its CFL number, shifting strength, steps, the baffle tip's largest horizontal
displacement and its RMS over t >= --after (each against the reference's), the RMS of
the difference between the run's tip series and the reference's over the same span
(interpolated onto the reference's rows, relative to the reference's RMS), the same for
the free surface at the left wall (relative to the RMS of its rise above the water's
depth) and the closest pair of fluid particles after 0.5 s, in spacings. The time-step
tables of docs/performance.md come from

    sphfem sweep examples/headline_baffle.toml --vary scheme.cfl=0.25,0.3,0.35,0.4 \
        --vary solids.0.material.young=1e7,1e9 --set resolution.spacing=0.003 \
        --out docs/study/time_step --workers 2
    cd docs/study/time_step
    python ../../../validation/time_step.py scheme.cfl-0.25__solids.0.material.young-1e7 \
        scheme.cfl-0.*__solids.0.material.young-1e7

(and likewise for 1e9 and the other folders of docs/study/time_step). The dual time
stepping's runs there (dual_E1e7, dual_E1e9, paper_dual) are

    sphfem run examples/headline_baffle.toml --out docs/study/time_step/dual_E1e7 \
        --set 'scheme.time_stepping="dual"' --set resolution.spacing=0.003 \
        --set solids.0.material.young=1e7 --threads 1

(1e9 likewise; paper_dual without the spacing and the modulus, with 2 threads, and
paper_dual_2 the same again on the pair loop that inlines its batch once), each set
beside its single-step run (scheme.cfl-0.25__..., paper_cfl0.25). paper_cfl0.25_2 is
paper_cfl0.25 again on that loop, its rates at round-off from the first's:

    sphfem run examples/headline_baffle.toml --out paper_cfl0.25_2 --threads 2

The paper's resolution across the moduli: dual_paper_E1e+11 and dual_paper_E1e+06 are
the runs of

    sphfem study --out STUDY --moduli 1e11,1e6 --workers 2 --threads 1 \
        --set 'scheme.time_stepping="dual"'

set beside docs/study/runs/E1e+11 and E1e+06, and single_paper_E1e+11 is

    sphfem run docs/study/runs/E1e+11/case.toml --out single_paper_E1e+11 --threads 2
"""

import argparse
from pathlib import Path

import numpy as np

from sphfem.case import load_case
from sphfem.metrics import history_error
from sphfem.output.series import read_series


def rms(a):
    return float(np.sqrt(np.mean(a * a)))


class Reference:
    """The reference run, read once: its series, its water's depth and its span t >= after."""

    def __init__(self, folder, after):
        self.series = read_series(folder)
        self.depth = max(b.y[1] for b in load_case(Path(folder) / "case.toml").fluid.blocks)
        self.late = self.series["t"] >= after

    def column(self, name):
        """(t, values) of the reference's column over its span."""
        return self.series["t"][self.late], self.series[name][self.late]


def compare(ref: Reference, run):
    """The figures of `run` (a folder) against the reference: a dict of them."""
    case = load_case(Path(run) / "case.toml")
    s = read_series(run)
    t_r, tip_r = ref.column("baffle_ux_tip")
    tip = np.interp(t_r, s["t"], s["baffle_ux_tip"])
    _, eta_r = ref.column("eta_left")
    # the differences interpolated onto the reference's rows (metrics.history_error)
    tip_diff = history_error(s["t"], s["baffle_ux_tip"], t_r, tip_r).rms
    eta_diff = history_error(s["t"], s["eta_left"], t_r, eta_r).rms
    return {
        "cfl": case.scheme.cfl,
        "shifting_strength": case.scheme.shifting_strength,
        "steps": int(s["step"][-1]),
        "max_tip_mm": 1e3 * float(np.max(np.abs(s["baffle_ux_tip"]))),
        "max_tip_ref_mm": 1e3 * float(np.max(np.abs(ref.series["baffle_ux_tip"]))),
        "rms_tip_mm": 1e3 * rms(tip),
        "rms_tip_ref_mm": 1e3 * rms(tip_r),
        "tip_difference": tip_diff / rms(tip_r),
        "surface_difference": eta_diff / rms(eta_r - ref.depth),
        "closest_pair_dx": float(np.min(s["closest_pair"][s["t"] >= 0.5]))
        / case.resolution.spacing,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ref")
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--after", type=float, default=1.0, help="the RMS span's start [s]")
    args = ap.parse_args()
    print(f"against {args.ref} (t >= {args.after:g} s for the RMS and the differences)")
    print("| C | S | steps | largest tip [mm] | RMS tip [mm] | tip series' difference | "
          "left-wall surface's difference | closest pair [dx] |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    ref = Reference(args.ref, args.after)
    for run in args.runs:
        f = compare(ref, run)
        print(
            f"| {f['cfl']:g} | {f['shifting_strength']:g} | {f['steps']:,} | "
            f"{f['max_tip_mm']:.2f} ({100 * (f['max_tip_mm'] / f['max_tip_ref_mm'] - 1):+.1f} %) | "
            f"{f['rms_tip_mm']:.3f} ({100 * (f['rms_tip_mm'] / f['rms_tip_ref_mm'] - 1):+.1f} %) | "
            f"{100 * f['tip_difference']:.1f} % | {100 * f['surface_difference']:.1f} % | "
            f"{f['closest_pair_dx']:.3f} |"
        )


if __name__ == "__main__":
    main()
