"""Fingerprints of short runs of every example: a refactoring that must not change
results (issue "one loop, parts that plug in") is checked by the same fingerprints
before and after, with the same thread count.

    NUMBA_NUM_THREADS=1 python tools/series_fingerprint.py --save before.json
    NUMBA_NUM_THREADS=1 python tools/series_fingerprint.py --compare before.json

Each run is an example shortened (and coarsened where it is large); its fingerprint is
the SHA-256 of every series column and of the final state's arrays, bit for bit.
"""

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from sphfem.case import load_case
from sphfem.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NO_SNAPSHOTS = "output.snapshot_interval=0"
RUNS = {
    "dam_break": ("dam_break.toml", ["end_time=0.02", "resolution.spacing=0.004"]),
    "headline_tank": ("headline_tank.toml", ["end_time=0.05", "resolution.spacing=0.005"]),
    "headline_baffle": ("headline_baffle.toml", ["end_time=0.05", "resolution.spacing=0.005"]),
    "headline_baffle_soft": (
        "headline_baffle.toml",
        ["end_time=0.05", "resolution.spacing=0.005", "solids.0.material.young=2e6"],
    ),
    "baffle_no_slip": (
        "headline_baffle.toml",
        ["end_time=0.03", "resolution.spacing=0.005", 'coupling.contact="no_slip"'],
    ),
    "baffle_wall_particles": (
        "headline_baffle.toml",
        ["end_time=0.03", "resolution.spacing=0.005", 'coupling.method="wall_particles"'],
    ),
    "baffle_paper_scheme": (
        "headline_baffle.toml",
        ["end_time=0.03", "resolution.spacing=0.005", 'scheme.shifting="none"'],
    ),
    "baffle_plain_q4": (
        "headline_baffle.toml",
        ["end_time=0.03", "resolution.spacing=0.005", 'solids.0.element="q4"'],
    ),
    "hydrostatic_plate": ("hydrostatic_plate.toml", ["end_time=0.05"]),
    "antoci_gate": ("antoci_gate.toml", ["end_time=0.01", "resolution.spacing=0.005"]),
    "rolling_tank": ("rolling_tank.toml", ["end_time=0.05", "resolution.spacing=0.006"]),
    "baffle_step_load": ("baffle_step_load.toml", ["end_time=0.2"]),
}


def fingerprint(name):
    file, settings = RUNS[name]
    case = load_case(EXAMPLES / file, settings=[*settings, NO_SNAPSHOTS])
    sim = Simulation(case)
    result = sim.run()
    digest = hashlib.sha256()
    for key in sorted(result.series):
        digest.update(key.encode())
        digest.update(np.ascontiguousarray(result.series[key], dtype=float).tobytes())
    for key in sorted(result.state.ARRAYS):
        digest.update(np.ascontiguousarray(getattr(result.state, key)).tobytes())
    for body in sim.solids:
        digest.update(np.ascontiguousarray(body.state.u).tobytes())
    return {"sha256": digest.hexdigest(), "steps": result.steps, "rows": len(result.series["t"])}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", type=Path)
    ap.add_argument("--compare", type=Path)
    ap.add_argument("runs", nargs="*", default=list(RUNS))
    args = ap.parse_args()
    found = {}
    for name in args.runs:
        found[name] = fingerprint(name)
        print(name, found[name], flush=True)
    if args.save:
        args.save.write_text(json.dumps(found, indent=1))
    if args.compare:
        ref = json.loads(args.compare.read_text())
        changed = [n for n in found if ref.get(n, {}).get("sha256") != found[n]["sha256"]]
        print("changed:", ", ".join(changed) if changed else "none")
        sys.exit(1 if changed else 0)


if __name__ == "__main__":
    main()
