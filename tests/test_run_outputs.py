"""Running a case: outputs, overwrite refusal, instability stop, resume, determinism."""

import json

import h5py
import meshio
import numpy as np
import pytest
import tomli_w
from typer.testing import CliRunner

from sphfem import Simulation, SimulationUnstable, load_case
from sphfem.case import case_from_dict
from sphfem.cli import app
from tests.conftest import killed_when, resumed_after_crash, tank_case

CASE = {
    "name": "tiny",
    "end_time": 0.06,
    "tank": {"length": 0.3, "height": 0.2},
    "fluid": {"blocks": [{"x": [0.0, 0.3], "y": [0.0, 0.1]}]},
    "resolution": {"spacing": 0.01},
    "motion": {"x": {"type": "harmonic", "amplitude": 0.01, "frequency": 2.4}},
    "probes": {"pressure": {"bottom": [0.15, 0.0]}, "surface": {"left": 0.0}},
    "output": {"series_interval": 0.01, "snapshot_interval": 0.02, "checkpoint_interval": 0.02},
}


@pytest.fixture
def case_file(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(tomli_w.dumps(CASE), encoding="utf-8")
    return p


def test_cli_run_writes_series_snapshots_and_resolved_case(case_file, tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(case_file), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    with h5py.File(out / "series.h5") as f:
        t = f["t"][:]
        assert f["p_bottom"].attrs["unit"] == "Pa"
        assert np.allclose(t, np.linspace(0, 0.06, 7), atol=2e-4)  # one row per 10 ms
        # the tank motion column is the harmonic ground motion at the row times
        assert np.allclose(f["x_tank"][:], 0.01 * np.sin(2 * np.pi * 2.4 * t), atol=1e-12)
    header = (out / "series.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],dt [s]")
    pvd = (out / "snapshots" / "fluid.pvd").read_text()
    assert pvd.count("<DataSet") == 4  # t = 0, 0.02, 0.04, 0.06
    mesh = meshio.read(out / "snapshots" / "fluid_00003.vtu")
    assert len(mesh.points) == 30 * 10 and "pressure" in mesh.point_data
    resolved = load_case(out / "case.toml")
    assert resolved.sound_speed == pytest.approx(load_case(case_file).sound_speed)
    assert json.loads((out / "status.json").read_text())["state"] == "finished"


@pytest.mark.parametrize("stepping", ["single", "dual"])
def test_a_finished_run_says_where_its_time_went(tmp_path, stepping):
    """status.json's parts of the loop's wall time add up to the run's wall time (the
    first step, which compiles, apart); with dual time stepping, its advection steps are
    counted: one at least at each series row, which measures the field, and fewer than
    the steps."""
    case = case_from_dict(CASE | {"scheme": {"time_stepping": stepping}})
    res = Simulation(case).run(out=tmp_path / "out")
    status = json.loads((tmp_path / "out" / "status.json").read_text())
    parts = status["wall_s_by_part"]
    fluid = ["fluid rates"] if stepping == "single" else [
        "fluid rates, advection steps", "fluid rates, acoustic steps"
    ]  # fmt: skip
    assert {"first step", *fluid, "contact and solids", "outputs", "integration"} <= set(parts)
    assert sum(parts.values()) == pytest.approx(res.wall_time, rel=1e-3)
    assert res.info["wall_s_by_part"] == parts
    # deterministic for its input and thread count: the count it ran with is kept
    import numba

    assert status["threads"] == numba.get_num_threads() >= 1
    rows = len(res.series["t"])
    if stepping == "dual":
        assert rows <= status["advection_steps"] < res.steps
    else:
        assert "advection_steps" not in status


def test_cli_refuses_to_overwrite_a_finished_run(case_file, tmp_path):
    out = tmp_path / "out"
    runner = CliRunner()
    assert runner.invoke(app, ["run", str(case_file), "--out", str(out), "--quiet"]).exit_code == 0
    stamp = (out / "series.h5").stat().st_mtime_ns
    res = runner.invoke(app, ["run", str(case_file), "--out", str(out), "--quiet"])
    assert res.exit_code == 2 and "--force" in res.output
    assert (out / "series.h5").stat().st_mtime_ns == stamp
    res = runner.invoke(app, ["run", str(case_file), "--out", str(out), "--quiet", "--force"])
    assert res.exit_code == 0


def test_cli_reports_bad_case_without_running(tmp_path):
    bad = dict(CASE, resolution={"spacing": -1.0})
    p = tmp_path / "bad.toml"
    p.write_text(tomli_w.dumps(bad), encoding="utf-8")
    res = CliRunner().invoke(app, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "resolution.spacing" in res.output
    assert not (tmp_path / "o").exists()


def test_spill_over_an_open_top_stops_with_when_and_where(tmp_path):
    """Heave the tank down at 3 g: water rises in the tank frame and spills over the open top."""
    case = tank_case(
        end_time=1.0,
        tank={"height": 0.12},
        motion={"y": {"type": "harmonic", "amplitude": 0.05, "frequency": 4.0}},
        output={"series_interval": 0.01},
    )
    with pytest.raises(SimulationUnstable) as exc:
        Simulation(case).run(out=tmp_path / "spill")
    msg = str(exc.value)
    assert "left the tank over the top" in msg and "step" in msg and "t = " in msg
    assert exc.value.position[1] > 0.12
    status = json.loads((tmp_path / "spill" / "status.json").read_text())
    assert status["state"] == "failed"
    with h5py.File(tmp_path / "spill" / "series.h5") as f:  # what was measured is kept
        assert len(f["t"]) > 3 and f["t"][-1] < exc.value.time


def test_spill_removed_keeps_the_mass_counted_and_runs_on(tmp_path):
    """A dam break in a low open tank: the surge runs up the far wall and over its rim.
    With [tank] spill = "remove" the run goes on, and the water in the tank plus the water
    counted out is the water it started with: particles row by row, mass step by step."""
    case = tank_case(
        end_time=0.7,
        tank={"height": 0.11, "spill": "remove"},
        fluid={"blocks": [{"x": [0.0, 0.1], "y": [0.0, 0.1]}]},
        output={"series_interval": 0.01},
    )
    sim = Simulation(case)
    mass0, count0 = float(np.sum(sim.state.mass)), len(sim.state.mass)
    missing = []  # each step's initial mass - (the tank's + the spilled)

    def ledger(state):
        missing.append(mass0 - float(np.sum(state.mass)) - state.spilled_mass)

    res = sim.run(out=tmp_path / "spill", progress=ledger)
    s = res.series
    assert s["t"][-1] == pytest.approx(0.7)
    assert s["spilled"][-1] > 10  # the surge went over the rim
    assert np.all(s["particles"] + s["spilled"] == count0)
    assert np.max(np.abs(missing)) < 1e-12 * mass0
    assert res.state.spilled_mass > 0.0 and np.all(res.state.pos[:, 1] <= 0.11)
    status = json.loads((tmp_path / "spill" / "status.json").read_text())
    assert status["state"] == "finished"


def test_resume_from_checkpoint_reproduces_the_uninterrupted_run(tmp_path):
    case = tank_case(
        end_time=0.08,
        motion=CASE["motion"],
        probes=CASE["probes"],
        output={"series_interval": 0.005, "checkpoint_interval": 0.03},
    )
    full = Simulation(case).run(out=tmp_path / "full").series

    resumed = resumed_after_crash(case, tmp_path / "cut", 0.05)
    assert json.loads((tmp_path / "cut" / "status.json").read_text())["state"] == "finished"
    assert resumed.keys() == full.keys()
    for k in full:
        assert np.array_equal(resumed[k], full[k]), k


def test_runs_are_deterministic():
    case = tank_case(end_time=0.05, motion=CASE["motion"], probes=CASE["probes"])
    a = Simulation(case).run()
    b = Simulation(case).run()
    assert np.array_equal(a.state.pos, b.state.pos)
    assert all(np.array_equal(a.series[k], b.series[k]) for k in a.series)


def test_series_can_be_read_while_the_run_goes_on(tmp_path):
    case = tank_case(end_time=0.03, output={"series_interval": 0.005})
    seen = []

    def peek(state):
        if state.step % 20 == 0 and state.step > 0:
            with h5py.File(tmp_path / "live" / "series.h5", "r", swmr=True) as f:
                seen.append((state.t, f["t"][-1]))

    Simulation(case).run(out=tmp_path / "live", progress=peek)
    assert seen and all(0 <= t - last <= 0.005 + 1e-9 for t, last in seen)


def test_the_series_csv_reads_back_as_the_hdf5_series(tmp_path):
    """A run folder whose HDF5 series is not kept (a committed run) reads from its CSV
    copy: the same columns and, through repr, the same bits."""
    from sphfem.output.series import read_series

    Simulation(tank_case(end_time=0.03, output={"series_interval": 0.01})).run(out=tmp_path / "r")
    with h5py.File(tmp_path / "r" / "series.h5", "r") as f:
        h5 = {c: f[c][:] for c in f}
    (tmp_path / "r" / "series.h5").unlink()
    csv_ = read_series(tmp_path / "r")
    assert sorted(csv_) == sorted(h5) and len(h5["t"]) == 4
    for c in h5:
        assert np.array_equal(csv_[c], h5[c]), c


def test_a_newer_series_csv_is_not_shadowed_by_an_older_hdf5_file(tmp_path):
    """A run's CSV copied into the folder of an older run (its series.h5 left there, as
    the study's committed runs are refreshed) reads as the new run, not the old; while a
    run writes, its HDF5 file is the newer and is read."""
    import os
    import shutil

    from sphfem.output.series import read_series

    old, new = tmp_path / "old", tmp_path / "new"
    Simulation(tank_case(end_time=0.02, output={"series_interval": 0.01})).run(out=old)
    motion = {"x": {"type": "harmonic", "amplitude": 0.01, "frequency": 1.0}}
    Simulation(tank_case(end_time=0.02, output={"series_interval": 0.01}, motion=motion)).run(
        out=new
    )
    shutil.copy(new / "series.csv", old / "series.csv")
    h5_time = (old / "series.h5").stat().st_mtime
    os.utime(old / "series.csv", (h5_time + 10, h5_time + 10))
    got = read_series(old)
    assert np.abs(got["x_tank"]).max() > 0  # the swaying run's, not the resting one's
    os.utime(old / "series.csv", (h5_time - 10, h5_time - 10))
    assert np.abs(read_series(old)["x_tank"]).max() == 0  # the HDF5 file is the newer


def test_a_run_killed_outright_reads_as_killed_and_resumes_bit_for_bit(case_file, tmp_path):
    """SIGKILL a run after its first checkpoint: its status reads "killed" (its process is
    gone), its series up to the kill reads without repair, and --resume ends with the
    series of the run left alone, bit for bit."""
    import sys

    from sphfem.output.rundir import read_status
    from sphfem.output.series import read_series

    long = tmp_path / "long.toml"
    long.write_text(tomli_w.dumps(CASE | {"end_time": 0.5, "output": {
        "series_interval": 0.01, "checkpoint_interval": 0.1}}), encoding="utf-8")  # fmt: skip
    whole = Simulation(load_case(long)).run(out=tmp_path / "whole").series
    out = tmp_path / "cut"
    cmd = [sys.executable, "-m", "sphfem.cli", "run", str(long), "--out", str(out), "--quiet"]
    killed_when(cmd, lambda: (out / "checkpoint.h5").exists())
    assert read_status(out)["state"] == "killed"
    kept = read_series(out)  # readable as it was left
    # the rows up to the first checkpoint (its own row is measured just after it is written)
    assert 0.09 - 1e-9 <= kept["t"][-1] < 0.5
    res = CliRunner().invoke(app, ["run", str(long), "--out", str(out), "--resume", "--quiet"])
    assert res.exit_code == 0, res.output
    resumed = read_series(out)
    for k in whole:
        assert np.array_equal(resumed[k], whole[k]), k


def test_every_status_names_the_code_that_wrote_it(tmp_path):
    """status.json says which sphfem made the run: its version, and in a git checkout
    the commit (with "+changes" when the source differs from it), the same string
    `code_version` gives; a run's numbers can then be traced to their code."""
    import subprocess
    from pathlib import Path

    import sphfem
    from sphfem.output.rundir import code_version, read_status, write_status

    write_status(tmp_path, state="finished", t=1.0)
    code = read_status(tmp_path)["code"]
    assert code == code_version() and code.startswith(sphfem.__version__)
    src = Path(sphfem.__file__).resolve().parent
    head = subprocess.run(
        ["git", "-C", str(src), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True
    )
    if head.returncode == 0:  # a checkout (not an installed wheel): its commit is named
        assert f"({head.stdout.strip()}" in code
