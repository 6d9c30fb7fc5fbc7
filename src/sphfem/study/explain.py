"""Why the study's numbers differ from the paper's: the start-up, each of the paper's
open choices and the scheme's dissipation, each changed alone from the study's case, as
ensembles at dx = 3 mm set beside the study's own ensembles there (`sphfem study --preset
explain`, OUT/explain/<factor>/E<E>_dx3mm[_m<k>]). Above the loop, as the study is: each
factor is settings of the case file.
"""

from dataclasses import dataclass, replace
from pathlib import Path

from sphfem.study.paper import paper_case, study_settings, study_variants
from sphfem.study.sweep import check_variants, run_variants

EXPLAIN_SPACING = 0.003  # dx = 3 mm: within 2.5 % of 1.5 mm at E = 1e7 (the resolution's rows)
NINE_MODULI = (1e11, 1e10, 1e9, 1e8, 5e7, 1e7, 5e6, 2e6, 1e6)
STARTUP_MODULI = (1e9, 1e8, 1e7, 1e6)
CHOICE_MODULI = (1e9, 1e7)  # a linear baffle and the paper's 27 mm one
# the other reading of the viscosity also at E = 1e6 Pa, where a run of it was seen to stop
# (solid_unresolved at t = 0.465 s, dx = 3 mm; not seen again in a run to 0.6 s, 2 threads)


@dataclass(frozen=True)
class Factor:
    """One change from the study's case, run as an ensemble at each of its moduli."""

    name: str  # its folder under OUT/explain
    group: str  # start-up, open choice or dissipation
    what: str  # the change, the study's value in brackets
    settings: tuple[str, ...]
    moduli: tuple[float, ...] = CHOICE_MODULI
    members: int = 3
    spacing: float = EXPLAIN_SPACING

    def only(self, moduli=None, members=None) -> "Factor":
        """The factor at those of its moduli among `moduli` (all: None), with `members`
        members (its own: None)."""
        keep = self.moduli if moduli is None else tuple(e for e in self.moduli if e in moduli)
        return replace(self, moduli=keep, members=members or self.members)


FACTORS = (
    Factor("start_on_ground", "start-up",
           "the water at rest on the ground: in the tank's frame it starts at -v_tank(0) = "
           "-2 pi f A (at rest in the tank)",
           ('initial.water="at_rest_on_ground"',), STARTUP_MODULI, 5),
    Factor("ramp_1s", "start-up", "the motion ramped in over 1 s (at once)",
           ("motion.x.ramp=1.0",), STARTUP_MODULI, 5),
    Factor("ramp_2s", "start-up", "the motion ramped in over 2 s (at once)",
           ("motion.x.ramp=2.0",), STARTUP_MODULI, 5),
    Factor("viscosity_1_0.2", "open choice",
           "alpha = 1, beta = 0.2: the other reading of the paper's constants (0.2, 1)",
           ("scheme.alpha=1.0", "scheme.beta=0.2"), (*CHOICE_MODULI, 1e6)),
    Factor("alpha_0.05", "open choice", "alpha = 0.05 (0.2)", ("scheme.alpha=0.05",)),
    Factor("no_shifting", "open choice", "no particle shifting: the paper's scheme "
           "(delta+ shifting)", ('scheme.shifting="none"',)),
    Factor("c_30", "open choice", "sound speed 30 m/s: the paper's 0.016 ms step (15 m/s)",
           ("fluid.sound_speed=30.0",)),
    Factor("plain_q4", "open choice", "the paper's plain Q4 element (Q4 with incompatible "
           "modes)", ('solids.0.element="q4"',)),
    Factor("plane_stress", "open choice", "plane stress (plane strain)",
           ('solids.0.material.plane="stress"',)),
    Factor("depth_79mm", "open choice", "water 79 mm deep: what the paper's 10,546 particles "
           "fill at dx = 1.5 mm (100 mm)", ("fluid.blocks.0.y=[0.0, 0.079]",)),
    Factor("steel", "open choice", "baffle density 7850 kg/m3 (1100)",
           ("solids.0.material.density=7850",)),
    Factor("wall_particles", "open choice", "the other coupling, wall particles (contact)",
           ('coupling.method="wall_particles"',), NINE_MODULI),
    Factor("alpha_0.02", "dissipation", "alpha = 0.02 (0.2)", ("scheme.alpha=0.02",)),
    Factor("delta_sph", "dissipation", "delta-SPH density diffusion 0.1 with alpha = 0.01 "
           "(none, 0.2)", ("scheme.delta_sph=0.1", "scheme.alpha=0.01")),
    Factor("dx_1mm", "dissipation", "dx = 1 mm (3 mm)", (), CHOICE_MODULI, 1, 0.001),
    Factor("paper_setting", "dissipation", "the paper's own: dx = 1.5 mm and c0 = 30 m/s, "
           "its 0.016 ms step (3 mm, 15 m/s)", ("fluid.sound_speed=30.0",), CHOICE_MODULI, 1,
           0.0015),
)  # fmt: skip
BY_NAME = {f.name: f for f in FACTORS}


def factor_variants(factor: Factor):
    return study_variants(factor.moduli, factor.spacing, factor.members)


def run_factor(factor: Factor, out, end_time=5.0, workers=1, threads=1, scheduler=None,
               settings=(), report=None, tick=None, case_file=None):  # fmt: skip
    """Run (or read back, or resume) one factor's ensembles into OUT/explain/<name>/runs."""
    case_file = Path(case_file) if case_file else paper_case()
    todo = factor_variants(factor)
    common = study_settings(factor.spacing, end_time, [*factor.settings, *settings])
    check_variants(case_file, todo, common)
    folder = Path(out) / "explain" / factor.name / "runs"
    return run_variants(case_file, todo, folder, common, workers, threads, report, scheduler,
                        tick)  # fmt: skip


# The paper's own dissipation: alpha = 0.2 (or 1, the other reading), c0 = 30 m/s (from
# its 0.016 ms step), dx = 1.5 mm (h = 1.33 dx): nu_art = alpha h c0 / 8
PAPER_NU_ART = {f"alpha = {a:g}": a * 1.33 * 0.0015 * 30.0 / 8.0 for a in (0.2, 1.0)}
SAME_NU = 1.35  # two settings "share" nu_art within this factor


def factor_summaries(folder) -> dict[str, list[dict]]:
    """Each factor's ensembles' rows (report.ensemble_row), for those with a run ended."""
    from sphfem.study.report import ensemble_row, ensembles, load_runs, summary_row

    out = {}
    for f in FACTORS:
        runs = load_runs(Path(folder) / "explain" / f.name)
        if runs:
            out[f.name] = [ensemble_row([summary_row(r) for r in g.runs]) for g in ensembles(runs)]
    return out


def _range(r, key) -> str:
    v = f"{r[key]:.2f}"
    return v + (f" ({r[f'{key}_lo']:.2f}-{r[f'{key}_hi']:.2f})" if r["members"] > 1 else "")


def _beyond(r, base, key) -> bool:
    """The members' ranges of a factor and of the base do not overlap."""
    return r[f"{key}_lo"] > base[f"{key}_hi"] or r[f"{key}_hi"] < base[f"{key}_lo"]


def explain_lines(folder, study_summary) -> list[str]:
    """The report's section "Why these numbers differ from the paper's": each factor's
    ensembles beside the study's at dx = 3 mm, their effects on the start-up peak and the
    steady amplitude, whether they exceed the members' spread; no lines before any
    factor's run has ended."""
    done = factor_summaries(folder)
    if not done:
        return []
    base = {r["young"]: r for r in study_summary if abs(r["spacing"] - EXPLAIN_SPACING) < 1e-12}
    fine = {r["young"]: r for r in study_summary if abs(r["spacing"] - 0.0015) < 1e-12}
    lines = [
        "", "## Why these numbers differ from the paper's", "",
        "Each factor changes one thing from the study's case (in brackets the study's "
        "value) and runs as an ensemble at dx = 3 mm (`sphfem study --preset explain`), set "
        "beside the study's own ensemble at 3 mm (the base). nu_art = alpha h c0 / 8 is the "
        "kinematic viscosity that the artificial viscosity stands for (water: 1e-6 m2/s). "
        "Values: the mean of the members that finished, in brackets their smallest and "
        "largest; *beyond* says "
        "whether the factor's range and the base's do not overlap (an effect that exceeds "
        "what round-off alone does).", "",
        "| factor | changes | E [Pa] | members | nu_art [m2/s] | start-up peak [mm] | change "
        "| beyond | steady amplitude [mm] | change | beyond |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]  # fmt: skip
    for e in sorted({r["young"] for rows in done.values() for r in rows}, reverse=True):
        for label, what, rows in [("base", "the study's case at dx = 3 mm", [base.get(e)]),
                                  ("dx_1.5mm", "the study at dx = 1.5 mm", [fine.get(e)])] + [
            (f.name, f.what, [r for r in done.get(f.name, []) if r["young"] == e])
            for f in FACTORS
        ]:  # fmt: skip
            for r in (x for x in rows if x is not None):
                cells = []
                for key in ("startup_tip_mm", "steady_tip_mm"):
                    b = base.get(e)
                    if label == "base" or b is None:
                        cells += [_range(r, key), "", ""]
                    else:
                        cells += [_range(r, key), f"{100 * (r[key] / b[key] - 1):+.0f} %",
                                  "yes" if _beyond(r, b, key) else "no"]  # fmt: skip
                lines.append(f"| {label} | {what} | {e:.0e} | {r['members']} | "
                             f"{r['nu_art_m2_s']:.2e} | " + " | ".join(cells) + " |")  # fmt: skip
    return lines + verdict_lines(done, base)


MEASURES = {"startup_tip_mm": "start-up peak", "steady_tip_mm": "steady amplitude"}


def verdict_lines(done, base) -> list[str]:
    """In words, from the table: at each modulus, the factors whose effect exceeds the
    members' spread (largest first), and which ensemble comes nearest the paper's 27 mm
    at E = 1e7 Pa by each measure."""
    lines = [""]
    for e in sorted({r["young"] for rows in done.values() for r in rows}, reverse=True):
        b = base.get(e)
        if b is None:
            continue
        for key, name in MEASURES.items():
            moved = [(n, r[key] / b[key] - 1) for n, rows in done.items() for r in rows
                     if r["young"] == e and _beyond(r, b, key)]  # fmt: skip
            moved.sort(key=lambda m: -abs(m[1]))
            said = ", ".join(f"{n} ({100 * d:+.0f} %)" for n, d in moved) or "none"
            lines.append(f"- E = {e:.0e} Pa, {name}: beyond the members' spread: {said}")
    at = [(n, r) for n, rows in done.items() for r in rows if r["young"] == 1e7]
    if 1e7 in base:
        at.append(("base", base[1e7]))
    for key, name in MEASURES.items():
        if at:
            n, r = min(at, key=lambda a: abs(a[1][key] - 27.0))
            lines.append(f"- nearest the paper's 27 mm at E = 1e7 Pa by the {name}: {n}, "
                         f"{r[key]:.1f} mm")  # fmt: skip
    return lines


def dissipation_points(folder, study_summary, young) -> list[tuple[str, dict]]:
    """(label, ensemble row) of every ensemble at modulus `young` whose dissipation differs
    only through alpha, c0 and dx: the study's at each dx and the dissipation factors."""
    keep = (
        "viscosity_1_0.2",
        "alpha_0.05",
        "c_30",
        "alpha_0.02",
        "delta_sph",
        "dx_1mm",
        "paper_setting",
    )
    pts = [(f"study, dx = {1e3 * r['spacing']:g} mm", r) for r in study_summary
           if r["young"] == young]  # fmt: skip
    for name, rows in factor_summaries(folder).items():
        if name in keep:
            pts += [(name, r) for r in rows if r["young"] == young]
    return sorted(pts, key=lambda p: p[1]["nu_art_m2_s"])


def fig_dissipation(folder, study_summary, figures: Path) -> list[Path]:
    """The start-up peak and the steady amplitude against nu_art at E = 1e7 and 1e9 Pa:
    the members' range as bars, the per-cycle peaks' smallest and largest as thin bars,
    the paper's own nu_art as lines."""
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import NullFormatter

    from sphfem.study.report import _save

    panels = [(e, dissipation_points(folder, study_summary, e)) for e in CHOICE_MODULI]
    panels = [(e, p) for e, p in panels if p]
    if not panels:
        return []
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.4), squeeze=False)
    for ax, (e, pts) in zip(axes[0], panels, strict=True):
        nu = np.array([r["nu_art_m2_s"] for _, r in pts])
        for key, marker, color, label in (
            ("startup_tip_mm", "o", "C0", "start-up peak"),
            ("steady_tip_mm", "s", "C1", "steady amplitude"),
        ):
            v = np.array([r[key] for _, r in pts])
            lo = v - [r[f"{key}_lo"] for _, r in pts]
            hi = np.array([r[f"{key}_hi"] for _, r in pts]) - v
            ax.errorbar(nu, v, yerr=[lo, hi], fmt=marker, color=color, capsize=3, ms=5,
                        label=f"{label} (bars: members)")  # fmt: skip
        cyc_lo = [r["steady_tip_min_mm_lo"] for _, r in pts]
        cyc_hi = [r["steady_tip_max_mm_hi"] for _, r in pts]
        ax.vlines(nu * 1.06, cyc_lo, cyc_hi, color="C1", lw=0.6, alpha=0.6,
                  label="per-cycle peaks, smallest to largest")  # fmt: skip
        for (name, r), x in zip(pts, nu, strict=True):
            ax.annotate(name, (x, r["startup_tip_mm"]), fontsize=6, rotation=60,
                        xytext=(2, 4), textcoords="offset points")  # fmt: skip
        for k, (reading, x) in enumerate(PAPER_NU_ART.items()):
            ax.axvline(x, color="k", ls=":" if k else "--", lw=0.8,
                       label=f"the paper's own, {reading}")  # fmt: skip
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # the decades' labels only
        ax.set_xlabel("nu_art = alpha h c0 / 8 [m2/s]")
        ax.set_ylabel("tip |ux| [mm]")
        ax.set_title(f"E = {e:.0e} Pa", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle("The tip against the scheme's dissipation", fontsize=11)
    fig.tight_layout()
    return _save(fig, figures, "fig7_dissipation")


def shared_dissipation_lines(folder, study_summary) -> list[str]:
    """Pairs of ensembles whose nu_art agree within SAME_NU but whose alpha, c0 or dx do
    not, and how far their measures differ."""
    lines = []
    for e in CHOICE_MODULI:
        pts = dissipation_points(folder, study_summary, e)
        for i, (na, a) in enumerate(pts):
            for nb, b in pts[i + 1 :]:
                ratio = b["nu_art_m2_s"] / a["nu_art_m2_s"]
                if ratio <= SAME_NU:
                    d = [100 * (b[k] / a[k] - 1) for k in ("startup_tip_mm", "steady_tip_mm")]
                    lines.append(f"- E = {e:.0e} Pa: {na} and {nb} (nu_art {a['nu_art_m2_s']:.2e}"
                                 f" and {b['nu_art_m2_s']:.2e}): start-up peak {d[0]:+.0f} %, "
                                 f"steady amplitude {d[1]:+.0f} %")  # fmt: skip
    return lines
