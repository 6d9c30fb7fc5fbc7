"""Command line: `sphfem run CASE.toml --out DIR`, `check`, `sweep`, `plot`, `schema`,
`examples`."""

import os
import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, ProgressColumn, TextColumn, TimeRemainingColumn
from rich.text import Text

from sphfem.case import CaseError, load_case
from sphfem.estimate import FIRST_RUN_COMPILING, check_fits, machine_memory
from sphfem.output.rundir import RunFolderError, check_folder
from sphfem.output.runner import DiskFull
from sphfem.simulation import Simulation, SimulationUnstable

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="SPH-FEM simulation of liquid sloshing in moving tanks.",
)
console = Console(stderr=True)


class StepRate(ProgressColumn):
    """Steps per wall second since the first step ended: the first compiles the loops
    on a machine's first run (estimate.FIRST_RUN_COMPILING), which would bias it."""

    def render(self, task):
        rate = task.fields.get("step_rate", 0.0)
        return Text(f"{rate:,.0f} steps/s", style="cyan")


SETTING_HELP = "KEY=VALUE: a case setting changed for this run (e.g. solids.0.material.young=1e9)"


def _load(case_file: Path, settings=None):
    """The case, validated, with its size estimated and checked against this machine's
    memory (printed with any warnings); exit 2 with the error otherwise."""
    try:
        case = load_case(case_file, settings=settings)
        size = check_fits(case)
    except CaseError as exc:
        console.print(f"[red]error:[/red] {exc}", markup=True, highlight=False)
        raise typer.Exit(2) from None
    for text in size.lines():
        console.print(text, highlight=False)
    available = machine_memory()[1]
    warnings = case.warnings()
    if available is not None and size.memory_bytes > available:
        warnings.append(
            f"the run needs about {size.memory_bytes / 1e9:.3g} GB, more than the "
            f"{available / 1e9:.3g} GB free now"
        )
    for text in warnings:
        console.print(f"[yellow]warning:[/yellow] {text}", highlight=False)
    return case


@app.command()
def run(
    case_file: Annotated[Path, typer.Argument(help="case file (TOML)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")],
    force: Annotated[bool, typer.Option(help="overwrite a folder that holds results")] = False,
    resume: Annotated[
        bool, typer.Option(help="continue from the folder's last checkpoint")
    ] = False,
    threads: Annotated[int, typer.Option(help="Numba threads (0 = all cores)", min=0)] = 0,
    quiet: Annotated[bool, typer.Option(help="no progress bar")] = False,
    settings: Annotated[list[str] | None, typer.Option("--set", help=SETTING_HELP)] = None,
):
    """Run a case and write its results to OUT (the case as run: OUT/case.toml)."""
    case = _load(case_file, settings)
    if threads:
        import numba

        numba.set_num_threads(threads)
    try:
        check_folder(out, case.resolved(), force, resume)
    except RunFolderError as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    sim = Simulation(case)
    parts = []
    if case.fluid.blocks:
        parts.append(
            f"{len(sim.state.mass)} particles, dx = {case.resolution.spacing:g} m, "
            f"c0 = {case.sound_speed:g} m/s"
        )
    parts += [f"solid {b.name}: {len(b.mesh.elements)} elements" for b in sim.solids]
    console.print(
        f"[bold]{case.name}[/bold]: {'; '.join(parts)}; end_time = {case.end_time:g} s -> {out}",
        highlight=False,
    )

    progress = Progress(
        TextColumn("t = {task.completed:.4f} / {task.total:g} s"),
        BarColumn(),
        StepRate(),
        TextColumn("step {task.fields[step]}"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[note]}", style="yellow"),
        console=console,
        disable=quiet,
        transient=False,
    )
    with progress:
        # the first step compiles the loops where Numba's cache does not hold them yet
        task = progress.add_task(
            "run", total=case.end_time, step=0, step_rate=0.0,
            note=f"first step: compiling, on a machine's first run {FIRST_RUN_COMPILING}",
        )  # fmt: skip
        start = {"step": None, "wall": None}
        # a polite kill (a cluster's preemption, `kill`) stops the run at the end of its
        # step, which closes the files and says so; raised from the handler itself, the
        # exit could land inside any library call
        terminated = []
        signal.signal(signal.SIGTERM, lambda *_: terminated.append(True))

        def report(state):
            if terminated:
                sys.exit(128 + signal.SIGTERM)
            if start["step"] is None:
                start["step"], start["wall"] = state.step, time.perf_counter()
                progress.update(task, completed=state.t, step=state.step, note="")
            if state.step % 20 == 0:
                elapsed = time.perf_counter() - start["wall"]
                rate = (state.step - start["step"]) / max(elapsed, 1e-9)
                progress.update(task, completed=state.t, step=state.step, step_rate=rate)

        try:
            result = sim.run(out=out, force=force, resume=resume, progress=report)
        except (SimulationUnstable, DiskFull, MemoryError) as exc:
            what = str(exc) if not isinstance(exc, MemoryError) else f"out of memory ({exc})"
            console.print(
                f"[red]stopped:[/red] {what}; results up to then are in {out} "
                f"(status.json says why)",
                highlight=False,
            )
            if getattr(exc, "hdf5_failed", False):
                # HDF5 crashes at exit (SIGSEGV) after a write it could not finish; what
                # it had written is flushed and status.json says why: leave at once
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(4)
            raise typer.Exit(3 if isinstance(exc, SimulationUnstable) else 4) from None
        progress.update(task, completed=case.end_time, step=sim.state.step)
    rate = result.particles * result.steps / max(result.wall_time, 1e-9)
    throughput = f"{rate:.3g} particle-steps/s" if result.particles else "solid only"
    console.print(
        f"done: {result.steps} steps in {result.wall_time:.1f} s ({throughput}); results in {out}",
        highlight=False,
    )
    console.print(f"  where the time went: {describe_laps(result.info)}", highlight=False)
    console.print(where_to_look(out, case), highlight=False)


def describe_laps(info: dict) -> str:
    """'fluid rates 61 % (640.2 s), ...' from Simulation.run_info, with the share of
    advection steps under dual time stepping."""
    parts = info.get("wall_s_by_part", {})
    total = sum(parts.values()) or 1.0
    text = ", ".join(f"{k} {100 * s / total:.0f} % ({s:.1f} s)" for k, s in parts.items())
    if "advection_steps" in info:
        text += f"; {info['advection_steps']} advection steps"
    return text


def where_to_look(out: Path, case) -> str:
    """How to look at a finished run's results."""
    lines = [
        f"  {out / 'series.csv'}: the time series (pandas.read_csv; series.h5 for h5py)",
        f"  sphfem plot {out}: series.png and particles.png",
    ]
    if case.output.snapshot_interval > 0:
        lines.append(f"  {out / 'snapshots' / 'fluid.pvd'}: open in ParaView")
    return "look at it:\n" + "\n".join(lines)


@app.command()
def check(
    case_file: Annotated[Path, typer.Argument(help="case file (TOML)")],
    settings: Annotated[list[str] | None, typer.Option("--set", help=SETTING_HELP)] = None,
):
    """Validate a case file and print it with every default filled in."""
    import tomli_w

    case = _load(case_file, settings)
    typer.echo(tomli_w.dumps(case.resolved()))


SCHEDULER_HELP = "a Dask scheduler's address (tcp://host:port): run there, not in local processes"


@app.command()
def sweep(
    case_file: Annotated[Path, typer.Argument(help="case file (TOML)")],
    vary: Annotated[
        list[str],
        typer.Option("--vary", help="KEY=V1,V2,...: one run per value (several: their product)"),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="folder of the sweep's run folders")],
    workers: Annotated[int, typer.Option(help="runs at once (processes)", min=1)] = 1,
    threads: Annotated[int, typer.Option(help="Numba threads per run", min=1)] = 1,
    scheduler: Annotated[str | None, typer.Option(help=SCHEDULER_HELP)] = None,
    quiet: Annotated[bool, typer.Option(help="no progress table")] = False,
    settings: Annotated[list[str] | None, typer.Option("--set", help=SETTING_HELP)] = None,
):
    """Run a case for every combination of the --vary values: one folder each in OUT and
    the table OUT/sweep.csv. Run again, it reads finished runs back and continues
    interrupted ones from their last checkpoint."""
    from sphfem.study.sweep import check_variants, run_variants, variants

    try:
        todo = variants(vary)
        check_variants(case_file, todo, settings or [])
    except CaseError as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    with _progress_table(out, todo, quiet) as (report, tick):
        rows = run_variants(
            case_file, todo, out, settings or [], workers, threads, report, scheduler, tick
        )
    if not _sweep_outcome(rows, out / "sweep.csv"):
        raise typer.Exit(3)


@app.command()
def study(
    out: Annotated[Path, typer.Option("--out", "-o", help="the study's folder")] = Path(
        "runs/study"
    ),
    moduli: Annotated[
        str | None,
        typer.Option(
            help="Young's moduli [Pa], comma-separated (the paper's seven; --preset explain: "
            "each factor's, and given, only those among them)"
        ),
    ] = None,
    preset: Annotated[
        str,
        typer.Option(
            help="paper (dx = 1.5 mm), coarse (dx = 3 mm, minutes) or explain (why the "
            "numbers differ from the paper's: the start-up, the paper's open choices and the "
            "dissipation, each alone as an ensemble at dx = 3 mm beside the study's there; "
            "hours; OUT/explain)"
        ),
    ] = "paper",
    factors: Annotated[
        str | None,
        typer.Option(help="--preset explain: only these factors, comma-separated (all)"),
    ] = None,
    spacing: Annotated[float | None, typer.Option(help="dx [m], instead of the preset's")] = None,
    end: Annotated[float, typer.Option(help="simulated time [s]", min=0.0)] = 5.0,
    workers: Annotated[int, typer.Option(help="runs at once (processes)", min=1)] = 1,
    threads: Annotated[int, typer.Option(help="Numba threads per run", min=1)] = 1,
    scheduler: Annotated[str | None, typer.Option(help=SCHEDULER_HELP)] = None,
    sensitivity: Annotated[
        bool,
        typer.Option(
            help="also run what the paper leaves open (tank, baffle density, damping, depth) "
            "and dx = 2 mm, each alone at E = 1e7 Pa, dx = 3 mm (OUT/sensitivity)"
        ),
    ] = False,
    members: Annotated[
        int,
        typer.Option(
            help="runs a modulus: an ensemble, member k > 0 with its particles' start moved "
            "by up to 1e-6 dx from seed k (OUT/runs/E<E>_m<k>)",
            min=1,
        ),
    ] = 1,
    quiet: Annotated[bool, typer.Option(help="no progress table")] = False,
    settings: Annotated[list[str] | None, typer.Option("--set", help=SETTING_HELP)] = None,
):
    """The paper's study: its tank with its baffle for each modulus (OUT/runs/E<E>), then
    its figures and report (OUT/report.md). Run again, it skips finished runs and
    continues interrupted ones."""
    from sphfem.study.paper import (
        PRESETS,
        run_sensitivity,
        run_study,
        sensitivity_variants,
        study_variants,
    )

    try:
        text = "1e11,1e10,1e9,1e8,5e7,1e7,2e6" if moduli is None else moduli
        values = [float(v) for v in text.split(",") if v.strip()]  # "": none
    except ValueError:
        console.print(
            f"[red]error:[/red] --moduli {moduli!r}: numbers, e.g. 1e9,1e7", highlight=False
        )
        raise typer.Exit(2) from None
    if preset not in (*PRESETS, "explain"):
        console.print(f"[red]error:[/red] --preset {preset!r}: allowed {', '.join(PRESETS)}, "
                      "explain")  # fmt: skip
        raise typer.Exit(2)
    chosen = []
    if preset == "explain":
        from sphfem.study.explain import BY_NAME, EXPLAIN_SPACING, FACTORS

        names = [n.strip() for n in factors.split(",")] if factors else [f.name for f in FACTORS]
        if unknown := [n for n in names if n not in BY_NAME]:
            console.print(f"[red]error:[/red] --factors {','.join(unknown)}: allowed "
                          f"{', '.join(BY_NAME)}", highlight=False)  # fmt: skip
            raise typer.Exit(2)
        only = None if moduli is None else values
        chosen = [BY_NAME[n].only(only, members if members > 1 else None) for n in names]
        # the base: the study's ensembles at 3 mm at every modulus a factor runs
        values = sorted({e for f in chosen for e in f.moduli}, reverse=True)
        spacing, members = spacing or EXPLAIN_SPACING, members if members > 1 else 5
    dx = spacing or PRESETS[preset]  # --preset explain has set its spacing
    todo = study_variants(values, dx, members)
    rows, more = [], []
    try:
        if todo:
            with _progress_table(out / "runs", todo, quiet) as (report, tick):
                rows = run_study(out, values, dx, end, workers, threads, scheduler,
                                 settings or [], report, tick, members=members)  # fmt: skip
        if sensitivity:
            with _progress_table(out / "sensitivity", sensitivity_variants(), quiet) as (
                report,
                tick,
            ):
                more = run_sensitivity(out, end, workers, threads, scheduler, settings or [],
                                       report, tick)  # fmt: skip
        explained = []
        for f in chosen:
            from sphfem.study.explain import factor_variants, run_factor

            folder = out / "explain" / f.name / "runs"
            with _progress_table(folder, factor_variants(f), quiet) as (report, tick):
                explained.append((run_factor(f, out, end, workers, threads, scheduler,
                                             settings or [], report, tick), folder))  # fmt: skip
    except CaseError as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    _report(out)
    tables = [(rows, out / "runs"), (more, out / "sensitivity"), *explained]
    ok = all([_sweep_outcome(r, sub / "sweep.csv") for r, sub in tables if r])
    if not ok:
        raise typer.Exit(3)


@app.command()
def report(
    folder: Annotated[Path, typer.Argument(help="a study's folder (the --out of sphfem study)")],
):
    """Make the study's figures (FOLDER/figures), FOLDER/summary.csv and FOLDER/report.md
    again from its runs' folders, without rerunning anything."""
    if not _report(folder):
        raise typer.Exit(2)


def _report(folder: Path) -> bool:
    from sphfem.study.report import write_report

    try:
        path = write_report(folder)
    except FileNotFoundError as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        return False
    console.print(f"report: {path}; figures in {folder / 'figures'}", highlight=False)
    return True


def _sweep_outcome(rows, table) -> bool:
    """Say how many runs finished; whether all did."""
    states = [r["state"] for r in rows]
    console.print(
        f"{states.count('finished')} of {len(rows)} runs finished; table: {table}",
        highlight=False,
    )
    return all(s == "finished" for s in states)


@contextmanager
def _progress_table(out, todo, quiet):
    """(report, tick) for run_variants: a live table of the runs (state, simulated time,
    ETA) refreshed on each tick, and a line as each run ends."""
    from rich.live import Live
    from rich.table import Table

    from sphfem.study.sweep import progress

    def table():
        t = Table("run", "state", "t [s]", "ETA")
        for r in progress(out, todo):
            sim = "" if r["t"] is None else f"{r['t']:.3f}"
            sim += f" / {r['end_time']:g}" if sim and r["end_time"] else ""
            eta = "" if r["eta"] is None else time.strftime("%H:%M:%S", time.gmtime(r["eta"]))
            t.add_row(r["run"], r["state"], sim, eta)
        return t

    def report(row):
        where = f"t = {row['t_end']:.4g} s" if "t_end" in row else row.get("message", "")
        console.print(f"{row['run']}: {row['state']} ({where})", highlight=False)

    if quiet:
        yield report, None
        return
    with Live(table(), console=console, refresh_per_second=1) as live:
        yield report, lambda: live.update(table())


@app.command()
def schema(
    markdown: Annotated[
        bool, typer.Option(help="the reference of every field (docs/cases.md) instead")
    ] = False,
):
    """Print the case file's JSON Schema (for editors that validate and complete TOML)."""
    from sphfem.casedoc import cases_markdown, json_schema

    typer.echo(cases_markdown() if markdown else json_schema(), nl=not markdown)


@app.command()
def examples(
    name: Annotated[str | None, typer.Argument(help="an example to copy out")] = None,
    to: Annotated[Path, typer.Option("--to", help="folder to copy it into")] = Path("."),
):
    """List the example cases, or copy one (with the files it reads) to start from."""
    from sphfem.examples import copy_example, list_examples

    if name is None:
        for ex in list_examples():
            typer.echo(f"{ex.name:20s} {ex.summary}")
        typer.echo("copy one out: sphfem examples NAME [--to DIR]")
        return
    try:
        written = copy_example(name, to)
    except (KeyError, FileExistsError) as exc:
        console.print(f"[red]error:[/red] {exc.args[0]}", highlight=False)
        raise typer.Exit(2) from None
    for f in written:
        typer.echo(str(f))
    typer.echo(f"run it: sphfem run {written[0]} --out runs/{name}")


@app.command()
def plot(
    folder: Annotated[Path, typer.Argument(help="a run folder")],
    columns: Annotated[
        list[str] | None, typer.Option("--column", "-c", help="series to plot")
    ] = None,
    at: Annotated[
        float | None, typer.Option(help="draw the snapshot nearest this time [s]")
    ] = None,
):
    """Plot a run: its time series and a particle snapshot, the last or the one nearest
    --at (PNG files in FOLDER)."""
    from sphfem.plots import plot_run

    try:
        made = plot_run(folder, columns, at)
    except (KeyError, FileNotFoundError) as exc:
        console.print(f"[red]error:[/red] {exc.args[0] if exc.args else exc}", highlight=False)
        raise typer.Exit(2) from None
    for f in made:
        typer.echo(str(f))


if __name__ == "__main__":
    app()
