"""Parameter sweeps: one case file, the product of several settings' values, one run
folder each, and one table of all runs.

A sweep stands above the loop and uses only what a user's script could: `load_case`
with `--set` settings, `Simulation.run` into a folder, the folder's series. It resumes:
a run whose folder holds a finished (or a stopped) run with its summary is read back, an
interrupted one continues from its last checkpoint.
"""

import csv
import itertools
import json
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from sphfem.case import CaseError, load_case
from sphfem.output.rundir import RunFolderError, read_status
from sphfem.output.runner import DiskFull
from sphfem.output.series import read_series

SUMMARY = "summary.json"
TABLE = "sweep.csv"
SETTLE = 0.1  # s: the closest pair is judged after the water's start


@dataclass(frozen=True)
class Variant:
    """One run of a sweep: its settings (KEY=VALUE texts) and its folder's name."""

    settings: tuple[str, ...]
    label: str | None = None  # the folder's name; default: from the settings

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        parts = [re.sub(r"[^A-Za-z0-9._+-]", "_", s.replace("=", "-")) for s in self.settings]
        return "__".join(parts) or "base"

    @property
    def values(self) -> dict[str, str]:
        return dict(s.split("=", 1) for s in self.settings)


def split_values(text: str) -> list[str]:
    """V1,V2,... split at the commas outside brackets and quotes (a value may be a TOML
    array: [0.1, 0.2])."""
    out, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return out


def variants(varies: list[str]) -> list[Variant]:
    """The product of `--vary KEY=V1,V2,...` items, in the order given (the last key
    varies fastest)."""
    axes = []
    for item in varies:
        key, sep, text = (p.strip() for p in item.partition("="))
        values = split_values(text) if sep else []
        if not key or not values or any(v == "" for v in values):
            raise CaseError(
                f"--vary takes KEY=V1,V2,... (a dotted key of the case file), not {item!r}"
            )
        axes.append([f"{key}={v}" for v in values])
    return [Variant(tuple(combo)) for combo in itertools.product(*axes)]


def check_variants(case_file, variants_, settings=()) -> None:
    """Load every variant's case before any run starts, so a bad key or value is named
    first (CaseError, with the variant's settings)."""
    for v in variants_:
        try:
            load_case(case_file, settings=[*settings, *v.settings])
        except CaseError as exc:
            raise CaseError(f"sweep run {' '.join(v.settings)}: {exc}") from None


def summarise(series: dict, spacing: float | None) -> dict:
    """The figures of the sweep's table from a run's series: the largest |ux| of each
    solid's recorded points [mm], the largest probe pressure [Pa], the closest pair
    after the first 0.1 s [dx] and the largest particle speed [m/s]."""
    out = {}
    for c, v in series.items():
        if "_ux_" in c:
            out[f"max_abs_{c}_mm"] = 1e3 * float(np.abs(v).max())
    pressures = [v for c, v in series.items() if c.startswith("p_")]
    if pressures:
        out["max_probe_pressure_Pa"] = float(max(np.nanmax(p) for p in pressures))
    if "closest_pair" in series and spacing:
        late = series["closest_pair"][series["t"] >= SETTLE]
        if late.size:
            out["closest_pair_min_dx"] = float(late.min() / spacing)
    if "max_speed" in series:
        out["max_speed_m_s"] = float(series["max_speed"].max())
    return out


def exit_with(parent: int, poll: float = 0.5) -> None:
    """End this worker process when process `parent` is gone: a sweep killed outright
    (SIGKILL) takes its runs with it, instead of leaving them to finish unwatched, and
    its next start resumes them from their checkpoints."""
    import threading

    def watch():
        while True:
            time.sleep(poll)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def run_variant(case_file, variant: Variant, root, settings=(), threads=1, parent=None) -> dict:
    """Run (or read back, or resume) one variant in ROOT/<name>; its row of the table.
    `parent`: the pid of the sweep that spawned this worker (see `exit_with`)."""
    import numba

    if parent is not None:
        exit_with(parent)
    from sphfem.simulation import Simulation, SimulationUnstable

    if threads:
        numba.set_num_threads(threads)
    folder = Path(root) / variant.name
    row = {"run": variant.name, **variant.values}
    status = read_status(folder) or {}
    if (folder / SUMMARY).exists() and status.get("state") in ("finished", "failed"):
        return json.loads((folder / SUMMARY).read_text())
    case = load_case(case_file, settings=[*settings, *variant.settings])
    resume = (folder / "checkpoint.h5").exists() and status.get("state") != "finished"
    resumed_from = checkpoint_time(folder) if resume else None
    sim = Simulation(case)
    wall = time.perf_counter()
    try:
        # a folder without a summary holds no finished result: without a checkpoint to
        # continue from, its run starts again
        sim.run(out=folder, resume=resume, force=not resume)
        row["state"], row["message"] = "finished", ""
    except SimulationUnstable as exc:
        row["state"], row["message"] = "failed", str(exc)
    except (DiskFull, MemoryError) as exc:
        # not the case's doing: no summary, so that the sweep's next start resumes it
        return row | {"state": "stopped", "message": str(exc) or type(exc).__name__}
    except RunFolderError as exc:
        return row | {"state": "error", "message": str(exc)}
    series = read_series(folder)
    spacing = case.resolution.spacing if case.resolution else None
    row |= {
        "resumed": resume,
        "resumed_from_s": resumed_from,
        "t_end": float(series["t"][-1]),
        "steps": int(series["step"][-1]),  # from the run's start, resumed or not
        "wall_s": time.perf_counter() - wall,  # this process's (since a resume)
    }
    row |= summarise(series, spacing)
    (folder / SUMMARY).write_text(json.dumps(row, indent=2) + "\n", encoding="utf-8")
    return row


def checkpoint_time(folder: Path) -> float | None:
    """The simulated time of the folder's checkpoint (None when it cannot be read)."""
    import h5py

    try:
        with h5py.File(Path(folder) / "checkpoint.h5", "r") as f:
            return float(f.attrs["t"])
    except (OSError, KeyError):
        return None


def read_table(path: Path) -> list[dict]:
    """The rows of a sweep's table (none where there is no table yet)."""
    if not Path(path).exists():
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def write_table(rows: list[dict], path: Path) -> None:
    """All rows as one CSV table, columns in order of first appearance."""
    columns = []
    for r in rows:
        columns += [c for c in r if c not in columns]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)


def run_variants(
    case_file, todo, out, settings=(), workers=1, threads=1, report=None, scheduler=None, tick=None
):
    """Run the variants into OUT/<name>: `workers` processes of `threads` Numba threads
    each on this machine, or on the Dask cluster at `scheduler` (tcp://host:port; its
    workers must see OUT). OUT/sweep.csv holds the table, rewritten as runs end;
    `report(row)` is called as each ends, `tick()` every second or two while they go on
    (a progress display; see `progress`). Returns the rows in the variants' order."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict] = {}
    names = {v.name for v in todo}
    # the rows of runs an earlier sweep into OUT made, which this one does not: kept first
    earlier = [r for r in read_table(out / TABLE) if r.get("run") not in names]

    def done(row):
        rows[row["run"]] = row
        write_table(earlier + [rows[v.name] for v in todo if v.name in rows], out / TABLE)
        if report is not None:
            report(row)

    args = {v.name: (case_file, v, out, tuple(settings), threads) for v in todo}
    if scheduler is None and workers <= 1 and tick is None:
        for a in args.values():
            done(run_variant(*a))
    elif scheduler is None:
        run_in_processes(args, workers, done, tick)
    else:
        from distributed import Client

        with Client(scheduler) as client:
            # pure=False: a run is not a cacheable function of its arguments (it resumes).
            # A worker lost while it runs one is the scheduler's to retry elsewhere
            # (distributed.scheduler.allowed-failures times): the retry resumes from the
            # run's checkpoint, and its row says resumed
            futures = {client.submit(run_variant, *a, pure=False): n for n, a in args.items()}
            _collect(futures, done, tick, lost=lambda name, exc: done(lost_row(args[name], exc)))
    return [rows[v.name] for v in todo]


MAX_LOSSES = 3  # times a run's worker may die before the sweep gives the run up


def run_in_processes(args: dict, workers: int, done, tick) -> None:
    """Each run in a pool of `workers` spawned processes. A worker that dies (killed, out
    of memory) breaks the pool; the runs it held go to a new pool and resume from their
    checkpoints, their rows counting `workers_lost`, up to MAX_LOSSES times a run."""
    losses = dict.fromkeys(args, 0)
    broken: list[str] = []

    def lost(name, exc):
        losses[name] += 1
        if losses[name] > MAX_LOSSES:
            done(lost_row(args[name], exc) | {"workers_lost": losses[name]})
        else:
            broken.append(name)

    def finished(row):
        done(row | {"workers_lost": losses[row["run"]]})

    left = list(args)
    while left:
        # spawned workers: each its own Numba thread pool, no state shared with this one
        with ProcessPoolExecutor(max(workers, 1), mp_context=get_context("spawn")) as pool:
            parent = os.getpid()
            futures = {pool.submit(run_variant, *args[n], parent): n for n in left}
            _collect(futures, finished, tick, lost)
        left = list(broken)
        broken.clear()


def lost_row(arg, exc) -> dict:
    """The row of a run given up: its worker died every time."""
    variant = arg[1]
    message = f"its worker died each time it ran it ({type(exc).__name__}: {exc})"
    return {"run": variant.name, **variant.values, "state": "lost", "message": message}


def _collect(futures: dict, done, tick, lost=None, poll=1.0):
    """Pass each future's row to `done` as it finishes, calling `tick` in between; a
    future whose worker died (its pool broken, its Dask worker killed) goes to
    `lost(name, exc)` instead. `futures`: future -> run name."""
    from concurrent.futures.process import BrokenProcessPool

    worker_died = (BrokenProcessPool,)
    try:
        from distributed.scheduler import KilledWorker

        worker_died += (KilledWorker,)
    except ImportError:
        pass
    pending = list(futures)
    while pending:
        finished = [f for f in pending if f.done()]
        for f in finished:
            pending.remove(f)
            exc = f.exception()
            if exc is not None and lost is not None and isinstance(exc, worker_died):
                lost(futures[f], exc)
            else:
                done(f.result())
        if tick is not None:
            tick()
        if pending and not finished:
            time.sleep(poll)


def progress(out, todo) -> list[dict]:
    """Each variant's progress from its folder: state, simulated time, end time and an
    ETA [s] from the rate its process has run at (None before it has one)."""
    rows = []
    for v in todo:
        status = read_status(Path(out) / v.name) or {"state": "waiting"}
        t, end = status.get("t"), status.get("end_time")
        eta = None
        wall, t0 = status.get("wall_s"), status.get("t_start", 0.0)
        if status["state"] == "running" and wall and t is not None and end and t > t0:
            eta = wall / (t - t0) * (end - t)
        rows.append({"run": v.name, "state": status["state"], "t": t, "end_time": end, "eta": eta})
    return rows
