"""`sphfem sweep`: the product of settings, one folder and one table row each, resume."""

import csv
import json
import sys
import time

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
    bad = runner.invoke(app, ["sweep", str(case_file), "--vary", "resolution.spacing=0.01,-1",
                              "--out", str(tmp_path / "bad")])  # fmt: skip
    assert bad.exit_code == 2 and "resolution.spacing" in bad.output
    assert not (tmp_path / "bad").exists()


def test_a_killed_sweep_resumes_to_the_uninterrupted_series(tmp_path):
    """A sweep's run killed mid-way (SIGKILL, no chance to clean up) after its first
    checkpoint: run again, the sweep continues it from that checkpoint, and its series
    equals, row for row and bit for bit, that of the same run left alone."""
    case = TANK | {"end_time": 0.3, "output": {"series_interval": 0.01, "checkpoint_interval": 0.1}}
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
