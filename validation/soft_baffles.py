"""How the paper's tank with a soft baffle ends: runs examples/headline_baffle.toml with
each Young's modulus given (steel's density, as METHOD.md's default), all else as the
example at the chosen spacing, and prints for each whether it finished, with the tip's
largest horizontal displacement, or the message it stopped with.

    python validation/soft_baffles.py [--spacing 0.005] [--end 1.0]
        [--method contact|wall_particles] [--gap G] E [E ...]

`--gap`: the contact's gap in fluid spacings ([coupling] gap; the case's default if
not given). For each finished run it also prints the closest pair of particles over
the last half of the run (the series' `closest_pair`), in spacings: particles that
pair up come within a few thousandths of a spacing.

A steel-density strip 3 mm thick buckles under its own weight when it is taller than
(7.84 EI / (rho g t))^(1/3): about 44 mm at E = 1e6 Pa, 55 mm at 2e6, 75 mm at 5e6 and
94 mm at 1e7 (plane strain, dry), against the baffle's 80 mm.
"""

import argparse
import time
import tomllib
from pathlib import Path

import numpy as np

from sphfem.case import case_from_dict, merge
from sphfem.simulation import Simulation, SimulationUnstable

ROOT = Path(__file__).resolve().parents[1]


def baffle_case(young, spacing, end_time, method, gap=None):
    data = tomllib.loads((ROOT / "examples" / "headline_baffle.toml").read_text())
    data = merge(
        data,
        {
            "end_time": end_time,
            "resolution": {"spacing": spacing},
            "coupling": {"method": method} | ({} if gap is None else {"gap": gap}),
            "output": {"snapshot_interval": 0},
        },
    )
    data["solids"][0]["material"]["young"] = young
    return case_from_dict(data, ROOT / "examples")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("young", type=float, nargs="+", help="Young's moduli [Pa]")
    ap.add_argument("--spacing", type=float, default=0.005, help="dx [m]")
    ap.add_argument("--end", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--method", choices=("contact", "wall_particles"), default="contact")
    ap.add_argument("--gap", type=float, default=None, help="contact gap [spacings]")
    args = ap.parse_args()
    for young in args.young:
        case = baffle_case(young, args.spacing, args.end, args.method, args.gap)
        wall = time.perf_counter()
        try:
            res = Simulation(case).run()
        except SimulationUnstable as exc:
            print(f"E = {young:.3g} Pa: stopped after {time.perf_counter() - wall:.0f} s: {exc}")
            continue
        s = res.series
        tip = 1e3 * np.abs(s["baffle_ux_tip"]).max()
        late = s["t"] >= 0.5 * args.end
        pair = s["closest_pair"][late] / args.spacing
        print(
            f"E = {young:.3g} Pa: finished {args.end} s ({res.steps} steps, "
            f"{time.perf_counter() - wall:.0f} s wall); largest tip |ux| {tip:.1f} mm; "
            f"closest pair over the last half {pair.min():.2g} dx (median {np.median(pair):.2g})"
        )


if __name__ == "__main__":
    main()
