"""What a run writes and when: series rows, snapshots, checkpoints, status."""

import math
import time
from pathlib import Path

from sphfem.fluid.eos import tait_pressure
from sphfem.output.checkpoint import read_checkpoint, write_checkpoint
from sphfem.output.rundir import prepare, write_status
from sphfem.output.series import Series
from sphfem.output.vtk import Snapshots

EPS = 1e-12
PROGRESS_EVERY = 2.0  # s of wall time between progress writes to status.json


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
            sim.energy0 = float(scalars["energy0"])
            for body in sim.solids:
                body.restore(arrays, state.t)
            self.next_series, self.next_snap, self.next_ckpt = (
                float(scalars["next_series"]),
                float(scalars["next_snap"]),
                float(scalars["next_ckpt"]),
            )
            resume_t = state.t
            self.t_start = state.t
        path = None if self.folder is None else self.folder / "series.h5"
        self.series = Series(sim.series_columns(), path, resume_until=resume_t)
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

    def at_step(self, state, kin, fld, vel_n, rho_n, final):
        t = state.t
        if self._due(t, self.next_series, final):
            self.series.append(self.sim.measure(state, kin, fld, vel_n, rho_n))
            self.next_series = self._advance(t, self.next_series, self.series_dt)
            self.report_progress(state)
        if self.snapshots is not None and self._due(t, self.next_snap, final):
            for body, snaps in zip(self.sim.solids, self.solid_snapshots, strict=True):
                snaps.write(
                    t,
                    body.positions(),
                    {"displacement": body.displacement()},
                    cells=("quad", body.mesh.elements),
                )
            self.next_snap = self._advance(t, self.next_snap, self.snap_dt)
            if self.sim.scheme is None:
                return
            p = self.sim.scheme.p
            self.snapshots.write(
                t,
                state.pos,
                {
                    "velocity": vel_n,
                    "density": rho_n,
                    "pressure": tait_pressure(rho_n, p.rho0, p.c0),
                    "id": state.ids,
                },
            )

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
        if self.folder is None or self.ckpt_dt <= 0 or state.t < self.next_ckpt - EPS:
            return
        self.next_ckpt = self._advance(state.t, self.next_ckpt, self.ckpt_dt)
        self.checkpoint(state)

    def checkpoint(self, state):
        scalars = {k: getattr(state, k) for k in state.SCALARS}
        scalars |= {
            "energy0": self.sim.energy0 if self.sim.energy0 is not None else 0.0,
            "next_series": self.next_series,
            "next_snap": self.next_snap,
            "next_ckpt": self.next_ckpt,
        }
        arrays = {k: getattr(state, k) for k in state.ARRAYS}
        for body in self.sim.solids:
            arrays |= body.arrays()
        write_checkpoint(self.folder / "checkpoint.h5", arrays, scalars)
        write_status(self.folder, state="running", t=state.t, step=state.step)

    def close(self, failed: str | None = None):
        if self.series is not None:
            self.series.close()
        if self.folder is None:
            return
        last = self.series.rows["t"][-1] if self.series and self.series.rows["t"] else 0.0
        if failed:
            write_status(self.folder, state="failed", message=failed, t=last)
        else:
            write_status(self.folder, state="finished", t=last)
