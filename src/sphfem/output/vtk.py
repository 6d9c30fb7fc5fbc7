"""Particle snapshots as VTK unstructured grids (.vtu) with a ParaView .pvd index."""

from pathlib import Path

import meshio
import numpy as np

from sphfem.output import faults
from sphfem.output.files import write_whole


def read_index(pvd: Path) -> list[tuple[float, str]]:
    """(time, file) of each dataset of a ParaView collection (.pvd), in its order."""
    import xml.etree.ElementTree as ET

    return [(float(d.get("timestep")), d.get("file")) for d in ET.parse(pvd).iter("DataSet")]


class Snapshots:
    def __init__(self, folder: Path, name: str = "fluid"):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.name = name
        self.entries: list[tuple[float, str]] = []
        pvd = self.folder / f"{name}.pvd"
        if pvd.exists():  # resuming: keep the entries already written
            self.entries = read_index(pvd)

    def write(self, t: float, points: np.ndarray, data: dict[str, np.ndarray], cells=None):
        """Write one snapshot; points (N, 2); data arrays (N,) or (N, 2) per point;
        cells (type, connectivity), default one vertex per point."""
        self.entries = [e for e in self.entries if e[0] < t - 1e-12]
        index = len(self.entries)
        fname = f"{self.name}_{index:05d}.vtu"
        pts3 = np.column_stack([points, np.zeros(len(points))])
        point_data = {}
        for k, v in data.items():
            v = np.asarray(v)
            point_data[k] = np.column_stack([v, np.zeros(len(v))]) if v.ndim == 2 else v
        if cells is None:
            cells = ("vertex", np.arange(len(points)).reshape(-1, 1))
        mesh = meshio.Mesh(pts3, [cells], point_data=point_data)
        meshio.write(self.folder / fname, mesh, binary=True)
        faults.hit("snapshot", self.folder / fname)
        self.entries.append((t, fname))
        self._write_pvd()

    def _write_pvd(self):
        lines = [
            '<?xml version="1.0"?>',
            '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
            "  <Collection>",
        ]
        lines += [
            f'    <DataSet timestep="{t!r}" group="" part="0" file="{f}"/>' for t, f in self.entries
        ]
        lines += ["  </Collection>", "</VTKFile>", ""]
        # whole or not at all: a run stopped while writing it resumes from the old index
        write_whole(self.folder / f"{self.name}.pvd", "\n".join(lines))
