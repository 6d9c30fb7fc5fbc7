"""`sphfem sweep`: the product of settings, one folder and one table row each, resume."""

import csv
import json
import sys
import time

import pytest
import tomli_w
from typer.testing import CliRunner

from sphfem.case import CaseError
from sphfem.cli import app
from sphfem.output.rundir import read_status
from sphfem.study.sweep import split_values, variants
from tests.conftest import killed_when

TANK = {
    "name": "sway",
    "end_time": 0.15,
    "tank": {"length": 0.3, "height": 0.2},
    "fluid": {"blocks": [{"x": [0.0, 0.3], "y": [0.0, 0.1]}]},
    "resolution": {"spacing": 0.01},
    "motion": {"x": {"type": "harmonic", "amplitude": 0.005, "frequency": 2.4}},
    "probes": {"surface": {"left": 0.0}},
    "output": {"series_interval": 0.01},
}


def test_vary_items_give_their_product():
    vs = variants(["a.b=1,2", "c=[0.1, 0.2],[0.3, 0.4]"])
    assert [v.settings for v in vs] == [
        ("a.b=1", "c=[0.1, 0.2]"),
        ("a.b=1", "c=[0.3, 0.4]"),
        ("a.b=2", "c=[0.1, 0.2]"),
        ("a.b=2", "c=[0.3, 0.4]"),
    ]
    assert len({v.name for v in vs}) == 4  # one folder each
    assert split_values('"x,y",3') == ['"x,y"', "3"]
    for bad in ("a.b", "a.b=", "a.b=1,,2", "=1,2"):
        try:
            variants([bad])
        except CaseError as exc:
            assert "--vary takes KEY=V1,V2" in str(exc)
        else:
            raise AssertionError(bad)


def test_sweep_runs_each_variant_and_resumes(tmp_path):
    """Two amplitudes of the coarse swaying tank on two worker processes: both finish,
    the table has a row each with its setting, the larger sway moves the water faster
    (linear below resonance: about twice as fast). Run again, the sweep reads both back
    without running (their folders untouched). A bad value is named before any run."""
    case_file = tmp_path / "sway.toml"
    case_file.write_text(tomli_w.dumps(TANK))
    out = tmp_path / "sweep"
    runner = CliRunner()
    args = ["sweep", str(case_file), "--vary", "motion.x.amplitude=0.002,0.004", "--out", str(out)]
    res = runner.invoke(app, [*args, "--workers", "2"])
    assert res.exit_code == 0, res.output
    with open(out / "sweep.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["motion.x.amplitude"] for r in rows] == ["0.002", "0.004"]
    assert all(r["state"] == "finished" for r in rows)
    assert all(abs(float(r["t_end"]) - 0.15) < 1e-9 for r in rows)
    speeds = [float(r["max_speed_m_s"]) for r in rows]
    assert 1.6 < speeds[1] / speeds[0] < 2.4
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/series.h5")}
    assert len(stamps) == 2
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/series.h5")} == stamps
    # a sweep of one of them into the same folder keeps the other's row in the table
    res = runner.invoke(app, [*args[:3], "motion.x.amplitude=0.004", *args[4:]])
    assert res.exit_code == 0, res.output
    with open(out / "sweep.csv", encoding="utf-8") as fh:
        assert [r["motion.x.amplitude"] for r in csv.DictReader(fh)] == ["0.002", "0.004"]
    bad = runner.invoke(app, ["sweep", str(case_file), "--vary", "resolution.spacing=0.01,-1",
                              "--out", str(tmp_path / "bad")])  # fmt: skip
    assert bad.exit_code == 2 and "resolution.spacing" in bad.output
    assert not (tmp_path / "bad").exists()


def test_a_killed_sweep_resumes_to_the_uninterrupted_series(tmp_path):
    """A sweep's run killed mid-way (SIGKILL, no chance to clean up) after its first
    checkpoint: run again, the sweep continues it from that checkpoint, and its series
    equals, row for row and bit for bit, that of the same run left alone."""
    # long enough after the kill (at 0.15 s) for its worker to notice that its sweep is
    # gone (it looks every 0.5 s) before the run could end
    case = TANK | {"end_time": 1.0, "output": {"series_interval": 0.01, "checkpoint_interval": 0.1}}
    case_file = tmp_path / "sway.toml"
    case_file.write_text(tomli_w.dumps(case))
    vary = ["--vary", "motion.x.amplitude=0.004"]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    runner = CliRunner()
    assert runner.invoke(app, ["sweep", str(case_file), *vary, "--out", str(whole)]).exit_code == 0
    cmd = [sys.executable, "-m", "sphfem.cli", "sweep", str(case_file), *vary, "--out", str(cut)]
    run = cut / "motion.x.amplitude-0.004"
    killed_when(
        cmd,
        lambda: (run / "checkpoint.h5").exists() and (read_status(run) or {}).get("t", 0) > 0.15,
    )
    # its worker ends with it (within a poll of half a second), and nothing said it ended
    deadline = time.monotonic() + 10
    while read_status(run)["state"] == "running" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert read_status(run)["state"] == "killed"
    res = runner.invoke(app, ["sweep", str(case_file), *vary, "--out", str(cut)])
    assert res.exit_code == 0, res.output
    assert json.loads((run / "summary.json").read_text())["resumed"] is True
    a = (whole / "motion.x.amplitude-0.004" / "series.csv").read_text()
    b = (run / "series.csv").read_text()
    assert a == b


def kill_worker_of(run, t_after):
    """A thread that SIGKILLs the process running `run` (its status.json names it) once
    the run has a checkpoint and has passed t_after; returns the thread and a list that
    gets the pid it killed."""
    import os
    import signal
    import threading

    killed = []

    def watch():
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            status = read_status(run) or {}
            if (run / "checkpoint.h5").exists() and status.get("t", 0) > t_after:
                if status.get("state") == "running":
                    os.kill(status["pid"], signal.SIGKILL)
                    killed.append(status["pid"])
                return
            time.sleep(0.02)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread, killed


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """Two amplitudes of the swaying tank, 0.3 s with checkpoints every 0.1 s, and their
    series run one after the other, left alone."""
    from sphfem.study.sweep import run_variants

    root = tmp_path_factory.mktemp("lost")
    case = TANK | {"end_time": 0.3, "output": {"series_interval": 0.01, "checkpoint_interval": 0.1}}
    case_file = root / "sway.toml"
    case_file.write_text(tomli_w.dumps(case))
    todo = variants(["motion.x.amplitude=0.004,0.002"])
    run_variants(case_file, todo, root / "whole")
    series = {v.name: (root / "whole" / v.name / "series.csv").read_text() for v in todo}
    return case_file, todo, series


def check_resumed_elsewhere(rows, out, series, victim):
    assert [r["state"] for r in rows] == ["finished", "finished"]
    lost = {r["run"]: r for r in rows}[victim]
    assert lost["resumed"] is True and lost["resumed_from_s"] >= 0.1 - 1e-9
    with open(out / "sweep.csv", encoding="utf-8") as fh:  # the table says so
        assert {r["run"]: r for r in csv.DictReader(fh)}[victim]["resumed"] == "True"
    for name, text in series.items():  # both as if left alone, bit for bit
        assert (out / name / "series.csv").read_text() == text, name


def test_a_sweep_whose_worker_dies_resumes_its_run_in_a_new_one(two_runs, tmp_path):
    """Two runs on two worker processes; one worker is killed (SIGKILL) after its run's
    first checkpoint. The pool it broke is replaced, the run resumes from its checkpoint
    (and the other, whose worker the broken pool ended, from its own or from the start),
    the table counts the lost worker, and both series equal those of the runs left
    alone."""
    from sphfem.study.sweep import run_variants

    case_file, todo, series = two_runs
    out = tmp_path / "sweep"
    victim = todo[0].name
    thread, killed = kill_worker_of(out / victim, 0.15)
    rows = run_variants(case_file, todo, out, workers=2)
    thread.join()
    assert killed, "the run ended before its worker could be killed"
    check_resumed_elsewhere(rows, out, series, victim)
    assert {r["run"]: r for r in rows}[victim]["workers_lost"] == 1


def test_a_dask_sweep_whose_worker_is_lost_resumes_its_run_on_another(two_runs, tmp_path):
    """The same on a Dask cluster of two worker processes: the scheduler gives the lost
    worker's run to another worker, which resumes it from its checkpoint."""
    distributed = pytest.importorskip("distributed")
    from sphfem.study.sweep import run_variants

    case_file, todo, series = two_runs
    out = tmp_path / "dask"
    victim = todo[0].name
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        thread, killed = kill_worker_of(out / victim, 0.15)
        rows = run_variants(case_file, todo, out, scheduler=cluster.scheduler_address)
        thread.join()
    assert killed, "the run ended before its worker could be killed"
    check_resumed_elsewhere(rows, out, series, victim)
