"""Dam break through an elastic gate (Antoci et al. 2007): run, compare, draw.

    python validation/antoci_gate.py [--out runs] [--spacing 0.0025]
    python validation/antoci_gate.py --young 12e6 7.8e6 6e6 5e6 4e6
    python validation/antoci_gate.py --young 7.8e6 --poisson 0.47 [--set scheme.alpha=0.02]
        [--gap 0.00025]

Runs examples/antoci_gate.toml with each coupling method into
OUT/antoci_gate_<method> (or reads a finished run there), prints the peak and
RMS errors of the gate's free-end displacement against the experiment (and
those of Antoci's own SPH, for scale) and writes docs/antoci_gate.png:
experiment, Antoci's SPH and sphfem with both couplings.

With --young, a material scan instead: the contact coupling (or `--method
wall_particles`) with each Young's modulus (everything else as the example) into
OUT/antoci_gate_<method>_E<E>,
printing the horizontal peak and the mean over 0.24-0.36 s (where the measured
gate moves slowly) against the experiment, and writing
docs/antoci_gate_young.png. It shows which stiffness the measurement implies;
it does not change the example's material. `--poisson` sets the gate's Poisson ratio
(SPHinXsys's gate: E = 7.8 MPa, nu = 0.47), and `--set KEY=VALUE`
(repeatable; a dotted key of the case file, a TOML value) changes anything else, e.g.
`--set scheme.delta_sph=0.0` or `--set fluid.sound_speed=30.0`; `--gap` hangs the
gate's free end that far above the floor (default one spacing, as the example, also
with `--spacing`; the 79 mm free length and the support above follow). Each option given
goes into the run folder's name (`_nu0.47`, `_dx0.00125`, `_scheme.alpha0.02`), so
a finished run is read back only for the settings it was run with; with any of them
the figure goes into OUT instead of docs/.
"""

import argparse
import json
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sphfem.case import (  # noqa: E402
    CaseError,
    apply_settings,
    case_from_dict,
    merge,
    split_setting,
)
from sphfem.metrics import history_error, read_reference  # noqa: E402
from sphfem.simulation import Simulation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"  # copies of ../shared/reference/antoci2007_*.dat
EXAMPLE = ROOT / "examples" / "antoci_gate.toml"
METHODS = ("contact", "wall_particles")
LABELS = {"contact": "contact (the paper's coupling)", "wall_particles": "wall particles + contact"}


LATE = (0.24, 0.36)  # s: the measured gate moves slowly here


def parse_settings(items):
    """{dotted key: value text} of `--set KEY=VALUE` items (the command line's --set,
    `sphfem.case.apply_settings`), checked on the example before any run."""
    try:
        out = dict(split_setting(item) for item in items or ())
        apply_settings(tomllib.loads(EXAMPLE.read_text()), setting_items(out))
    except CaseError as err:
        raise SystemExit(str(err)) from None
    return out


def setting_items(settings):
    """The KEY=VALUE texts of a {dotted key: value text} dict."""
    return [f"{key}={value}" for key, value in settings.items()]


@dataclass(frozen=True)
class Variant:
    """The example as changed by the options (None, or empty: as the example)."""

    spacing: float | None = None
    poisson: float | None = None
    settings: dict = field(default_factory=dict)  # dotted key: TOML value text
    gap: float | None = None

    def suffix(self):
        """The run folder's name tail (empty for the example as is)."""
        tail = "" if self.poisson is None else f"_nu{self.poisson:g}"
        tail += "" if self.spacing is None else f"_dx{self.spacing:g}"
        tail += "" if self.gap is None else f"_gap{self.gap:g}"
        return tail + "".join(f"_{k}{v}" for k, v in sorted(self.settings.items()))


def gate_case(variant, method, young=None):
    """The example as `variant` changes it, coupled by `method`, with the gate's E `young`."""
    data = tomllib.loads(EXAMPLE.read_text())
    data = merge(data, {"coupling": {"method": method}})
    if young is not None:
        data["solids"][0]["material"]["young"] = young
    if variant.poisson is not None:
        data["solids"][0]["material"]["poisson"] = variant.poisson
    if variant.settings:
        data = apply_settings(data, setting_items(variant.settings))
    gate, wall = data["solids"]
    gap, spacing = variant.gap, variant.spacing
    if spacing is not None:
        data = merge(data, {"resolution": {"spacing": spacing}})
        gate["elements_along"] = max(gate["elements_along"], round(gate["length"] / spacing))
        gap = spacing if gap is None else gap  # the example's gap is one spacing
    if gap is not None:
        # the gate (hanging down) that far above the floor, as long as before; the wall
        # above follows its top
        top = gap + gate["length"]
        gate |= {"base": [gate["base"][0], top], "points": {"tip": [gate["base"][0], gap]}}
        wall |= {"base": [wall["base"][0], top], "length": data["tank"]["height"] - top}
    data["solids"] = [gate, wall]
    return case_from_dict(data, ROOT / "examples")


def tip_history(folder, variant, method, young=None):
    """(t, ux, uy) of the gate's free end, from `folder` (run there if not finished)."""
    status = folder / "status.json"
    if status.exists() and json.loads(status.read_text()).get("state") == "finished":
        print(f"{method}: reading the finished run in {folder}")
    else:
        case = gate_case(variant, method, young)
        wall = time.perf_counter()
        res = Simulation(case).run(out=folder, force=status.exists())
        print(
            f"{method}: {res.particles} particles, dx = {case.resolution.spacing} m, "
            f"{res.steps} steps, {time.perf_counter() - wall:.1f} s wall for {case.end_time} s"
        )
    with h5py.File(folder / "series.h5", "r") as f:
        return f["t"][:], f["gate_ux_tip"][:], f["gate_uy_tip"][:]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs", help="folder of the run folders")
    ap.add_argument("--spacing", type=float, default=None, help="dx [m]; default the example's")
    ap.add_argument("--figure", type=Path, default=None, help="default docs/antoci_gate*.png")
    ap.add_argument("--young", type=float, nargs="+", help="material scan: E values [Pa]")
    ap.add_argument("--poisson", type=float, default=None, help="the gate's nu in the scan")
    ap.add_argument("--set", action="append", metavar="KEY=VALUE", help="a case-file setting")
    ap.add_argument("--gap", type=float, default=None, help="free end above the floor [m]")
    ap.add_argument("--method", choices=METHODS, default="contact", help="the scan's coupling")
    args = ap.parse_args()
    if args.gap is not None and not 0.0 < args.gap < 0.16 - 0.079:
        raise SystemExit(
            f"--gap = {args.gap}: allowed 0 < gap < 0.081 m (the gate's top below the tank's)"
        )
    variant = Variant(args.spacing, args.poisson, parse_settings(args.set), args.gap)
    tail = variant.suffix()
    # the docs' figures are those of the example as it is; other settings draw into OUT
    figures = ROOT / "docs" if not tail else args.out
    if args.young:
        name = tail + ("" if args.method == "contact" else f"_{args.method}")
        where = ROOT / "docs" if not name else args.out
        return young_scan(args, variant, args.figure or where / f"antoci_gate_young{name}.png")
    args.figure = args.figure or figures / f"antoci_gate{tail}.png"

    runs = {m: tip_history(args.out / f"antoci_gate_{m}{tail}", variant, m) for m in METHODS}
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ax, comp in ((axes[0], "x"), (axes[1], "y")):
        te, ue = read_reference(DATA / f"antoci2007_exp_tip_{comp}.dat")
        ta, ua = read_reference(DATA / f"antoci2007_sph_tip_{comp}.dat")
        within = (te >= ta[0]) & (te <= ta[-1])
        print(f"tip {comp}: Antoci SPH     {history_error(ta, ua, te[within], ue[within]).line()}")
        ax.plot(te, 1e3 * ue, "ko", label="experiment (Antoci et al. 2007)")
        ax.plot(ta, 1e3 * ua, "k--", lw=1, label="SPH, Antoci et al. 2007")
        for k, (method, (t, ux, uy)) in enumerate(runs.items()):
            ours = ux if comp == "x" else uy
            print(f"tip {comp}: {method:14s} {history_error(t, ours, te, ue).line()}")
            ax.plot(t, 1e3 * ours, f"C{3 + k}", lw=1.5, label=f"sphfem, {LABELS[method]}")
        ax.set_ylabel(f"free-end {'horizontal' if comp == 'x' else 'vertical'} [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[1].set_xlabel("t [s]")
    axes[1].set_xlim(0, 0.4)
    fig.tight_layout()
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=130)
    print(f"wrote {args.figure}")


def young_scan(args, variant, figure):
    """The coupling args.method with each E of args.young: peak and late mean vs experiment."""
    te, ue = read_reference(DATA / "antoci2007_exp_tip_x.dat")
    late = (te >= LATE[0]) & (te <= LATE[1])
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(te, 1e3 * ue, "ko", label="experiment (Antoci et al. 2007)")
    nu = "" if args.poisson is None else f", nu = {args.poisson:g}"
    for k, young in enumerate(args.young):
        folder = args.out / f"antoci_gate_{args.method}_E{young:g}{variant.suffix()}"
        t, ux, _ = tip_history(folder, variant, args.method, young)
        err = history_error(t, ux, te, ue)
        mean = float(np.interp(te[late], t, ux).mean())
        print(
            f"E = {young / 1e6:g} MPa{nu}: horizontal {err.line()}; "
            f"mean over {LATE[0]}-{LATE[1]} s "
            f"{1e3 * mean:.1f} mm vs {1e3 * ue[late].mean():.1f} "
            f"({100 * (mean / ue[late].mean() - 1):+.1f} %)"
        )
        ax.plot(
            t,
            1e3 * ux,
            f"C{k}",
            lw=1.5,
            label=f"sphfem, {args.method}, E = {young / 1e6:g} MPa{nu}",
        )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("free-end horizontal [mm]")
    ax.set_xlim(0, 0.4)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=130)
    print(f"wrote {figure}")


if __name__ == "__main__":
    main()
