"""Checkpoints: the complete integrator state, written atomically to HDF5."""

import os
from pathlib import Path

import h5py
import numpy as np

from sphfem.output import faults


def write_checkpoint(path: Path, arrays: dict[str, np.ndarray], scalars: dict[str, float]):
    """The previous checkpoint stays whole until the new one is: a run killed or out of
    disk space while writing resumes from the one before."""
    path = Path(path)
    tmp = path.with_suffix(".tmp")
    try:
        with h5py.File(tmp, "w") as f:
            for i, (k, v) in enumerate(arrays.items()):
                f.create_dataset(k, data=v)
                if i == 0:
                    faults.hit("checkpoint", tmp)
            for k, v in scalars.items():
                f.attrs[k] = v
    except BaseException:
        tmp.unlink(missing_ok=True)  # gives back the space a full disk needs
        raise
    os.replace(tmp, path)


def read_checkpoint(path: Path):
    with h5py.File(path, "r") as f:
        arrays = {}
        f.visititems(
            lambda name, obj: (
                arrays.__setitem__(name, np.asarray(obj[()]))
                if isinstance(obj, h5py.Dataset)
                else None
            )
        )
        scalars = dict(f.attrs)
    return arrays, scalars
