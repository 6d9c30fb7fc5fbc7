"""The study's figures and report from its run folders, without rerunning anything:
`sphfem report DIR` (and the end of `sphfem study`). Reads DIR/runs/E<E>/ (case.toml,
summary.json, the series; snapshots where they are kept) and writes DIR/summary.csv,
DIR/figures/*.png and *.pdf, and DIR/report.md.
"""

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sphfem.case import Case, load_case  # noqa: E402
from sphfem.output.rundir import read_status  # noqa: E402
from sphfem.output.series import read_series  # noqa: E402

# What the paper reports (Demir & Dincer, section 4; its Figs. 3-6)
PAPER = {
    "stiff_below_mm": 1.0,  # E >= 1 GPa: the tip moves less than 1 mm
    "at_1e7_mm": 27.0,  # 27 mm at E = 0.01 GPa, the end of the linear regime
    "saturation_mm": 36.0,  # the largest tip displacement, below 0.01 GPa
}
LINEAR_FROM = 1e7  # Pa: the paper's linear log-log regime is E >= 0.01 GPa
PROFILE_MODULI = (1e7, 5e7, 2e6)  # the paper's Fig. 6
# The tip's measures (sphfem.study.measures) in each run's row: (column, the measure's
# key, scale: 1e3 turns m into mm)
TIP_MEASURES = (
    ("max_tip_mm", "max", 1e3),
    ("t_max_tip", "t_max", 1.0),
    ("max_tip_phase_deg", "max_phase_deg", 1.0),
    ("startup_tip_mm", "startup", 1e3),
    ("t_startup_tip", "t_startup", 1.0),
    ("steady_tip_mm", "steady", 1e3),
    ("steady_tip_min_mm", "steady_min", 1e3),
    ("steady_tip_max_mm", "steady_max", 1e3),
    ("rms_tip_mm", "rms", 1e3),
    ("filtered_max_tip_mm", "filtered_max", 1e3),
    ("tip_frequency_hz", "frequency", 1.0),
    ("tip_phase_deg", "phase_deg", 1.0),
    ("peak_phase_deg", "peak_phase_deg", 1.0),
    ("peak_phase_spread_deg", "peak_phase_spread_deg", 1.0),
    ("ground_at_peak", "ground_at_peak", 1.0),
)
ANGLES = ("max_tip_phase_deg", "tip_phase_deg", "peak_phase_deg")  # averaged on the circle
RUN_COLUMNS = (
    "run", "young", "spacing", "end_time", "finished", "member", "perturbation_dx",
    "alpha", "sound_speed", "nu_art_m2_s", *(c for c, _, _ in TIP_MEASURES),
    "max_wall_pressure_pa",
)  # fmt: skip
# summary.csv: an ensemble a row (the members of one modulus at one dx), each measure's
# mean over the members and its smallest and largest (<measure>_lo, <measure>_hi)
ENSEMBLE_MEASURES = (*(c for c, _, _ in TIP_MEASURES if c != "peak_phase_spread_deg"),
                     "max_wall_pressure_pa")  # fmt: skip
SUMMARY_COLUMNS = (
    "young", "spacing", "end_time", "members", "finished", "nu_art_m2_s",
    *(f"{c}{end}" for c in ENSEMBLE_MEASURES for end in ("", "_lo", "_hi")),
    "peak_phase_spread_deg",
)  # fmt: skip


@dataclass
class Run:
    folder: Path
    case: Case
    info: dict
    series: dict

    @property
    def young(self) -> float:
        return self.case.solids[0].material.young

    @property
    def spacing(self) -> float:
        return self.case.resolution.spacing

    @property
    def member(self) -> int:
        """The ensemble's member: its perturbation's seed, 0 for the lattice itself."""
        init = self.case.initial
        return init.seed if init.perturbation > 0.0 else 0

    @property
    def finished(self) -> bool:
        return self.info.get("state") == "finished"


def load_run(f: Path) -> Run | None:
    """The run in folder f, if it has ended with a summary."""
    if (f / "summary.json").exists() and (f / "case.toml").exists():
        info = json.loads((f / "summary.json").read_text())
        return Run(f, load_case(f / "case.toml"), info, read_series(f))
    return None


def load_runs(folder) -> list[Run]:
    """The runs with a summary under FOLDER/runs: finest dx first, then stiffest, then by
    member."""
    runs = [r for f in sorted((Path(folder) / "runs").glob("E*")) if (r := load_run(f))]
    runs.sort(key=lambda r: (r.spacing, -r.young, r.member))
    return runs


@dataclass
class Ensemble:
    """The members of one modulus at one dx."""

    young: float
    spacing: float
    runs: list[Run]

    @property
    def first(self) -> Run:
        """The member drawn in the figures of one run: the lowest seed."""
        return self.runs[0]


def ensembles(runs) -> list[Ensemble]:
    """The runs grouped by (dx, E), in load_runs' order."""
    groups: dict[tuple, list[Run]] = {}
    for r in runs:
        groups.setdefault((r.spacing, r.young), []).append(r)
    return [Ensemble(e, dx, members) for (dx, e), members in groups.items()]


def ground_frequency(case: Case) -> float:
    return case.motion.x.frequency


def artificial_viscosity(case: Case) -> float:
    """nu_art = alpha h c0 / 8 [m^2/s]: the kinematic viscosity that Monaghan's artificial
    viscosity stands for in 2D (Monaghan 2005, section 4.2; METHOD.md)."""
    return case.scheme.alpha * case.h * case.sound_speed / 8.0


def summary_row(run: Run) -> dict:
    """One run's row of members.csv: its settings, nu_art and the tip's measures
    (sphfem.study.measures, the steady window the last 6 cycles, the low-pass at 10 f),
    and the largest pressure of the probes on the walls."""
    from sphfem.study.measures import response_measures

    s, case = run.series, run.case
    m = response_measures(s["t"], s["baffle_ux_tip"], s["x_tank"], ground_frequency(case))
    walls = [
        v for c, v in s.items() if c.startswith("p_") and ("left_wall" in c or "right_wall" in c)
    ]
    row = {
        "run": run.folder.name,
        "young": run.young,
        "spacing": run.spacing,
        "end_time": case.end_time,
        "finished": run.finished,
        "member": run.member,
        "perturbation_dx": case.initial.perturbation,
        "alpha": case.scheme.alpha,
        "sound_speed": case.sound_speed,
        "nu_art_m2_s": artificial_viscosity(case),
    }
    row |= {col: scale * m[key] for col, key, scale in TIP_MEASURES}
    row["max_wall_pressure_pa"] = float(max(np.nanmax(v) for v in walls)) if walls else math.nan
    return row


def ensemble_row(rows: list[dict]) -> dict:
    """One ensemble's row of summary.csv from its members' rows: each measure's mean
    (angles on the circle) and its smallest and largest over the members that finished
    (over all where none did: a stopped run's measures are of its series so far); the
    largest spread of the peaks' phase of any of them."""
    from sphfem.study.measures import circular_mean_deg

    first, members = rows[0], len(rows)
    finished = sum(bool(r["finished"]) for r in rows)
    rows = [r for r in rows if r["finished"]] or rows
    out = {k: first[k] for k in ("young", "spacing", "end_time", "nu_art_m2_s")}
    out["members"], out["finished"] = members, finished
    for c in ENSEMBLE_MEASURES:
        v = np.array([r[c] for r in rows], dtype=float)
        if c in ANGLES:  # the circular mean, the range as angles from it (it may pass 360)
            mean = circular_mean_deg(v)
            if c == "tip_phase_deg":  # in (-180, 180], as each member's
                mean = 180.0 - (180.0 - mean) % 360.0
            d = (v - mean + 180.0) % 360.0 - 180.0
            lo, hi = mean + d.min(), mean + d.max()
        else:
            mean, lo, hi = float(np.mean(v)), float(np.min(v)), float(np.max(v))
        out |= {c: mean, f"{c}_lo": float(lo), f"{c}_hi": float(hi)}
    out["peak_phase_spread_deg"] = float(max(r["peak_phase_spread_deg"] for r in rows))
    return out


def _write_csv(rows, columns, path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def write_summary(rows, path: Path) -> None:
    _write_csv(rows, SUMMARY_COLUMNS, path)


def fit_linear_regime(rows, key="max_tip_mm") -> tuple[float, float] | None:
    """(slope, intercept) of log10 `key` against log10 E over E >= LINEAR_FROM."""
    pts = [(math.log10(r["young"]), math.log10(r[key])) for r in rows
           if r["young"] >= LINEAR_FROM and r[key] > 0]  # fmt: skip
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    slope, intercept = np.polyfit(x, y, 1)
    return float(slope), float(intercept)


def _save(fig, folder: Path, name: str) -> list[Path]:
    out = []
    for ext in ("png", "pdf"):
        p = folder / f"{name}.{ext}"
        fig.savefig(p, dpi=130)
        out.append(p)
    plt.close(fig)
    return out


def fig_ground_motion(run: Run, folder: Path) -> list[Path]:
    s = run.series
    fig, axes = plt.subplots(3, 1, figsize=(7, 5.5), sharex=True)
    for ax, (c, label) in zip(axes, (("x_tank", "x_g [mm]"), ("vx_tank", "v_g [mm/s]"),
                                     ("ax_tank", "a_g [mm/s²]")), strict=True):  # fmt: skip
        ax.plot(s["t"], 1e3 * s[c], lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("Ground motion (the paper's Fig. 2)")
    fig.tight_layout()
    return _save(fig, folder, "fig2_ground_motion")


def fig_tip_time(groups, folder: Path) -> list[Path]:
    """Each modulus's tip against time: its first member, the others faint behind it."""
    fig, axes = plt.subplots(len(groups), 1, figsize=(7, 1.6 * len(groups) + 0.8),
                             sharex=True, squeeze=False)  # fmt: skip
    for ax, ens in zip(axes[:, 0], groups, strict=True):
        for run in ens.runs[1:]:
            ax.plot(run.series["t"], 1e3 * run.series["baffle_ux_tip"], lw=0.5, color="0.7")
        ax.plot(ens.first.series["t"], 1e3 * ens.first.series["baffle_ux_tip"], lw=0.8)
        more = f", {len(ens.runs)} members" if len(ens.runs) > 1 else ""
        ax.set_ylabel(f"E = {ens.young:.0e}{more}\nux [mm]", fontsize=7)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("Tip displacement (the paper's Fig. 3)")
    fig.tight_layout()
    return _save(fig, folder, "fig3_tip_displacement")


def fig_max_tip(summary, folder: Path) -> list[Path]:
    """The start-up peak and the steady amplitude against E, each ensemble's mean with its
    members' smallest and largest as bars, the largest of the run faint, at each dx; the
    paper's three statements beside them."""
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    for j, dx in enumerate(sorted({r["spacing"] for r in summary})):
        rows = sorted((r for r in summary if r["spacing"] == dx), key=lambda r: r["young"])
        e = np.array([r["young"] for r in rows])
        shift = 1.0 + 0.04 * j  # side by side at one modulus
        for key, label, marker, color in (
            ("startup_tip_mm", "start-up peak (first 2 cycles)", "o", "C0"),
            ("steady_tip_mm", "steady amplitude (last 6 cycles)", "s", "C1"),
        ):
            v = np.array([r[key] for r in rows])
            lo = v - np.array([r[f"{key}_lo"] for r in rows])
            hi = np.array([r[f"{key}_hi"] for r in rows]) - v
            counts = sorted({r["members"] for r in rows})
            n = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
            ax.errorbar(e * shift, v, yerr=[lo, hi], fmt=marker + ("-" if j == 0 else "--"),
                        color=color, ms=4, capsize=3, lw=1, alpha=1.0 if j == 0 else 0.6,
                        label=f"{label}, dx = {1e3 * dx:g} mm, {n} members")  # fmt: skip
        ax.plot(e * shift, [r["max_tip_mm"] for r in rows], "x", color="0.5", ms=4,
                label="largest of the run" if j == 0 else None)  # fmt: skip
    ax.plot([1e7], [PAPER["at_1e7_mm"]], "D", color="k", ms=6, label="paper: 27 mm at 0.01 GPa")
    ax.axhline(PAPER["saturation_mm"], color="k", ls=":", lw=1, label="paper: at most 36 mm")
    ax.axhline(PAPER["stiff_below_mm"], color="0.5", ls="--", lw=1,
               label="paper: below 1 mm for E >= 1 GPa")  # fmt: skip
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("E [Pa]")
    ax.set_ylabel("tip |ux| [mm]")
    ax.set_title("Tip displacement against stiffness (the paper's Fig. 4);\n"
                 "bars: the members' smallest and largest", fontsize=10)  # fmt: skip
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return _save(fig, folder, "fig4_max_tip")


def fig_normalised(runs, folder: Path) -> list[Path]:
    pick = [runs[0]] if len(runs) == 1 else [runs[0], runs[-1]]  # the stiffest, the softest
    fig, axes = plt.subplots(len(pick), 1, figsize=(7, 2.4 * len(pick)), sharex=True,
                             squeeze=False)  # fmt: skip
    for ax, run in zip(axes[:, 0], pick, strict=True):
        s = run.series
        ux, xg = s["baffle_ux_tip"], s["x_tank"]
        ax.plot(s["t"], xg / max(np.abs(xg).max(), 1e-30), lw=1, label="ground motion")
        ax.plot(s["t"], ux / max(np.abs(ux).max(), 1e-30), lw=1, label="tip")
        ax.set_ylabel(f"E = {run.young:.0e}\nnormalised")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("Tip beside the ground motion, normalised (the paper's Fig. 5)")
    fig.tight_layout()
    return _save(fig, folder, "fig5_normalised")


def profile_of(run: Run, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The free surface along the tank (x, eta) at the series row nearest t."""
    s = run.series
    cols = sorted(c for c in s if c.startswith("eta_profile_"))
    k = int(np.argmin(np.abs(s["t"] - t)))
    n = len(cols)
    x = np.array([j * run.case.tank.length / (n - 1) for j in range(n)])
    return x, np.array([s[c][k] for c in cols])


def fig_profiles(runs, folder: Path) -> list[Path]:
    chosen = [r for r in runs if r.young in PROFILE_MODULI and any(
        c.startswith("eta_profile_") for c in r.series)]  # fmt: skip
    if not chosen:
        return []
    end = min(r.series["t"][-1] for r in chosen)
    period = 1.0 / ground_frequency(chosen[0].case)
    times = [end - period * q for q in (0.75, 0.5, 0.25, 0.0)]  # the last cycle
    fig, axes = plt.subplots(len(times), 1, figsize=(7, 1.8 * len(times) + 0.6), sharex=True)
    for ax, t in zip(axes, times, strict=True):
        for run in chosen:
            x, eta = profile_of(run, t)
            ax.plot(1e3 * x, 1e3 * eta, lw=1, label=f"E = {run.young:.0e}")
        ax.set_ylabel(f"t = {t:.2f} s\nη [mm]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[0].set_title("Free surface across the tank (the paper's Fig. 6)")
    axes[-1].set_xlabel("x [mm]")
    fig.tight_layout()
    return _save(fig, folder, "fig6_free_surface")


def snapshot_at(run: Run, t: float):
    """(fluid vtu, solid vtu, its time) of the run's snapshot nearest t, or None."""
    from sphfem.plots import snapshot_times

    pvd = run.folder / "snapshots" / "fluid.pvd"
    if not pvd.exists():
        return None
    times = snapshot_times(pvd)
    k = int(np.argmin(np.abs(np.array(times) - t)))
    fluid = run.folder / "snapshots" / f"fluid_{k:05d}.vtu"
    solid = run.folder / "snapshots" / f"solid_baffle_{k:05d}.vtu"
    return (fluid, solid, times[k]) if fluid.exists() else None


def draw_snapshot(ax, fluid, solid, vmin, vmax):
    import meshio
    from matplotlib.collections import PolyCollection

    m = meshio.read(fluid)
    sc = ax.scatter(m.points[:, 0], m.points[:, 1], c=m.point_data["pressure"], s=0.4,
                    cmap="viridis", linewidths=0, vmin=vmin, vmax=vmax)  # fmt: skip
    if solid.exists():
        mesh = meshio.read(solid)
        quads = [mesh.points[c, :2] for block in mesh.cells for c in block.data]
        ax.add_collection(PolyCollection(quads, facecolors="0.6", edgecolors="0.3",
                                         linewidths=0.1))  # fmt: skip
    ax.set_aspect("equal")
    return sc


def fig_snapshots(runs, folder: Path, t: float | None = None) -> list[Path]:
    """Each modulus's particles by pressure, with the deformed baffle, at the same time
    (by default the latest all runs' snapshots reach)."""
    have = [r for r in runs if (r.folder / "snapshots" / "fluid.pvd").exists()]
    if not have:
        return []
    if t is None:
        t = min(r.series["t"][-1] for r in have)
    rho_g_h = 1000.0 * 9.81 * 0.1
    cols = 3
    rows_ = math.ceil(len(have) / cols)
    fig, axes = plt.subplots(rows_, cols, figsize=(10, 1.9 * rows_ + 0.6), squeeze=False)
    sc = None
    for ax, run in zip(axes.flat, have, strict=False):
        snap = snapshot_at(run, t)
        if snap is None:
            continue
        sc = draw_snapshot(ax, snap[0], snap[1], 0.0, 1.5 * rho_g_h)
        ax.set_title(f"E = {run.young:.0e} Pa, t = {snap[2]:.2f} s", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in list(axes.flat)[len(have) :]:
        ax.axis("off")
    if sc is not None:
        fig.colorbar(sc, ax=axes, label="pressure [Pa]", shrink=0.8, extend="both")
    return _save(fig, folder, "snapshots")


def animation(run: Run, folder: Path, fps: int = 10) -> Path | None:
    """A GIF of one run's snapshots (particles by pressure, the deformed baffle)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from sphfem.plots import snapshot_times

    pvd = run.folder / "snapshots" / "fluid.pvd"
    if not pvd.exists():
        return None
    times = snapshot_times(pvd)
    fig, ax = plt.subplots(figsize=(6, 2.6))

    def frame(k):
        ax.clear()
        snaps = run.folder / "snapshots"
        draw_snapshot(ax, snaps / f"fluid_{k:05d}.vtu", snaps / f"solid_baffle_{k:05d}.vtu",
                      0.0, 1500.0)  # fmt: skip
        ax.set_title(f"E = {run.young:.0e} Pa, t = {times[k]:.2f} s", fontsize=9)
        ax.set_xlim(0, run.case.tank.length)
        ax.set_ylim(0, run.case.tank.length / 2)
        ax.set_xticks([])
        ax.set_yticks([])

    anim = FuncAnimation(fig, frame, frames=len(times))
    path = folder / f"animation_E{run.young:.0e}.gif"
    anim.save(path, writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return path


def _spread(r, key, digits=1) -> str:
    """An ensemble's mean of `key` with its members' range: 34.7 (33.9-35.8)."""
    v = f"{r[key]:.{digits}f}"
    if r.get("members", 1) > 1:
        v += f" ({r[f'{key}_lo']:.{digits}f}-{r[f'{key}_hi']:.{digits}f})"
    return v


def comparison_lines(summary) -> list[str]:
    """Our numbers beside the paper's, at each dx, by three measures: the largest of the
    run, the start-up peak, the steady amplitude (ensemble means, with the members'
    range); a modulus not run: its row says so."""
    measures = (("max_tip_mm", "largest of the run"), ("startup_tip_mm", "start-up peak"),
                ("steady_tip_mm", "steady amplitude"))  # fmt: skip
    lines = []
    for dx in sorted({r["spacing"] for r in summary}):
        rows = [r for r in summary if r["spacing"] == dx]
        by_e = {r["young"]: r for r in rows}
        counts = sorted({r["members"] for r in rows})
        n = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]} to {counts[-1]}"
        lines += ["", f"At dx = {1e3 * dx:g} mm ({n} members a modulus; in brackets the "
                  "members' smallest and largest):", "",
                  "| the paper | measure | sphfem [mm] | difference |",
                  "| --- | --- | --- | --- |"]  # fmt: skip
        stiff = [r for r in rows if r["young"] >= 1e9]
        soft = [r for r in rows if r["young"] <= 1e7]
        for key, name in measures:
            if stiff:
                worst = max(stiff, key=lambda r: r[key])
                side = (
                    "below"
                    if worst[f"{key}_hi"] < PAPER["stiff_below_mm"]
                    else ("above" if worst[f"{key}_lo"] > PAPER["stiff_below_mm"] else "across")
                )
                lines.append(f"| E ≥ 1 GPa: tip below 1 mm | {name} | up to "
                             f"{_spread(worst, key, 2)} (E = {worst['young']:.0e}) | "
                             f"{side} 1 mm |")  # fmt: skip
            if 1e7 in by_e:
                r = by_e[1e7]
                lines.append(f"| 27 mm at E = 0.01 GPa | {name} | {_spread(r, key)} | "
                             f"{100 * (r[key] / PAPER['at_1e7_mm'] - 1):+.0f} % |")  # fmt: skip
            if soft:
                top = max(soft, key=lambda r: r[key])
                change = 100 * (top[key] / PAPER["saturation_mm"] - 1)
                lines.append(f"| saturation, at most 36 mm | {name} | at most {_spread(top, key)}"
                             f" (E = {top['young']:.0e}) | {change:+.0f} % |")  # fmt: skip
        for key, name in measures:
            fit = fit_linear_regime(rows, key)
            slope = f"slope {fit[0]:.2f} for E ≥ 1e7" if fit is not None else "fewer than two runs"
            lines.append(f"| a linear log-log regime | {name} | {slope} | |")
        if not stiff:
            lines.append("| E ≥ 1 GPa: tip below 1 mm | | no run with E ≥ 1 GPa | |")
        if 1e7 not in by_e:
            lines.append("| 27 mm at E = 0.01 GPa | | not run | |")
        if not soft:
            lines.append("| saturation, at most 36 mm | | no run with E ≤ 1e7 | |")
    return lines


def sensitivity_lines(folder: Path, runs) -> list[str]:
    """The sensitivity set's table (OUT/sensitivity), each run beside the base run of its
    dx, and the resolution's rows (3, 2 mm and the study's own run at its dx); no lines
    before any of its runs has ended."""
    from sphfem.study.paper import SENSITIVITY, SENSITIVITY_SPACING, SENSITIVITY_YOUNG

    done = {name: load_run(Path(folder) / "sensitivity" / name) for name, _, _ in SENSITIVITY}
    done = {k: summary_row(r) for k, r in done.items() if r is not None}
    if not done:
        return []
    base = done.get("base")
    lines = [
        "## What the paper leaves open, and the resolution",
        "",
        f"Each run changes one thing (in brackets: the study's value) from the study's case at "
        f"E = {SENSITIVITY_YOUNG:.0e} Pa, at dx = 3 mm unless it says, and is set beside the "
        "base run at dx = 3 mm (`sphfem study --sensitivity`).",
        "",
        "| run | changes | finished | largest tip ux [mm] | against the base | at t [s] | "
        "tip frequency [Hz] | largest wall pressure [Pa] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, what, _ in SENSITIVITY:
        if name not in done:
            lines.append(f"| {name} | {what} | not run yet | | | | | |")
            continue
        r = done[name]
        change = (f"{100 * (r['max_tip_mm'] / base['max_tip_mm'] - 1):+.1f} %"
                  if base and name != "base" else "")  # fmt: skip
        lines.append(
            f"| {name} | {what} | {'yes' if r['finished'] else 'no'} | {r['max_tip_mm']:.2f} "
            f"| {change} | {r['t_max_tip']:.3f} | {r['tip_frequency_hz']:.2f} | "
            f"{r['max_wall_pressure_pa']:.0f} |"
        )
    study = [summary_row(r) for r in runs if r.young == SENSITIVITY_YOUNG and r.member == 0
             and not math.isclose(r.spacing, SENSITIVITY_SPACING)]  # fmt: skip
    ladder = [done.get("base"), done.get("dx_2mm"), *study]
    ladder = sorted((r for r in ladder if r), key=lambda r: -r["spacing"])
    if len(ladder) > 1:
        finest = ladder[-1]
        lines += ["", f"The resolution at E = {SENSITIVITY_YOUNG:.0e} Pa:", ""]
        lines += ["| dx [mm] | largest tip ux [mm] | against the finest |", "| --- | --- | --- |"]
        for r in ladder:
            change = 100 * (r["max_tip_mm"] / finest["max_tip_mm"] - 1)
            lines.append(f"| {1e3 * r['spacing']:g} | {r['max_tip_mm']:.2f} | {change:+.1f} % |")
    return ["", *lines]


def write_report(folder, animate: float | None = 2e6) -> Path:
    """Figures, summary.csv and report.md of the study in FOLDER; the report's path."""
    folder = Path(folder)
    runs = load_runs(folder)
    sensitivity = sensitivity_lines(folder, runs)
    if not runs and not sensitivity:
        raise FileNotFoundError(f"{folder / 'runs'}: no finished or stopped run to report")
    lines = ["# The paper's study: tip displacement against baffle stiffness", ""]
    summary = []
    if runs:
        rows = [summary_row(r) for r in runs]  # each run's measures, once
        summary = study_summary(runs, rows)
        lines += study_lines(folder, runs, rows, summary, animate)
    lines += sensitivity
    lines += explanation_lines(folder, summary)
    if runs:
        lines += ["", "## Figures", ""]
        lines += [f"![{p.stem}](figures/{p.name})" + "\n" for p in study_figures(folder)]
    path = folder / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def study_figures(folder: Path) -> list[Path]:
    """The figures the report shows, in its order (PNG and the animation)."""
    figures = folder / "figures"
    order = ["fig2_ground_motion", "fig3_tip_displacement", "fig4_max_tip", "fig5_normalised",
             "fig6_free_surface", "fig7_dissipation", "snapshots"]  # fmt: skip
    shown = [figures / f"{n}.png" for n in order if (figures / f"{n}.png").exists()]
    return shown + sorted(figures.glob("animation_*.gif"))


def study_summary(runs, rows) -> list[dict]:
    """The ensembles' rows (summary.csv) of the study's runs, from their own rows
    (summary_row, in the runs' order)."""
    by_run = {r.folder: row for r, row in zip(runs, rows, strict=True)}
    return [ensemble_row([by_run[r.folder] for r in g.runs]) for g in ensembles(runs)]


def explanation_lines(folder: Path, summary) -> list[str]:
    """The section on why the numbers differ from the paper's (sphfem.study.explain) and
    its figure, from the runs under FOLDER/explain; none before any has ended."""
    from sphfem.study.explain import explain_lines, fig_dissipation, shared_dissipation_lines

    lines = explain_lines(folder, summary)
    if lines:
        (folder / "figures").mkdir(parents=True, exist_ok=True)
        fig_dissipation(folder, summary, folder / "figures")
        shared = shared_dissipation_lines(folder, summary)
        lines += ["", "Settings that share nu_art (within a factor 1.35) but differ in alpha, "
                  "c0 or dx:", "", *(shared or ["- none among the runs so far"])]  # fmt: skip
    return lines


def study_lines(folder: Path, runs, rows, summary, animate) -> list[str]:
    """The ensembles' table and the comparison with the paper; makes the figures,
    members.csv (a run a row) and summary.csv (an ensemble a row) on the way."""
    figures = folder / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    _write_csv(rows, RUN_COLUMNS, folder / "members.csv")
    groups = ensembles(runs)
    write_summary(summary, folder / "summary.csv")
    finest = min(g.spacing for g in groups)
    shown = [g for g in groups if g.spacing == finest]  # the single-run figures' moduli
    firsts = [g.first for g in shown]
    fig_ground_motion(firsts[0], figures)
    fig_tip_time(shown, figures)
    fig_max_tip(summary, figures)
    fig_normalised(firsts, figures)
    fig_profiles(firsts, figures)
    fig_snapshots(firsts, figures)
    chosen = [r for r in firsts if r.young == animate] or firsts[-1:]
    if animate is not None:
        animation(chosen[0], figures)
    dx = sorted({r["spacing"] for r in rows})
    lines = [
        f"Made by `sphfem report {folder}` from the runs in `{folder}/runs` "
        f"(dx = {', '.join(f'{1e3 * d:g} mm' for d in dx)}; "
        f"{sum(r['finished'] for r in rows)} of {len(rows)} runs finished; a run a row in "
        "`members.csv`, an ensemble a row in `summary.csv`).",
        "",
        "Each modulus at each dx is an ensemble: its members are the same case with each "
        "particle's start moved by up to 1e-6 dx (a seed a member; member 0 unmoved). A "
        "value is the mean of the members that finished, in brackets their smallest and "
        "largest (*finished* says how many did; a run that stopped is left out). The measures "
        "of the tip's |ux| [mm]: the *start-up peak* is the largest in the first two "
        "cycles of the forcing; the *steady amplitude* the median of the six last cycles' "
        "peaks, *per-cycle peaks* the smallest and largest of those over the members; "
        "*filtered* the largest after a zero-phase low-pass at 10 f, where single-sample "
        "spikes fall away; the *phase* that of the tip's fundamental against the ground "
        "displacement's (positive: the tip leads); *ground at peak* the ground's "
        "displacement over its amplitude at the steady peaks, on the peak's side (0: "
        "passing its start, -1: at the opposite extreme: the paper's Fig. 5 claim).",
        "",
        "| E [Pa] | dx [mm] | members | start-up peak | steady amplitude | per-cycle peaks "
        "| largest | filtered largest | RMS | tip frequency [Hz] | phase [deg] "
        "| ground at peak | finished |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in summary:
        lines.append(
            f"| {r['young']:.0e} | {1e3 * r['spacing']:g} | {r['members']} | "
            f"{_spread(r, 'startup_tip_mm', 2)} | {_spread(r, 'steady_tip_mm', 2)} | "
            f"{r['steady_tip_min_mm_lo']:.2f}-{r['steady_tip_max_mm_hi']:.2f} | "
            f"{_spread(r, 'max_tip_mm', 2)} | {_spread(r, 'filtered_max_tip_mm', 2)} | "
            f"{_spread(r, 'rms_tip_mm', 2)} | {_spread(r, 'tip_frequency_hz', 2)} | "
            f"{r['tip_phase_deg']:.0f} | {_spread(r, 'ground_at_peak', 2)} | "
            f"{r['finished']} of {r['members']} |"
        )
    return [*lines, "", "## Beside the paper", *comparison_lines(summary),
            *nearest_measure_lines(summary), *fig5_claim_lines(summary),
            *thread_lines(folder, runs, rows), *parting_lines(groups)]  # fmt: skip


PARTING_TIMES = (0.015, 0.02, 0.03, 0.05, 0.1, 1.0, 5.0)  # s


def members_parting(groups, column="baffle_ux_tip", times=PARTING_TIMES):
    """For each ensemble of several finished members: (E, dx, the first time the members'
    counts of invaders differ, [the members' standard deviation of `column` over its RMS,
    at each of `times`]): how a perturbation of 1e-6 dx grows."""
    out = []
    for g in groups:
        fin = [r for r in g.runs if r.finished]
        if len(fin) < 2 or not all("baffle_invaders" in r.series for r in fin):
            continue
        n = min(len(r.series["t"]) for r in fin)
        t = fin[0].series["t"][:n]
        u = np.array([r.series[column][:n] for r in fin])
        rms = float(np.sqrt(np.mean(u**2))) or 1.0
        spread = u.std(axis=0) / rms
        counts = np.array([r.series["baffle_invaders"][:n] for r in fin])
        differ = np.flatnonzero(np.any(counts != counts[0], axis=0))
        first = float(t[differ[0]]) if differ.size else math.nan
        at = [float(spread[min(np.searchsorted(t, x - 1e-9), n - 1)]) for x in times]
        codes = {(read_status(r.folder) or {}).get("code", "").split("+")[0] for r in fin}
        out.append((g.young, g.spacing, first, at, len(codes) == 1))
    return out


def parting_lines(groups) -> list[str]:
    """The table of members_parting."""
    rows = members_parting(groups)
    if not rows:
        return []
    head = " | ".join(f"{x:g} s" for x in PARTING_TIMES)
    lines = ["", "**How the members part.** The members' standard deviation of the tip over "
             "its RMS, at each time, and the first series row at which the members' numbers "
             "of particles the contact puts back out of the baffle (invaders) differ. Until "
             "then the members differ by their perturbation's size; within a row or two of "
             "it by some 1e-4, within 0.05 s by percents, and no more after: the contact's "
             "yes-or-no decisions, not a slow growth, make the spread. *One code*: whether "
             "all the members ran the same code (status.json's code); where not, they "
             "differ by round-off from the first step as well.", "",
             f"| E [Pa] | dx [mm] | one code | invaders first differ [s] | {head} |",
             "|" + " --- |" * (4 + len(PARTING_TIMES))]  # fmt: skip
    for e, dx, first, at, one in rows:
        lines.append(f"| {e:.0e} | {1e3 * dx:g} | {'yes' if one else 'no'} | {first:.3f} | "
                     + " | ".join(f"{a:.0e}" for a in at) + " |")  # fmt: skip
    return lines


MEASURE_NAMES = {"max_tip_mm": "the largest of the run", "startup_tip_mm": "the start-up peak",
                 "steady_tip_mm": "the steady amplitude"}  # fmt: skip


def nearest_measure_lines(summary) -> list[str]:
    """Which measure comes nearest the paper's 27 mm at 1e7 and 36 mm at saturation, at
    the finest dx: the mean of the two distances in log."""
    finest = min(r["spacing"] for r in summary)
    rows = [r for r in summary if r["spacing"] == finest]
    at = {r["young"]: r for r in rows}
    soft = [r for r in rows if r["young"] <= 1e7]
    if 1e7 not in at or not soft:
        return []
    score = {}
    for key in MEASURE_NAMES:
        a = at[1e7][key] / PAPER["at_1e7_mm"]
        b = max(r[key] for r in soft) / PAPER["saturation_mm"]
        score[key] = (0.5 * (abs(math.log(a)) + abs(math.log(b))), a, b)
    best = min(score, key=lambda k: score[k][0])
    parts = [f"{MEASURE_NAMES[k]} {100 * (a - 1):+.0f} % and {100 * (b - 1):+.0f} %"
             for k, (_, a, b) in score.items()]  # fmt: skip
    return ["", f"Nearest the paper's 27 mm at 0.01 GPa and 36 mm at saturation (dx = "
            f"{1e3 * finest:g} mm) is {MEASURE_NAMES[best]}: {'; '.join(parts)}."]  # fmt: skip


NEAR_START, NEAR_OPPOSITE = 0.25, -0.75  # ground at peak: passing its start, at the opposite


def fig5_claim_lines(summary) -> list[str]:
    """The paper's Fig. 5 claim against the ground's displacement at the steady peaks."""
    finest = min(r["spacing"] for r in summary)
    rows = [r for r in summary if r["spacing"] == finest and math.isfinite(r["ground_at_peak"])]
    if not rows:
        return []
    stiff = [r for r in rows if r["young"] >= 1e8]
    soft = [r for r in rows if r["young"] <= 1e7]

    def names(rs):
        return ", ".join(f"{r['young']:.0e}" for r in rs) or "none"

    values = "; ".join(f"E = {r['young']:.0e}: {r['ground_at_peak']:+.2f} "
                       f"({r['peak_phase_deg']:.0f} deg)" for r in rows)  # fmt: skip
    at_start = [r for r in stiff if abs(r["ground_at_peak"]) <= NEAR_START]
    opposite = [r for r in soft if r["ground_at_peak"] <= NEAR_OPPOSITE]
    return [
        "", "**The paper's Fig. 5 claim.** While the response is linear (E ≥ 0.1 GPa) the "
        "tip's largest displacement comes as the ground motion passes its starting point; "
        "below 0.01 GPa it shifts toward the ground's opposite extreme. sphfem's ground at "
        f"the steady peaks (dx = {1e3 * finest:g} mm; 0: passing its start, -1: at the "
        f"opposite extreme; in brackets where in the ground's cycle): {values}.",
        "", f"- linear regime, passing its start (|ground at peak| ≤ {NEAR_START}): E = "
        f"{names(at_start)}; not: E = {names([r for r in stiff if r not in at_start])}",
        f"- soft, at the opposite extreme (≤ {NEAR_OPPOSITE}): E = {names(opposite)}; not: "
        f"E = {names([r for r in soft if r not in opposite])}",
    ]  # fmt: skip


def thread_lines(folder: Path, runs, run_rows) -> list[str]:
    """The members' perturbation against a change of thread count: each run of
    FOLDER/threads/runs (member 0 with another thread count) beside member 0 of
    FOLDER/runs, and the members' range there."""
    others = [r for f in sorted((folder / "threads" / "runs").glob("E*")) if (r := load_run(f))]
    if not others:
        return []
    rows = {(r.spacing, r.young, r.member): row for r, row in zip(runs, run_rows, strict=True)}
    groups = {(g.spacing, g.young): g for g in ensembles(runs)}
    lines = ["", "**The perturbation against a change of thread count.** Member 0 run again "
             "with another thread count (FOLDER/threads), beside member 0 and the members' "
             "range (smallest to largest) at one thread:", "",
             "| E [Pa] | dx [mm] | threads | measure | member 0 | other threads | "
             "difference | the members' range |", "|" + " --- |" * 8]  # fmt: skip
    same = True
    for r in others:
        base = rows.get((r.spacing, r.young, 0))
        g = groups.get((r.spacing, r.young))
        if base is None or g is None:
            continue
        other = summary_row(r)
        members = [rows[(m.spacing, m.young, m.member)] for m in g.runs]
        threads = (read_status(r.folder) or {}).get("threads", "?")
        same &= np.array_equal(run_tip(r), run_tip(g.runs[0]))
        for key, name in MEASURE_NAMES.items():
            v = [m[key] for m in members]
            lines.append(f"| {r.young:.0e} | {1e3 * r.spacing:g} | {threads} | {name} | "
                         f"{base[key]:.3f} | {other[key]:.3f} | "
                         f"{100 * (other[key] / base[key] - 1):+.1f} % | {min(v):.3f}-{max(v):.3f}"
                         f" ({100 * (max(v) - min(v)) / base[key]:.1f} %) |")  # fmt: skip
    if same:
        lines += ["", "The tip's series is the same bit for bit with either thread count: the "
                  "pair loop splits its work by the particles alone, so the thread count "
                  "moves nothing, and the members' perturbation stands for the round-off that "
                  "a change of code or compiler brings."]  # fmt: skip
    return lines


def run_tip(run: Run) -> np.ndarray:
    return run.series["baffle_ux_tip"]
