"""Checkpoints: the complete integrator state, written atomically to HDF5."""

import os
from pathlib import Path

import h5py
import numpy as np


def write_checkpoint(path: Path, arrays: dict[str, np.ndarray], scalars: dict[str, float]):
    path = Path(path)
    tmp = path.with_suffix(".tmp")
    with h5py.File(tmp, "w") as f:
        for k, v in arrays.items():
            f.create_dataset(k, data=v)
        for k, v in scalars.items():
            f.attrs[k] = v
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
