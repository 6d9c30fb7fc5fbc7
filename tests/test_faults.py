"""Runs that survive the faults that happen: SIGKILL at any point of a step or a write,
a full disk, running out of memory, Ctrl-C and SIGTERM. Each fault is caused (the
SPHFEM_FAULT hook, sphfem/output/faults.py, or a real signal or a real small disk) and
the run resumed; the reference is the same run left alone, bit for bit."""

import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomli_w
from typer.testing import CliRunner

from sphfem import Simulation, SimulationUnstable, load_case
from sphfem.cli import app
from sphfem.output import faults
from sphfem.output.rundir import read_status
from sphfem.output.runner import DiskFull
from sphfem.output.series import read_series
from tests.conftest import tank_case

EXAMPLES = Path(__file__).parent.parent / "examples"

# the swaying tank at dx = 1 cm (300 particles), 0.35 s: checkpoints at 0.1, 0.2, 0.3
TANK = {
    "name": "tiny",
    "end_time": 0.35,
    "tank": {"length": 0.3, "height": 0.2},
    "fluid": {"blocks": [{"x": [0.0, 0.3], "y": [0.0, 0.1]}]},
    "resolution": {"spacing": 0.01},
    "motion": {"x": {"type": "harmonic", "amplitude": 0.01, "frequency": 2.4}},
    "probes": {"pressure": {"bottom": [0.15, 0.0]}, "surface": {"left": 0.0}},
    "output": {"series_interval": 0.01, "snapshot_interval": 0.05, "checkpoint_interval": 0.1},
}


def baffle_tank() -> dict:
    """The paper's tank with its baffle at dx = 5 mm, 0.08 s, checkpoints every 0.02 s."""
    d = tomllib.loads((EXAMPLES / "headline_baffle.toml").read_text())
    d |= {"end_time": 0.08, "output": {"series_interval": 0.005, "snapshot_interval": 0.02,
                                       "checkpoint_interval": 0.02}}  # fmt: skip
    d["resolution"]["spacing"] = 0.005
    return d


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    """Each case as a file, with the series and step count of its run left alone."""
    root = tmp_path_factory.mktemp("whole")
    out = {}
    for name, data in (("tank", TANK), ("baffle", baffle_tank())):
        f = root / f"{name}.toml"
        f.write_text(tomli_w.dumps(data), encoding="utf-8")
        result = Simulation(load_case(f)).run(out=root / name)
        out[name] = (f, result.series, result.state.step)
    return out


def run_cli(case_file, out, *extra, env=None):
    """`sphfem run` in its own process (so that it can be killed); its return code."""
    cmd = [sys.executable, "-m", "sphfem.cli", "run", str(case_file), "--out", str(out)]
    cmd += ["--quiet", *extra]
    env = os.environ | (env or {})
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)


def resume_and_compare(case_file, out, whole):
    res = CliRunner().invoke(app, ["run", str(case_file), "--out", str(out), "--resume",
                                   "--quiet"])  # fmt: skip
    assert res.exit_code == 0, res.output
    resumed = read_series(out)
    assert resumed.keys() == whole.keys()
    for k in whole:
        assert np.array_equal(resumed[k], whole[k]), k


def kill_point(case, point, steps):
    """SPHFEM_FAULT for a kill past the second checkpoint (the first one of a run killed
    while writing it would leave none to resume from)."""
    n = {
        "tank": {"step": int(0.7 * steps), "series": 24, "snapshot": 6, "checkpoint": 3},
        # the baffle writes a fluid and a solid snapshot each time
        "baffle": {"step": int(0.7 * steps), "series": 11, "snapshot": 7, "checkpoint": 3},
    }[case][point]
    return f"kill@{point}:{n}"


@pytest.mark.parametrize(
    "case, point",
    [("tank", p) for p in faults.POINTS] + [("baffle", "step"), ("baffle", "checkpoint")],
)
def test_a_run_killed_at_any_point_resumes_bit_for_bit(cases, tmp_path, case, point):
    """SIGKILL during a step, half-way through a series row, between a snapshot and its
    index, half-way through a checkpoint: the process is gone, status.json reads
    killed, the series up to the kill reads without repair, and --resume ends with the
    series of the run left alone, bit for bit (the swaying tank and the baffle tank)."""
    case_file, whole, steps = cases[case]
    out = tmp_path / "cut"
    res = run_cli(case_file, out, env={faults.ENV: kill_point(case, point, steps)})
    assert res.returncode == -signal.SIGKILL, res.stderr
    status = read_status(out)
    assert status["state"] == "killed" and status["step"] > 0
    kept = read_series(out)
    n = len(kept["t"])
    assert 0 < n < len(whole["t"])
    for k in whole:  # what it had measured, as the run left alone measured it
        assert np.array_equal(kept[k], whole[k][:n]), k
    if point == "checkpoint":  # killed while writing its third: the second is whole
        with h5py.File(out / "checkpoint.h5", "r") as f:
            t_ckpt = f.attrs["t"]
        assert abs(t_ckpt - 2 * tomllib.loads(case_file.read_text())["output"][
            "checkpoint_interval"]) < 1e-3  # fmt: skip
    resume_and_compare(case_file, out, whole)


def test_a_run_killed_in_its_first_checkpoint_says_to_start_again(cases, tmp_path):
    case_file, _, _ = cases["tank"]
    out = tmp_path / "cut"
    assert run_cli(case_file, out, env={faults.ENV: "kill@checkpoint:1"}).returncode == -9
    res = CliRunner().invoke(app, ["run", str(case_file), "--out", str(out), "--resume"])
    said = " ".join(res.output.split())
    assert res.exit_code == 2 and "no checkpoint to resume from" in said and "--force" in said


@pytest.fixture
def fault(monkeypatch):
    """Plan a fault in this process: fault("enospc@checkpoint:3")."""

    def plan(text):
        monkeypatch.setenv(faults.ENV, text)
        faults.reset()

    yield plan
    monkeypatch.delenv(faults.ENV, raising=False)
    faults.reset()


@pytest.mark.parametrize("point", ["series", "snapshot", "checkpoint"])
def test_a_full_disk_stops_the_run_saying_where_and_it_resumes(cases, tmp_path, fault, point):
    """The disk fills while the run writes its series, a snapshot or its third
    checkpoint: the run stops with DiskFull naming the folder and the last checkpoint,
    status.json says disk_full with the time and step, the checkpoint before is whole
    (and no half-written one is left), and once there is space --resume ends with the
    uninterrupted series."""
    case_file, whole, _ = cases["tank"]
    out = tmp_path / "full"
    fault(f"enospc@{point}:" + {"series": "27", "snapshot": "6", "checkpoint": "3"}[point])
    with pytest.raises(DiskFull) as err:
        Simulation(load_case(case_file)).run(out=out)
    assert str(out) in str(err.value) and "No space left on device" in str(err.value)
    assert "last checkpoint (t = 0.2" in str(err.value) and "--resume" in str(err.value)
    status = read_status(out)
    assert status["state"] == "failed" and status["reason"] == "disk_full"
    assert 0.2 <= status["t"] < 0.301 and status["step"] > 0
    with h5py.File(out / "checkpoint.h5", "r") as f:
        assert abs(f.attrs["t"] - 0.2) < 1e-3
    assert not (out / "checkpoint.tmp").exists()
    fault("")
    resume_and_compare(case_file, out, whole)


def can_mount_tmpfs(path) -> bool:
    path.mkdir(exist_ok=True)
    ok = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(path)],
                        capture_output=True).returncode == 0  # fmt: skip
    if ok:
        subprocess.run(["umount", str(path)], check=True)
    return ok


def test_a_real_full_disk(cases, tmp_path):
    """The same on a real disk: a 420 kB tmpfs (where this machine lets the tests mount
    one) fills with the tank's snapshots; the run stops saying so; the disk grown to 8 MB,
    --resume ends with the uninterrupted series."""
    disk = tmp_path / "disk"
    if not can_mount_tmpfs(disk):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    case_file, whole, _ = cases["tank"]
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=420k", "tmpfs", str(disk)], check=True)
    try:
        out = disk / "run"
        res = run_cli(case_file, out)
        assert res.returncode == 4, res.stderr
        assert "is full" in res.stderr and str(out) in res.stderr.replace("\n", "")
        status = read_status(out)
        assert status["reason"] in ("disk_full", None) or status["state"] == "killed"
        t_ckpt = h5py.File(out / "checkpoint.h5", "r").attrs["t"]
        assert t_ckpt >= 0.1 - 1e-9
        subprocess.run(["mount", "-o", "remount,size=8m", str(disk)], check=True)
        resume_and_compare(case_file, out, whole)
    finally:
        subprocess.run(["umount", "-l", str(disk)])


def test_every_stop_leaves_its_reason_time_step_and_place(cases, tmp_path, fault):
    """Out of memory, Ctrl-C, SIGTERM, water over the rim, a particle through the
    baffle: status.json names the reason, the time, the step and, where a particle is at
    fault, which one and where; each run's files up to then stay readable."""
    case_file, whole, steps = cases["tank"]
    stops = {}
    fault(f"memory@step:{steps // 2}")
    with pytest.raises(MemoryError):
        Simulation(load_case(case_file)).run(out=tmp_path / "memory")
    stops["memory"] = read_status(tmp_path / "memory")
    assert stops["memory"]["step"] == steps // 2
    fault("")

    def ctrl_c(state):
        if state.t > 0.15:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        Simulation(load_case(case_file)).run(out=tmp_path / "ctrl_c", progress=ctrl_c)
    stops["ctrl_c"] = read_status(tmp_path / "ctrl_c")
    assert 0.15 < stops["ctrl_c"]["t"] < 0.16

    # SIGTERM (a cluster's preemption) once the first checkpoint is written
    out = tmp_path / "sigterm"
    cmd = [sys.executable, "-m", "sphfem.cli", "run", str(case_file), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE)
    while not (out / "checkpoint.h5").exists() and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 128 + signal.SIGTERM
    stops["sigterm"] = read_status(out)

    # heaved down at 3 g, the water rises over the open rim (test_run_outputs' spill)
    heave = {"y": {"type": "harmonic", "amplitude": 0.05, "frequency": 4.0}}
    spill = tank_case(end_time=1.0, tank={"height": 0.12}, motion=heave,
                      probes={"pressure": {"bottom": [0.15, 0.0]}})  # fmt: skip
    with pytest.raises(SimulationUnstable) as spilled:
        Simulation(spill).run(out=tmp_path / "spill")
    stops["spill"] = read_status(tmp_path / "spill")
    assert stops["spill"]["particle"] == spilled.value.particle
    assert stops["spill"]["where"][1] > 0.12
    assert stops["spill"]["t"] == spilled.value.time

    reasons = {k: v["reason"] for k, v in stops.items()}
    assert reasons == {"memory": "out_of_memory", "ctrl_c": "interrupted",
                       "sigterm": "terminated", "spill": "spill"}  # fmt: skip
    for name, status in stops.items():
        assert status["state"] == "failed" and status["message"], name
        assert status["step"] > 0 and status["t"] > 0, name
        kept = read_series(tmp_path / name)
        n = len(kept["t"])
        assert n > 0 and kept["t"][-1] <= status["t"] + 1e-12, name
        if name != "spill":  # the same run as the one left alone, until it stopped
            assert np.array_equal(kept["p_bottom"], whole["p_bottom"][:n]), name
    resume_and_compare(case_file, out, whole)  # SIGTERM's run goes on from its checkpoint
