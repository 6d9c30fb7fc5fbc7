"""The paper's tank across its range of baffle stiffness: runs examples/headline_baffle.toml
with each Young's modulus given, all else as the example (or as --set changes it), and
prints a table row for each: finished or how it stopped, steps, wall time, the tip's
largest horizontal displacement, the closest pair of particles after the first 0.1 s
(its least and median over the series' rows, in spacings) and the baffle's contact
work and energy (kinetic + strain) at the end.

    python validation/soft_baffles.py E [E ...] [--spacing 0.003] [--end 1.5]
        [--set KEY=VALUE ...] [--out DIR] [--table FILE.md] [--threads N]
    python validation/soft_baffles.py --from-runs DIR --table FILE.md

With --out each run writes its folder DIR/E<E> (series, status; no snapshots), and a
folder that holds a finished run is read back instead of run again; --table writes the
rows (with the command) as a Markdown table. The nine-run table of docs/soft_baffles.md
is made from the study's runs at the paper's resolution:

    sphfem study --out docs/study --moduli 1e11,1e10,1e9,1e8,5e7,1e7,5e6,2e6,1e6 --workers 2
    python validation/soft_baffles.py --from-runs docs/study/runs \
        --table docs/soft_baffles/table.md

A steel-density strip 3 mm thick buckles under its own weight when it is taller than
(7.837 EI / (rho g t))^(1/3) (Greenhill): about 44 mm at E = 1e6 Pa, 55 mm at 2e6, 75 mm
at 5e6 and 94 mm at 1e7 (plane strain, dry), against the baffle's 80 mm; the example's
1100 kg/m^3 moves those to 85, 107, 145 and 183 mm.
"""

import argparse
import json
import shlex
import time
from pathlib import Path

import numpy as np

from sphfem.case import load_case
from sphfem.output.rundir import read_status
from sphfem.output.series import read_series
from sphfem.simulation import Simulation, SimulationUnstable

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "headline_baffle.toml"
NINE = (1e11, 1e10, 1e9, 1e8, 5e7, 1e7, 5e6, 2e6, 1e6)  # the range of docs/soft_baffles.md
SETTLE = 0.1  # s: the closest pair is judged after this (the water's start at rest)


def baffle_case(young, spacing, end_time, settings=()):
    return load_case(
        EXAMPLE,
        settings=[
            f"end_time={end_time}",
            f"resolution.spacing={spacing}",
            "output.snapshot_interval=0",
            f"solids.0.material.young={young}",
            *settings,
        ],
    )


def summary(series, spacing, end_time, steps, wall, stopped=None):
    """The table's figures of one run from its series (dict of arrays)."""
    late = series["t"] >= SETTLE
    pair = series["closest_pair"][late] / spacing
    return {
        "finished": stopped is None,
        "stopped": stopped,
        "t_end": float(series["t"][-1]),
        "steps": int(steps),
        "wall_s": float(wall),
        "max_tip_mm": 1e3 * float(np.abs(series["baffle_ux_tip"]).max()),
        "pair_min_dx": float(pair.min()) if pair.size else float("nan"),
        "pair_median_dx": float(np.median(pair)) if pair.size else float("nan"),
        "contact_work": float(series["baffle_contact_work"][-1]),
        "solid_energy": float(series["baffle_kinetic"][-1] + series["baffle_strain"][-1]),
        "end_time": end_time,
    }


def run_one(young, args):
    case = baffle_case(young, args.spacing, args.end, args.set)
    folder = None if args.out is None else Path(args.out) / f"E{young:.0e}"
    status = (read_status(folder) or {}) if folder is not None else {}
    if folder is not None:
        done = folder / "summary.json"
        if status.get("state") in ("finished", "failed") and done.exists():
            return json.loads(done.read_text())
    # an interrupted run continues from its last checkpoint (its wall time is then this
    # process's alone, and the summary says so)
    resume = (
        folder is not None
        and (folder / "checkpoint.h5").exists()
        and status.get("state") != "finished"
    )
    sim = Simulation(case)
    wall = time.perf_counter()
    stopped = None
    try:
        res = sim.run(out=folder, force=folder is not None and not resume, resume=resume)
        series, steps = res.series, res.steps
    except SimulationUnstable as exc:
        stopped = str(exc)
        steps = sim.state.step
        series = read_series(folder) if folder is not None else None
    wall = time.perf_counter() - wall
    if series is None:  # stopped without a folder: no series to read
        return {"finished": False, "stopped": stopped, "steps": steps, "wall_s": wall}
    row = summary(series, args.spacing, args.end, steps, wall, stopped) | {"young": young}
    row["resumed"] = bool(resume)
    if folder is not None:
        (folder / "summary.json").write_text(json.dumps(row, indent=2) + "\n")
    return row


def study_row(folder: Path) -> dict | None:
    """The table's row of one of `sphfem study`'s run folders (summary.json and the
    series), None while it has no summary (not run, or running)."""
    done = folder / "summary.json"
    if not done.exists():
        return None
    info = json.loads(done.read_text())
    case = load_case(folder / "case.toml")
    stopped = None if info["state"] == "finished" else info.get("message", info["state"])
    series = read_series(folder)
    # the run's own step count (a resumed run's summary counts those since the resume)
    steps = int(series["step"][-1]) if "step" in series else info["steps"]
    row = summary(series, case.resolution.spacing, case.end_time, steps, info["wall_s"], stopped)
    return row | {"young": case.solids[0].material.young, "resumed": info.get("resumed", False)}


def table(rows, command):
    head = (
        "| E [Pa] | finished | steps | wall [s] | max tip abs(ux) [mm] | closest pair min "
        "[dx] | closest pair median [dx] | contact work [J/m] | solid energy [J/m] |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    )
    lines = []
    for r in rows:
        fin = "yes" if r["finished"] else f"no, at {r.get('t_end', float('nan')):.3f} s"
        lines.append(
            f"| {r['young']:.0e} | {fin} | {r['steps']} | {r['wall_s']:.0f}"
            f"{' (since its resume)' if r.get('resumed') else ''} | "
            f"{r['max_tip_mm']:.2f} | {r['pair_min_dx']:.3f} | {r['pair_median_dx']:.3f} | "
            f"{r['contact_work']:.4g} | {r['solid_energy']:.4g} |"
        )
    return f"Reproduce: `{command}`\n\n" + head + "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("young", type=float, nargs="*", help="Young's moduli [Pa]")
    ap.add_argument(
        "--from-runs",
        default=None,
        help="write --table from the run folders of `sphfem study` in this folder instead",
    )
    ap.add_argument("--spacing", type=float, default=0.005, help="dx [m]")
    ap.add_argument("--end", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE case setting")
    ap.add_argument("--out", default=None, help="folder for the runs' folders")
    ap.add_argument("--table", default=None, help="write the rows here (Markdown)")
    ap.add_argument("--threads", type=int, default=0, help="Numba threads (0 = all)")
    args = ap.parse_args()
    if args.from_runs:
        rows = [r for f in sorted(Path(args.from_runs).glob("E*")) if (r := study_row(f))]
        rows.sort(key=lambda r: -r["young"])
        command = (
            "sphfem study --out docs/study --moduli "
            + ",".join(f"{r['young']:.0e}" for r in rows or [{"young": e} for e in NINE])
            + f" --workers 2 && python validation/soft_baffles.py --from-runs {args.from_runs}"
            f" --table {args.table}"
        )
        Path(args.table).write_text(table(rows, command))
        print(Path(args.table).read_text())
        return
    if args.threads:
        import numba

        numba.set_num_threads(args.threads)
    rows = []
    for young in args.young:
        row = run_one(young, args)
        row["young"] = young
        rows.append(row)
        how = "finished" if row["finished"] else f"stopped: {row['stopped']}"
        print(f"E = {young:.3g} Pa: {how}; " + json.dumps(row), flush=True)
        if args.table:
            write_table(args)


def write_table(args):
    """The table of every run summarised in --out (all of them, whichever process ran
    them: a sweep may be split across processes), stiffest first; without --out, none."""
    if args.out is None:
        return
    done = [json.loads(f.read_text()) for f in Path(args.out).glob("E*/summary.json")]
    done.sort(key=lambda r: -r["young"])
    moduli = " ".join(f"{r['young']:.0e}" for r in done)
    extra = "".join(f" --set {shlex.quote(x)}" for x in args.set)
    command = (
        f"python validation/soft_baffles.py {moduli} --spacing {args.spacing} --end {args.end}"
        f"{extra} --out {args.out} --table {args.table}"
    )
    Path(args.table).parent.mkdir(parents=True, exist_ok=True)
    Path(args.table).write_text(table(done, command))


if __name__ == "__main__":
    main()
