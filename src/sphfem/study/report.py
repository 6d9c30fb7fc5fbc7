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
from sphfem.output.series import read_series  # noqa: E402

# What the paper reports (Demir & Dincer, section 4; its Figs. 3-6)
PAPER = {
    "stiff_below_mm": 1.0,  # E >= 1 GPa: the tip moves less than 1 mm
    "at_1e7_mm": 27.0,  # 27 mm at E = 0.01 GPa, the end of the linear regime
    "saturation_mm": 36.0,  # the largest tip displacement, below 0.01 GPa
}
LINEAR_FROM = 1e7  # Pa: the paper's linear log-log regime is E >= 0.01 GPa
PROFILE_MODULI = (1e7, 5e7, 2e6)  # the paper's Fig. 6
SUMMARY_COLUMNS = (
    "young",
    "spacing",
    "end_time",
    "finished",
    "max_tip_mm",
    "t_max_tip",
    "phase_deg",
    "tip_frequency_hz",
    "max_wall_pressure_pa",
)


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
    def finished(self) -> bool:
        return self.info.get("state") == "finished"


def load_run(f: Path) -> Run | None:
    """The run in folder f, if it has ended with a summary."""
    if (f / "summary.json").exists() and (f / "case.toml").exists():
        info = json.loads((f / "summary.json").read_text())
        return Run(f, load_case(f / "case.toml"), info, read_series(f))
    return None


def load_runs(folder) -> list[Run]:
    """The runs with a summary under FOLDER/runs, stiffest first."""
    runs = [r for f in sorted((Path(folder) / "runs").glob("E*")) if (r := load_run(f))]
    runs.sort(key=lambda r: -r.young)
    return runs


def ground_frequency(case: Case) -> float:
    return case.motion.x.frequency


def summary_row(run: Run) -> dict:
    """One row of summary.csv: the tip's largest |ux|, when, its phase to the ground
    motion (x_g = A sin(2 pi f t): 0 deg at the start point moving forward, 180 deg at the
    start point moving back), the tip's dominant frequency (the largest peak of its
    spectrum, the mean removed) and the largest wall pressure of the probes on the walls."""
    s, case = run.series, run.case
    t, ux = s["t"], s["baffle_ux_tip"]
    k = int(np.argmax(np.abs(ux)))
    f_g = ground_frequency(case)
    phase = math.degrees(2 * math.pi * f_g * t[k] + case.motion.x.phase) % 360.0
    spectrum = np.abs(np.fft.rfft(ux - ux.mean()))
    freqs = np.fft.rfftfreq(len(ux), d=float(np.median(np.diff(t))))
    walls = [
        v for c, v in s.items() if c.startswith("p_") and ("left_wall" in c or "right_wall" in c)
    ]
    return {
        "young": run.young,
        "spacing": case.resolution.spacing,
        "end_time": case.end_time,
        "finished": run.finished,
        "max_tip_mm": 1e3 * float(abs(ux[k])),
        "t_max_tip": float(t[k]),
        "phase_deg": phase,
        "tip_frequency_hz": float(freqs[1:][np.argmax(spectrum[1:])]) if len(ux) > 2 else 0.0,
        "max_wall_pressure_pa": float(max(np.nanmax(v) for v in walls)) if walls else math.nan,
    }


def write_summary(rows, path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=SUMMARY_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def fit_linear_regime(rows) -> tuple[float, float] | None:
    """(slope, intercept) of log10 max_tip_mm against log10 E over E >= LINEAR_FROM."""
    pts = [(math.log10(r["young"]), math.log10(r["max_tip_mm"])) for r in rows
           if r["young"] >= LINEAR_FROM and r["max_tip_mm"] > 0]  # fmt: skip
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


def fig_tip_time(runs, folder: Path) -> list[Path]:
    fig, axes = plt.subplots(len(runs), 1, figsize=(7, 1.6 * len(runs) + 0.8), sharex=True,
                             squeeze=False)  # fmt: skip
    for ax, run in zip(axes[:, 0], runs, strict=True):
        ax.plot(run.series["t"], 1e3 * run.series["baffle_ux_tip"], lw=0.8)
        ax.set_ylabel(f"E = {run.young:.0e}\nux [mm]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("Tip displacement (the paper's Fig. 3)")
    fig.tight_layout()
    return _save(fig, folder, "fig3_tip_displacement")


def fig_max_tip(rows, fit, folder: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(6, 4.5))
    e = np.array([r["young"] for r in rows])
    m = np.array([r["max_tip_mm"] for r in rows])
    ax.loglog(e, m, "o-", label="sphfem")
    ax.loglog([1e7], [PAPER["at_1e7_mm"]], "s", color="k", label="paper: 27 mm at 0.01 GPa")
    ax.axhline(PAPER["saturation_mm"], color="k", ls=":", lw=1, label="paper: saturation 36 mm")
    ax.axhline(PAPER["stiff_below_mm"], color="0.5", ls="--", lw=1,
               label="paper: below 1 mm for E >= 1 GPa")  # fmt: skip
    if fit is not None:
        slope, intercept = fit
        xs = np.array([LINEAR_FROM, e.max()])
        ax.loglog(xs, 10 ** (intercept + slope * np.log10(xs)), "--", color="C1",
                  label=f"fit E >= {LINEAR_FROM:.0e}: slope {slope:.2f}")  # fmt: skip
    ax.set_xlabel("E [Pa]")
    ax.set_ylabel("largest |ux| of the tip [mm]")
    ax.set_title("Largest tip displacement (the paper's Fig. 4)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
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


def comparison_lines(rows, fit) -> list[str]:
    """Our numbers beside the paper's (a modulus not run: its row says so)."""
    by_e = {r["young"]: r for r in rows}
    stiff = [r for r in rows if r["young"] >= 1e9]
    soft = [r for r in rows if r["young"] <= 1e7]
    lines = ["| the paper | sphfem | difference |", "| --- | --- | --- |"]
    if stiff:
        worst = max(stiff, key=lambda r: r["max_tip_mm"])
        side = "below" if worst["max_tip_mm"] < PAPER["stiff_below_mm"] else "above"
        ours = f"up to {worst['max_tip_mm']:.2f} mm (E = {worst['young']:.0e})"
        lines.append(f"| E ≥ 1 GPa: tip below 1 mm | {ours} | {side} 1 mm |")
    else:
        lines.append("| E ≥ 1 GPa: tip below 1 mm | no run with E ≥ 1 GPa | |")
    if 1e7 in by_e:
        m = by_e[1e7]["max_tip_mm"]
        lines.append(f"| 27 mm at E = 0.01 GPa | {m:.1f} mm | {100 * (m / 27 - 1):+.0f} % |")
    else:
        lines.append("| 27 mm at E = 0.01 GPa | not run | |")
    if soft:
        m = max(r["max_tip_mm"] for r in soft)
        lines.append(f"| saturation, at most 36 mm | at most {m:.1f} mm (E ≤ 1e7) | "
                     f"{100 * (m / 36 - 1):+.0f} % |")  # fmt: skip
    else:
        lines.append("| saturation, at most 36 mm | no run with E ≤ 1e7 | |")
    slope = f"slope {fit[0]:.2f} for E ≥ 1e7" if fit is not None else "fewer than two runs"
    lines.append(f"| a linear log-log regime | {slope} | |")
    return lines


def sensitivity_lines(folder: Path, runs) -> list[str]:
    """The sensitivity set's table (OUT/sensitivity), each run beside the base run of its
    dx, and the resolution's rows (3, 2 mm and the study's own run at its dx); no lines
    before any of its runs has ended."""
    from sphfem.study.paper import SENSITIVITY, SENSITIVITY_YOUNG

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
    study = [summary_row(r) for r in runs if r.young == SENSITIVITY_YOUNG]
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
    if runs:
        lines += study_lines(folder, runs, animate)
    lines += sensitivity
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
             "fig6_free_surface", "snapshots"]  # fmt: skip
    shown = [figures / f"{n}.png" for n in order if (figures / f"{n}.png").exists()]
    return shown + sorted(figures.glob("animation_*.gif"))


def study_lines(folder: Path, runs, animate) -> list[str]:
    """The moduli's table and the comparison with the paper; makes the figures and
    summary.csv on the way."""
    figures = folder / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    rows = [summary_row(r) for r in runs]
    write_summary(rows, folder / "summary.csv")
    fit = fit_linear_regime(rows)
    fig_ground_motion(runs[0], figures)
    fig_tip_time(runs, figures)
    fig_max_tip(rows, fit, figures)
    fig_normalised(runs, figures)
    fig_profiles(runs, figures)
    fig_snapshots(runs, figures)
    chosen = [r for r in runs if r.young == animate] or runs[-1:]
    if animate is not None:
        animation(chosen[0], figures)
    dx = sorted({r["spacing"] for r in rows})
    lines = [
        f"Made by `sphfem report {folder}` from the runs in `{folder}/runs` "
        f"(dx = {', '.join(f'{1e3 * d:g} mm' for d in dx)}; "
        f"{sum(r['finished'] for r in rows)} of {len(rows)} runs finished).",
        "",
        "| E [Pa] | dx [mm] | end [s] | finished | largest tip ux [mm] | at t [s] | phase [deg] "
        "| tip frequency [Hz] | largest wall pressure [Pa] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['young']:.0e} | {1e3 * r['spacing']:g} | {r['end_time']:g} | "
            f"{'yes' if r['finished'] else 'no'} | {r['max_tip_mm']:.2f} | {r['t_max_tip']:.3f} "
            f"| {r['phase_deg']:.0f} | {r['tip_frequency_hz']:.2f} | "
            f"{r['max_wall_pressure_pa']:.0f} |"
        )
    return [*lines, "", "## Beside the paper", "", *comparison_lines(rows, fit)]
