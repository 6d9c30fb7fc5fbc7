"""Figures of a run folder (matplotlib, no screen needed)."""

from pathlib import Path

import h5py
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import meshio  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402


def plot_run(folder, columns=None, at=None) -> list[Path]:
    """series.png (by default the free-surface probes and the solids' recorded points'
    horizontal displacement) and particles.png (the particles by pressure, with the
    solids as that snapshot has them: the last snapshot, or the one nearest time `at`)."""
    folder = Path(folder)
    written = []
    with h5py.File(folder / "series.h5", "r") as f:
        t = f["t"][:]
        if not columns:
            columns = [c for c in f if c.startswith("eta_") or "_ux_" in c] or ["kinetic"]
        fig, axes = plt.subplots(
            len(columns), 1, figsize=(8, 2.2 * len(columns)), sharex=True, squeeze=False
        )
        for ax, c in zip(axes[:, 0], columns, strict=True):
            ax.plot(t, f[c][:], lw=1)
            unit = f[c].attrs.get("unit", "")
            ax.set_ylabel(f"{c} [{unit}]" if unit else c)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        p = folder / "series.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        written.append(p)
    snaps = sorted((folder / "snapshots").glob("fluid_*.vtu"))
    if snaps:
        times = snapshot_times(folder / "snapshots" / "fluid.pvd")
        k = (
            len(snaps) - 1
            if at is None
            else min(range(len(times)), key=lambda i: abs(times[i] - at))
        )
        m = meshio.read(snaps[k])
        fig, ax = plt.subplots(figsize=(8, 4))
        pressure = m.point_data["pressure"]
        # the colour scale of the bulk: a few particles' acoustic spikes would flatten it
        low, high = np.percentile(pressure, [0.5, 99.5])
        sc = ax.scatter(
            m.points[:, 0],
            m.points[:, 1],
            c=pressure,
            s=1.5,
            cmap="viridis",
            linewidths=0,
            vmin=low,
            vmax=high,
        )
        fig.colorbar(sc, ax=ax, label="pressure [Pa]", extend="both")
        # the solids' deformed meshes of the same snapshot (fluid_00012.vtu: solid_*_00012.vtu)
        number = snaps[k].name.removeprefix("fluid")
        for solid in sorted((folder / "snapshots").glob(f"solid_*{number}")):
            mesh = meshio.read(solid)
            quads = [mesh.points[c, :2] for block in mesh.cells for c in block.data]
            ax.add_collection(
                PolyCollection(quads, facecolors="0.75", edgecolors="0.35", linewidths=0.2)
            )
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"t = {times[k]:.3g} s ({snaps[k].name})")
        fig.tight_layout()
        p = folder / "particles.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        written.append(p)
    return written


def snapshot_times(pvd: Path) -> list[float]:
    """The times of a ParaView collection's datasets, in file order."""
    import xml.etree.ElementTree as ET

    return [float(d.get("timestep")) for d in ET.parse(pvd).getroot().iter("DataSet")]
