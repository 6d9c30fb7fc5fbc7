"""`sphfem study`: the paper's tank for two moduli at the coarse preset, for a short time,
through the command line, on the local process pool and on a local Dask cluster."""

import csv
import json

import pytest
from typer.testing import CliRunner

from sphfem.cli import app
from sphfem.output.series import read_series

MODULI = "1e9,2e6"
SHORT = ["--preset", "coarse", "--moduli", MODULI, "--end", "0.15", "--quiet"]


def rows_of(folder):
    with open(folder / "runs" / "sweep.csv", encoding="utf-8") as fh:
        return {r["run"]: r for r in csv.DictReader(fh)}


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "local"
    res = CliRunner().invoke(app, ["study", "--out", str(out), "--workers", "2", *SHORT])
    assert res.exit_code == 0, res.output
    return out


def test_the_coarse_study_runs_each_modulus(local):
    rows = rows_of(local)
    assert list(rows) == ["E1e+09", "E2e+06"]
    assert all(r["state"] == "finished" and float(r["t_end"]) == 0.15 for r in rows.values())
    for name, young in (("E1e+09", 1e9), ("E2e+06", 2e6)):
        case = (local / "runs" / name / "case.toml").read_text()
        assert f"young = {young}" in case and "spacing = 0.003" in case
        assert json.loads((local / "runs" / name / "summary.json").read_text())["state"] == (
            "finished"
        )
    tips = {n: float(r["max_abs_baffle_ux_tip_mm"]) for n, r in rows.items()}
    assert tips["E2e+06"] > 10 * tips["E1e+09"]  # the soft baffle moves with the water
    series = read_series(local / "runs" / "E2e+06")
    assert sum(c.startswith("eta_profile_") for c in series) == 61  # the surface's profile


def test_the_study_writes_its_summary_figures_and_report_and_remakes_them(local):
    with open(local / "summary.csv", encoding="utf-8") as fh:
        summary = list(csv.DictReader(fh))
    assert [float(r["young"]) for r in summary] == [1e9, 2e6]
    assert all(r["finished"] == "True" and float(r["spacing"]) == 0.003 for r in summary)
    assert float(summary[1]["max_tip_mm"]) > float(summary[0]["max_tip_mm"])
    assert all(0.0 <= float(r["phase_deg"]) < 360.0 for r in summary)
    figures = {p.name for p in (local / "figures").iterdir()}
    for name in ("fig2_ground_motion", "fig3_tip_displacement", "fig4_max_tip",
                 "fig5_normalised", "fig6_free_surface", "snapshots"):  # fmt: skip
        assert {f"{name}.png", f"{name}.pdf"} <= figures, name
    assert "animation_E2e+06.gif" in figures
    report = (local / "report.md").read_text()
    assert "| 27 mm at E = 0.01 GPa | not run |" in report  # not among the two moduli
    assert "| E ≥ 1 GPa: tip below 1 mm | up to " in report
    assert "figures/fig4_max_tip.png" in report
    stamps = {p: p.stat().st_mtime_ns for p in (local / "runs").glob("*/series.h5")}
    (local / "report.md").unlink()
    res = CliRunner().invoke(app, ["report", str(local)])  # from the runs, not rerunning them
    assert res.exit_code == 0, res.output
    assert (local / "report.md").read_text() == report
    assert {p: p.stat().st_mtime_ns for p in (local / "runs").glob("*/series.h5")} == stamps


def test_the_study_on_a_dask_cluster_gives_the_same_runs(local, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        out = tmp_path / "dask"
        res = CliRunner().invoke(
            app, ["study", "--out", str(out), "--scheduler", cluster.scheduler_address, *SHORT]
        )
        assert res.exit_code == 0, res.output
    assert list(rows_of(out)) == ["E1e+09", "E2e+06"]
    for name in ("E1e+09", "E2e+06"):  # deterministic: the same bits as the local pool's
        a = (local / "runs" / name / "series.csv").read_text()
        assert (out / "runs" / name / "series.csv").read_text() == a
