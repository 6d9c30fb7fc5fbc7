"""Figures of a run folder (matplotlib, no screen needed)."""

from pathlib import Path

import h5py
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import meshio  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from sphfem.output.series import read_series  # noqa: E402
from sphfem.output.vtk import read_index  # noqa: E402


def plot_run(folder, columns=None, at=None) -> list[Path]:
    """series.png (by default the free-surface probes and the solids' recorded points'
    horizontal displacement) and particles.png (the particles by pressure, with the
    solids as that snapshot has them: the last snapshot, or the one nearest time `at`)."""
    folder = Path(folder)
    series, units = read_series(folder), series_units(folder)
    t = series["t"]
    if not columns:
        columns = [c for c in series if c.startswith("eta_") or "_ux_" in c] or ["kinetic"]
    missing = [c for c in columns if c not in series]
    if missing:
        raise KeyError(f"{folder}: no series column {', '.join(missing)}")
    fig, axes = plt.subplots(
        len(columns), 1, figsize=(8, 2.2 * len(columns)), sharex=True, squeeze=False
    )
    for ax, c in zip(axes[:, 0], columns, strict=True):
        ax.plot(t, series[c], lw=1)
        unit = units.get(c, "")
        ax.set_ylabel(f"{c} [{unit}]" if unit else c)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    written = [folder / "series.png"]
    fig.savefig(written[0], dpi=120)
    plt.close(fig)
    pvd = folder / "snapshots" / "fluid.pvd"
    entries = read_index(pvd) if pvd.exists() else []
    if not entries:
        return written
    k = len(entries) - 1 if at is None else min(range(len(entries)),
                                                 key=lambda i: abs(entries[i][0] - at))  # fmt: skip
    time, name = entries[k]
    m = meshio.read(folder / "snapshots" / name)
    fig, ax = plt.subplots(figsize=(8, 4))
    pressure = m.point_data["pressure"]
    # the colour scale of the bulk: a few particles' acoustic spikes would flatten it
    low, high = np.percentile(pressure, [0.5, 99.5])
    sc = ax.scatter(m.points[:, 0], m.points[:, 1], c=pressure, s=1.5, cmap="viridis",
                    linewidths=0, vmin=low, vmax=high)  # fmt: skip
    fig.colorbar(sc, ax=ax, label="pressure [Pa]", extend="both")
    # the solids' deformed meshes of the same snapshot (fluid_00012.vtu: solid_*_00012.vtu)
    number = name.removeprefix("fluid")
    for solid in sorted((folder / "snapshots").glob(f"solid_*{number}")):
        mesh = meshio.read(solid)
        quads = [mesh.points[c, :2] for block in mesh.cells for c in block.data]
        ax.add_collection(
            PolyCollection(quads, facecolors="0.75", edgecolors="0.35", linewidths=0.2)
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"t = {time:.3g} s ({name})")
    fig.tight_layout()
    written.append(folder / "particles.png")
    fig.savefig(written[1], dpi=120)
    plt.close(fig)
    return written


def series_units(folder: Path) -> dict[str, str]:
    """Each series column's unit: from series.h5, or from series.csv's header."""
    if (folder / "series.h5").exists():
        with h5py.File(folder / "series.h5", "r", swmr=True) as f:
            return {c: f[c].attrs.get("unit", "") for c in f}
    header = (folder / "series.csv").read_text(encoding="utf-8").split("\n", 1)[0]
    out = {}
    for h in header.split(","):
        name, _, unit = h.partition(" [")
        out[name] = unit.removesuffix("]")
    return out


def snapshot_times(pvd: Path) -> list[float]:
    """The times of a ParaView collection's datasets, in file order."""
    return [t for t, _ in read_index(pvd)]
