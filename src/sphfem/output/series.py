"""Time series: one row per output time, kept in memory and appended to HDF5.

The HDF5 file holds one 1-D dataset per column (h5py: f["t"][:]); each column
carries its unit as an attribute. It is flushed after every row, so a run
that stops keeps what it had measured, and it is written in SWMR mode, so a
running case can be watched: h5py.File(path, "r", swmr=True). On close a CSV
copy is written for pandas (pd.read_csv).
"""

import csv
import io
from pathlib import Path

import h5py
import numpy as np

from sphfem.output import faults
from sphfem.output.files import write_whole


class Series:
    def __init__(self, columns: dict[str, str], path: Path | None = None, resume_until=None):
        """columns: name -> unit. With resume_until, rows after that time are dropped."""
        self.units = dict(columns)
        self.rows: dict[str, list[float]] = {c: [] for c in columns}
        self.path = Path(path) if path else None
        self._h5 = None
        if self.path is None:
            return
        if resume_until is not None and self.path.exists():
            # read as an SWMR reader: a writer killed outright (SIGKILL) leaves the file
            # marked open for writing, which a plain read refuses; every row up to the
            # checkpoint was flushed long before
            with h5py.File(self.path, "r", swmr=True) as f:
                n = min(len(f[c]) for c in columns)
                keep = np.asarray(f["t"][:n]) <= resume_until + 1e-12
                for c in columns:
                    self.rows[c] = np.asarray(f[c][:n], dtype=float)[keep].tolist()
        # written beside and moved over the old file once it holds the kept rows: a run
        # stopped here resumes from the old file
        tmp = self.path.with_suffix(".h5.tmp")
        self._h5 = h5py.File(tmp, "w", libver="latest")
        for c, unit in columns.items():
            d = self._h5.create_dataset(
                c, data=np.asarray(self.rows[c], dtype=float), maxshape=(None,), chunks=(1024,)
            )
            d.attrs["unit"] = unit
        self._h5.swmr_mode = True
        self._h5.flush()
        tmp.replace(self.path)  # the open file goes on writing under its new name
        # a row is written through h5py's low-level datasets, one element each, then the
        # file flushed once: h5py's slicing, a lookup and a flush per column took 27 ms a
        # row of 45 columns on machine D (27 s of the paper's case), this 5
        self._columns = [self._h5[c].id for c in columns]
        self._one = h5py.h5s.create_simple((1,))
        self._cell = np.empty(1)

    def append(self, row: dict[str, float]):
        for c in self.units:
            self.rows[c].append(float(row[c]))
        if self._h5 is not None:
            n = len(self.rows["t"])
            for i, (c, column) in enumerate(zip(self.units, self._columns, strict=True)):
                column.set_extent((n,))
                space = column.get_space()
                space.select_hyperslab((n - 1,), (1,))
                self._cell[0] = self.rows[c][-1]
                column.write(self._one, space, self._cell)
                if i == 0:
                    faults.hit("series", self.path)
            self._h5.flush()  # the row whole, for a reader (SWMR) and for a run that stops

    def arrays(self) -> dict[str, np.ndarray]:
        return {c: np.asarray(v, dtype=float) for c, v in self.rows.items()}

    def close(self):
        if self._h5 is None:
            return
        self._h5.close()
        self._h5 = None
        text = io.StringIO(newline="")
        w = csv.writer(text)
        w.writerow([f"{c} [{u}]" if u else c for c, u in self.units.items()])
        cols = [self.rows[c] for c in self.units]
        for row in zip(*cols, strict=True):
            w.writerow([repr(v) for v in row])
        write_whole(self.path.with_suffix(".csv"), text.getvalue())


def read_series(folder: Path) -> dict[str, np.ndarray]:
    """The series a run folder holds, column -> array: FOLDER/series.h5 (also while the
    run writes it), or its CSV copy where that is newer (a closed run writes the copy
    last, with every digit; a run's CSV copied over an older run's folder must not be
    shadowed by the HDF5 file left there) or the HDF5 file is not kept (a committed run)."""
    folder = Path(folder)
    h5, text = folder / "series.h5", folder / "series.csv"
    if h5.exists() and not (text.exists() and text.stat().st_mtime > h5.stat().st_mtime):
        with h5py.File(h5, "r", swmr=True) as f:
            # a run stopped half-way through a row has written it to some columns only
            n = min(len(f[c]) for c in f)
            return {c: np.asarray(f[c][:n], dtype=float) for c in f}
    with open(text, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    names = [h.split(" [")[0] for h in rows[0]]
    values = np.array(rows[1:], dtype=float).reshape(-1, len(names))
    return {c: values[:, k].copy() for k, c in enumerate(names)}
