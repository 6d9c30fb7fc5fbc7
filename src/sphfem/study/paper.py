"""The paper's study: its tank with its baffle (examples/headline_baffle.toml) for each of
its baffle moduli, one run folder each under OUT/runs, at the paper's resolution or a
coarse preset. Above the loop: it uses the sweep, which uses only what a user's script
could.
"""

import math
from pathlib import Path

from sphfem.examples import examples_folder
from sphfem.study.sweep import Variant, check_variants, run_variants

# The paper's seven moduli [Pa], stiffest first (its Figs. 3-4)
PAPER_MODULI = (1e11, 1e10, 1e9, 1e8, 5e7, 1e7, 2e6)
# dx [m]: the paper's 1.5 mm, or 3 mm for a quick look (a 5 s run in minutes)
PRESETS = {"paper": 0.0015, "coarse": 0.003}
# the free surface along the whole tank at every series row (the paper's Fig. 6), and
# snapshots for the particle figures and the animation
PROFILE_POINTS = 61
SNAPSHOT_INTERVAL = 0.05
YOUNG = "solids.0.material.young"

# What the paper leaves open, and the resolution, each changed alone from the study's
# case at E = 1e7 Pa (where the paper reports 27 mm), at dx = 3 mm to afford it (the
# resolution's own rows at 2 mm, and at 1.5 mm the study's run): (folder, what it
# changes, its settings). The report sets each beside the base run of the same dx.
SENSITIVITY_YOUNG = 1e7
SENSITIVITY_SPACING = 0.003
SENSITIVITY = (
    ("dx_2mm", "dx = 2 mm (3 mm)", ("resolution.spacing=0.002",)),
    ("base", "the study's case at dx = 3 mm", ()),
    ("lid_0.2m", "a closed tank 0.2 m high (open, 0.3 m)", ("tank.height=0.2", "tank.lid=true")),
    ("steel", "baffle density 7850 kg/m3 (1100)", ("solids.0.material.density=7850",)),
    ("damping", "damping mu = 4.5 1/s, about 5 % of critical at the dry first mode (none)",
     ("solids.0.damping=4.5",)),
    ("depth_79mm", "water 79 mm deep (100 mm): what the paper's 10,546 particles fill at "
     "dx = 1.5 mm", ("fluid.blocks.0.y=[0.0, 0.079]",)),
)  # fmt: skip


def paper_case() -> Path:
    return examples_folder() / "headline_baffle.toml"


# An ensemble's member k > 0 moves each particle's start by up to this many dx, from
# seed k (case [initial]); member 0 is the lattice itself. Far below anything physical:
# its effect on a run is of the order of a change of thread count (docs/study/report.md)
MEMBER_PERTURBATION = 1e-6


def run_name(young: float, spacing: float = PRESETS["paper"], member: int = 0) -> str:
    """E<E>, then _dx<dx>mm off the paper's spacing and _m<k> for member k > 0."""
    name = f"E{young:.0e}"
    if not math.isclose(spacing, PRESETS["paper"], rel_tol=1e-9):
        name += f"_dx{1e3 * spacing:g}mm"
    return name + (f"_m{member}" if member else "")


def member_settings(member: int) -> tuple[str, ...]:
    """The settings that make member k of an ensemble (none for member 0)."""
    if member == 0:
        return ()
    return (f"initial.perturbation={MEMBER_PERTURBATION:g}", f"initial.seed={member}")


def study_settings(spacing: float, end_time: float, extra=()) -> list[str]:
    return [
        f"resolution.spacing={spacing}",
        f"end_time={end_time}",
        f"probes.profile={PROFILE_POINTS}",
        f"output.snapshot_interval={SNAPSHOT_INTERVAL}",
        *extra,
    ]


def study_variants(moduli, spacing: float = PRESETS["paper"], members: int = 1) -> list[Variant]:
    """One variant a modulus and member, the members of a modulus together."""
    return [
        Variant((f"{YOUNG}={e:g}", *member_settings(k)), label=run_name(e, spacing, k))
        for e in moduli
        for k in range(members)
    ]


def sensitivity_variants() -> list[Variant]:
    return [Variant(tuple(settings), label=name) for name, _, settings in SENSITIVITY]


def run_sensitivity(
    out, end_time=5.0, workers=1, threads=1, scheduler=None, settings=(), report=None,
    tick=None, case_file=None,
):  # fmt: skip
    """Run (or read back, or resume) the sensitivity set into OUT/sensitivity/<name>."""
    case_file = Path(case_file) if case_file else paper_case()
    todo = sensitivity_variants()
    common = study_settings(SENSITIVITY_SPACING, end_time,
                            [f"{YOUNG}={SENSITIVITY_YOUNG:g}", *settings])  # fmt: skip
    check_variants(case_file, todo, common)
    return run_variants(
        case_file, todo, Path(out) / "sensitivity", common, workers, threads, report,
        scheduler, tick,
    )  # fmt: skip


def run_study(
    out,
    moduli=PAPER_MODULI,
    spacing=PRESETS["paper"],
    end_time=5.0,
    workers=1,
    threads=1,
    scheduler=None,
    settings=(),
    report=None,
    tick=None,
    case_file=None,
    members=1,
):
    """Run (or read back, or resume) every modulus, `members` times each, into
    OUT/runs/<run_name>; the rows of OUT/runs/sweep.csv. Every run's case is checked
    before the first starts."""
    case_file = Path(case_file) if case_file else paper_case()
    todo = study_variants(moduli, spacing, members)
    common = study_settings(spacing, end_time, settings)
    check_variants(case_file, todo, common)
    return run_variants(
        case_file, todo, Path(out) / "runs", common, workers, threads, report, scheduler, tick
    )
