"""Writing results: time series (HDF5 + CSV), VTK snapshots, checkpoints, the run folder."""
