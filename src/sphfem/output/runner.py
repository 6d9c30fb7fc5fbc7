"""What a run writes and when: series rows, snapshots, checkpoints, status."""

import errno
import math
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

from sphfem.output import faults
from sphfem.output.checkpoint import read_checkpoint, write_checkpoint
from sphfem.output.rundir import prepare, write_status
from sphfem.output.series import Series
from sphfem.output.vtk import Snapshots

EPS = 1e-12
PROGRESS_EVERY = 2.0  # s of wall time between progress writes to status.json
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)


def out_of_space(exc: BaseException) -> bool:
    """Whether a write failed for want of space (HDF5 reports it as RuntimeError naming
    the errno in its text, also when it later cannot close the file)."""
    return getattr(exc, "errno", None) in DISK_FULL or "errno = 28" in str(exc)


class DiskFull(RuntimeError):
    """A write failed for want of space; the message names the folder, the file and the
    last checkpoint, which is intact."""

    reason = "disk_full"
    hdf5_failed = False  # an HDF5 file failed to write: the library may crash at exit


class Outputs:
    def __init__(self, sim, out, force=False, resume=False):
        self.sim = sim
        o = sim.case.output
        self.folder = (
            None if out is None else prepare(Path(out), sim.case.resolved(), force, resume)
        )
        self.resume = resume
        self.series_dt, self.snap_dt, self.ckpt_dt = (
            o.series_interval,
            o.snapshot_interval,
            o.checkpoint_interval,
        )
        self.next_series = self.next_snap = 0.0
        self.next_ckpt = self.ckpt_dt
        self.snapshots = None
        self.solid_snapshots = []
        self.series = None
        self.wall_start = self.last_progress = time.perf_counter()
        self.t_start = 0.0
        self.last_checkpoint = None  # its simulated time, once one is written or read
        self.checkpointed = False  # a checkpoint was written after the last step
        self.checkpoint_bytes = 0  # the size of the last checkpoint (or of the state)

    @contextmanager
    def writing(self, what: str, state, nbytes: int = 0):
        """Write `what` (about `nbytes`), first making sure that the disk keeps room for
        a checkpoint and the closing files after it (`reserve_bytes`), and turn a write
        that still fails for want of space into DiskFull, saying where."""
        if self.folder is None:
            yield
            return
        free, need = shutil.disk_usage(self.folder).free, nbytes + self.reserve_bytes()
        if free < need:
            why = f"{free / 1e3:.0f} kB free, less than the {need / 1e3:.0f} kB it needs"
            raise DiskFull(self.full(what, state, why))
        try:
            yield
        except (OSError, RuntimeError) as exc:
            if not out_of_space(exc):
                raise
            err = DiskFull(self.full(what, state, "No space left on device"))
            err.hdf5_failed = isinstance(exc, RuntimeError)
            raise err from exc

    def full(self, what, state, why) -> str:
        ckpt = (
            "no checkpoint was written yet: start it again with --force"
            if self.last_checkpoint is None
            else f"its last checkpoint (t = {self.last_checkpoint:.6g} s) is intact: "
            "free space and continue with --resume"
        )
        return (
            f"the disk holding {self.folder} is full ({why} to write its {what}) at step "
            f"{state.step}, t = {state.t:.6g} s; {ckpt}"
        )

    def reserve_bytes(self) -> int:
        """Room kept for the next checkpoint (written beside the last one), the series'
        CSV copy and status.json, so that a run stopped for space closes cleanly."""
        rows = len(self.series.rows["t"]) + 1
        return self.checkpoint_bytes + 24 * rows * len(self.series.units) + 16384

    def snapshot_bytes(self, state) -> int:
        """About what a snapshot takes (measured: 71 bytes a particle)."""
        nodes = sum(len(b.mesh.nodes) for b in self.sim.solids)
        return 80 * len(state.mass) + 60 * nodes + 4096 * (1 + len(self.sim.solids))

    def start_state(self, state):
        sim = self.sim
        resume_t = None
        if self.resume:
            arrays, scalars = read_checkpoint(self.folder / "checkpoint.h5")
            # a scalar a checkpoint lacks (written before it existed) takes its default
            state = type(state)(
                **{k: arrays[k] for k in state.ARRAYS},
                **{k: scalars[k].item() for k in state.SCALARS if k in scalars},
            )
            sim.restore(arrays, scalars, state.t)
            self.next_series, self.next_snap, self.next_ckpt = (
                float(scalars["next_series"]),
                float(scalars["next_snap"]),
                float(scalars["next_ckpt"]),
            )
            resume_t = state.t
            self.t_start = self.last_checkpoint = state.t
        path = None if self.folder is None else self.folder / "series.h5"
        self.series = Series(sim.series_columns(), path, resume_until=resume_t)
        if self.folder is not None:
            ckpt = self.folder / "checkpoint.h5"
            self.checkpoint_bytes = (
                ckpt.stat().st_size
                if self.resume
                else 8192
                + sum(getattr(state, k).nbytes for k in state.ARRAYS)
                + sum(a.nbytes for a in sim.checkpoint_arrays().values())
            )
        if self.folder is not None and self.snap_dt > 0:
            self.snapshots = Snapshots(self.folder / "snapshots")
            self.solid_snapshots = [
                Snapshots(self.folder / "snapshots", f"solid_{b.name}") for b in sim.solids
            ]
        if self.folder is not None:
            write_status(self.folder, state="running", t=state.t, step=state.step)
        # the next step after a checkpoint re-measures at the checkpoint time: drop that row
        if (
            resume_t is not None
            and self.series.rows["t"]
            and self.series.rows["t"][-1] >= resume_t - EPS
        ):
            for c in self.series.rows:
                self.series.rows[c].pop()
        return state

    @staticmethod
    def _due(t, nxt, final):
        return t >= nxt - EPS or final

    @staticmethod
    def _advance(t, nxt, dt):
        return nxt + dt * max(1, math.floor((t - nxt + EPS) / dt) + 1)

    def next_event(self, end_time):
        """The next time a series row, snapshot or the end is due."""
        nxt = min(self.next_series, end_time)
        if self.snapshots is not None:
            nxt = min(nxt, self.next_snap)
        return nxt

    def measures_at(self, t, final) -> bool:
        """Whether this step's field is measured (a series row or a snapshot is due) or
        its state was just checkpointed (a resumed run starts from it): then the rates
        come from the present field (dual time stepping's advection step)."""
        due = self._due(t, self.next_series, final) or self.checkpointed
        if self.snapshots is not None:
            due = due or self._due(t, self.next_snap, final)
        self.checkpointed = False
        return due

    def at_step(self, state, kin, fld, vel_n, rho_n, final):
        t = state.t
        if self._due(t, self.next_series, final):
            row = self.sim.measure(state, kin, fld, vel_n, rho_n)
            with self.writing("series", state):
                self.series.append(row)
                self.report_progress(state)
            self.sim.row_written()
            self.next_series = self._advance(t, self.next_series, self.series_dt)
        if self.snapshots is not None and self._due(t, self.next_snap, final):
            with self.writing("snapshot", state, self.snapshot_bytes(state)):
                self.write_snapshot(state, vel_n, rho_n)
            self.next_snap = self._advance(t, self.next_snap, self.snap_dt)

    def write_snapshot(self, state, vel_n, rho_n):
        """The solids' and the particles' snapshot at the state's time."""
        t = state.t
        particles, solids = self.sim.snapshot(state, vel_n, rho_n)
        for (points, fields, cells), snaps in zip(solids, self.solid_snapshots, strict=True):
            snaps.write(t, points, fields, cells=cells)
        if particles is not None:
            self.snapshots.write(t, *particles)

    def report_progress(self, state, every=PROGRESS_EVERY):
        """status.json's simulated time, at most every `every` wall seconds, for a
        sweep's progress table (with the wall time this process has run, for an ETA)."""
        now = time.perf_counter()
        if self.folder is None or now - self.last_progress < every:
            return
        self.last_progress = now
        write_status(
            self.folder,
            state="running",
            t=state.t,
            step=state.step,
            end_time=self.sim.case.end_time,
            t_start=self.t_start,
            wall_s=now - self.wall_start,
        )

    def after_step(self, state):
        faults.hit("step")
        if self.folder is None or self.ckpt_dt <= 0 or state.t < self.next_ckpt - EPS:
            return
        self.next_ckpt = self._advance(state.t, self.next_ckpt, self.ckpt_dt)
        with self.writing("checkpoint", state, self.checkpoint_bytes):
            self.checkpoint(state)
        self.checkpointed = True
        self.last_checkpoint = state.t
        self.checkpoint_bytes = (self.folder / "checkpoint.h5").stat().st_size

    def checkpoint(self, state):
        scalars = {k: getattr(state, k) for k in state.SCALARS}
        scalars |= self.sim.checkpoint_scalars()
        scalars |= {
            "next_series": self.next_series,
            "next_snap": self.next_snap,
            "next_ckpt": self.next_ckpt,
        }
        arrays = {k: getattr(state, k) for k in state.ARRAYS} | self.sim.checkpoint_arrays()
        write_checkpoint(self.folder / "checkpoint.h5", arrays, scalars)
        write_status(self.folder, state="running", t=state.t, step=state.step)

    def close(self, stop: BaseException | None = None, state=None, info=None):
        """Close the series (and write its CSV copy) and say in status.json how the run
        ended: finished (with `info`, Simulation.run_info: where the time went), or
        stopped by `stop` in `state` (see `stop_status`). On a full disk what cannot be
        written is left; the files written before stay whole."""
        try:
            if self.series is not None:
                self.series.close()
        except (OSError, RuntimeError) as exc:
            if stop is None or not out_of_space(exc):
                raise
        if self.folder is None:
            return
        if stop is None:
            last = self.series.rows["t"][-1] if self.series and self.series.rows["t"] else 0.0
            write_status(self.folder, state="finished", t=last, **(info or {}))
            return
        try:
            write_status(self.folder, state="failed", **stop_status(stop, state))
        except OSError as exc:
            if not out_of_space(exc):
                raise


def stop_status(stop: BaseException, state) -> dict:
    """status.json's account of a stop: `reason` in one word, the message, the simulated
    time and step, and where (particle and position) when a particle or node is at fault.

    reason: what the error names (an instability's kind, disk_full), out_of_memory,
    interrupted (Ctrl-C), terminated (SIGTERM), or error (anything else, with its type)."""
    reason = getattr(stop, "reason", None)
    if reason is None:
        reason = {
            MemoryError: "out_of_memory",
            KeyboardInterrupt: "interrupted",
        }.get(type(stop), "terminated" if isinstance(stop, SystemExit) else "error")
    message = str(stop) or type(stop).__name__
    if reason == "error":
        message = f"{type(stop).__name__}: {message}"
    status = {
        "reason": reason,
        "message": message,
        "t": float(getattr(stop, "time", state.t)),
        "step": int(getattr(stop, "step", state.step)),
    }
    if getattr(stop, "particle", -1) >= 0:
        status["particle"] = int(stop.particle)
    position = getattr(stop, "position", None)
    if position is not None and all(math.isfinite(c) for c in position):
        status["where"] = [float(c) for c in position]
    return status
