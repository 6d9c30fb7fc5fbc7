"""Copy a study's ended runs into the committed study (docs/study), as each finishes:
the case as run, its status, its summary and its series (CSV, every digit), without the
checkpoint, the HDF5 file or the snapshots. The free-surface profile's columns
(eta_profile_*) are left out unless --profile: the report draws the profile of the
paper's spacing only, and they are two thirds of a series' size.

    python tools/keep_runs.py /work/runs/study docs/study            # runs/ and explain/

A run already kept is skipped when its summary is the same, and refused otherwise:
results are never silently overwritten.
"""

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path

KEEP = ("case.toml", "status.json", "summary.json")


def ended(folder: Path) -> bool:
    status = folder / "status.json"
    if not (folder / "summary.json").exists() or not status.exists():
        return False
    return json.loads(status.read_text()).get("state") in ("finished", "failed")


def copy_series(src: Path, dst: Path, profile: bool) -> None:
    with open(src, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    keep = [k for k, h in enumerate(rows[0]) if profile or not h.startswith("eta_profile_")]
    with open(dst, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        for r in rows:
            w.writerow([r[k] for k in keep])


def keep_run(src: Path, dst: Path, profile: bool) -> str:
    if dst.exists():
        same = (dst / "summary.json").read_text() == (src / "summary.json").read_text()
        if same:
            return "kept before"
        raise SystemExit(f"{dst}: holds another result than {src}; not overwritten")
    tmp = dst.with_name(dst.name + ".part")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in KEEP:
        shutil.copy2(src / name, tmp / name)
    copy_series(src / "series.csv", tmp / "series.csv", profile)
    tmp.rename(dst)
    return "kept"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="a study's folder (the --out of sphfem study)")
    ap.add_argument("dest", type=Path, help="the committed study's folder")
    ap.add_argument("--profile", action="store_true", help="keep the eta_profile_* columns")
    args = ap.parse_args(argv)
    folders = sorted(args.source.glob("runs/E*")) + sorted(args.source.glob("explain/*/runs/E*"))
    for src in folders:
        if src.is_dir() and ended(src):
            dst = args.dest / src.relative_to(args.source)
            print(f"{dst}: {keep_run(src, dst, args.profile)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
