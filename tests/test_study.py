"""`sphfem study`: the paper's tank for two moduli at the coarse preset, for a short time,
through the command line, on the local process pool and on a local Dask cluster."""

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from sphfem.cli import app
from sphfem.output.series import read_series

MODULI = "1e9,2e6"
A, B = "E1e+09_dx3mm", "E2e+06_dx3mm"  # the runs' folders: dx off the paper's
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
    assert list(rows) == [A, B]
    assert all(r["state"] == "finished" and float(r["t_end"]) == 0.15 for r in rows.values())
    for name, young in ((A, 1e9), (B, 2e6)):
        case = (local / "runs" / name / "case.toml").read_text()
        assert f"young = {young}" in case and "spacing = 0.003" in case
        assert json.loads((local / "runs" / name / "summary.json").read_text())["state"] == (
            "finished"
        )
    tips = {n: float(r["max_abs_baffle_ux_tip_mm"]) for n, r in rows.items()}
    assert tips[B] > 10 * tips[A]  # the soft baffle moves with the water
    series = read_series(local / "runs" / B)
    assert sum(c.startswith("eta_profile_") for c in series) == 61  # the surface's profile


def test_the_study_writes_its_summary_figures_and_report_and_remakes_them(local):
    with open(local / "summary.csv", encoding="utf-8") as fh:
        summary = list(csv.DictReader(fh))
    assert [float(r["young"]) for r in summary] == [1e9, 2e6]
    assert all(r["members"] == "1" and r["finished"] == "1" for r in summary)
    assert all(float(r["spacing"]) == 0.003 for r in summary)
    assert float(summary[1]["max_tip_mm"]) > float(summary[0]["max_tip_mm"])
    # one member: its mean, smallest and largest are its own value
    for c in ("max_tip_mm", "startup_tip_mm", "steady_tip_mm"):
        assert all(r[c] == r[f"{c}_lo"] == r[f"{c}_hi"] for r in summary)
    # 0.15 s is not one whole cycle of 2.4 Hz: the start-up peak is the largest of the run
    assert all(r["startup_tip_mm"] == r["max_tip_mm"] for r in summary)
    assert all(r["steady_tip_mm"] == "nan" for r in summary)
    figures = {p.name for p in (local / "figures").iterdir()}
    for name in ("fig2_ground_motion", "fig3_tip_displacement", "fig4_max_tip",
                 "fig5_normalised", "fig6_free_surface", "snapshots"):  # fmt: skip
        assert {f"{name}.png", f"{name}.pdf"} <= figures, name
    assert "animation_E2e+06.gif" in figures
    report = (local / "report.md").read_text()
    assert "| 27 mm at E = 0.01 GPa | | not run | |" in report  # not among the two moduli
    for measure in ("largest of the run", "start-up peak", "steady amplitude"):
        assert f"| E ≥ 1 GPa: tip below 1 mm | {measure} | up to " in report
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
    assert list(rows_of(out)) == [A, B]
    for name in (A, B):  # deterministic: the same bits as the local pool's
        a = (local / "runs" / name / "series.csv").read_text()
        assert (out / "runs" / name / "series.csv").read_text() == a


def test_the_sensitivity_set_runs_each_change_alone_and_reports_it(tmp_path):
    """`--sensitivity` (no moduli) for a short time: six runs at E = 1e7, each with its one
    change in its case (dx = 2 mm, a lid at 0.2 m, steel, damping, 79 mm of water); the
    shallower water presses on the wall's bottom probe as rho g (depth - 5 mm), against
    the base's, at the start (the lattice's depth: 26 rows of 3 mm); the report has a row
    for each and the resolution's rows."""
    out = tmp_path / "sens"
    res = CliRunner().invoke(app, ["study", "--out", str(out), "--moduli", "", "--sensitivity",
                                   "--end", "0.03", "--workers", "2", "--quiet"])  # fmt: skip
    assert res.exit_code == 0, res.output
    cases = {p.parent.name: p.read_text() for p in (out / "sensitivity").glob("*/case.toml")}
    assert len(cases) == 6 and all("young = 10000000.0" in c for c in cases.values())
    assert "spacing = 0.002" in cases["dx_2mm"] and "spacing = 0.003" in cases["base"]
    assert "lid = true" in cases["lid_0.2m"] and "density = 7850.0" in cases["steel"]
    assert "damping = 4.5" in cases["damping"] and "0.079" in cases["depth_79mm"]
    p0 = {n: read_series(out / "sensitivity" / n)["p_left_wall_bottom"][0]
          for n in ("base", "depth_79mm")}  # fmt: skip
    expected = (0.078 - 0.005) / (0.099 - 0.005)  # the lattices' surfaces, 26 and 33 rows
    assert abs(p0["depth_79mm"] / p0["base"] / expected - 1) < 0.03
    report = (out / "report.md").read_text()
    assert "## What the paper leaves open, and the resolution" in report
    for name in ("dx_2mm", "base", "lid_0.2m", "steel", "damping", "depth_79mm"):
        assert f"| {name} | " in report
    assert "| 3 | " in report and "| 2 | " in report  # the resolution's rows


def test_members_same_seed_same_series_other_seed_other_series(tmp_path):
    """`--members 3` at E = 1e8 for 0.1 s: member 0 the lattice, members 1 and 2 each
    particle moved by up to 1e-6 dx from their seeds; run again into another folder,
    member 1 gives its series bit for bit; the members differ from each other, from the
    first rows on by about the perturbation's size (1e-6 dx is 3 nm), by 0.1 s by about
    2 % of the tip's motion (docs/study/report.md: as a change of thread count)."""
    args = ["--preset", "coarse", "--moduli", "1e8", "--members", "3", "--end", "0.1",
            "--quiet", "--workers", "2"]  # fmt: skip
    res = CliRunner().invoke(app, ["study", "--out", str(tmp_path / "a"), *args])
    assert res.exit_code == 0, res.output
    names = ["E1e+08_dx3mm", "E1e+08_dx3mm_m1", "E1e+08_dx3mm_m2"]
    assert list(rows_of(tmp_path / "a")) == names
    cases = [(tmp_path / "a" / "runs" / n / "case.toml").read_text() for n in names]
    assert "perturbation = 0.0" in cases[0]
    assert "perturbation = 1e-06" in cases[1] and "seed = 1" in cases[1]
    assert "seed = 2" in cases[2]
    again = ["--preset", "coarse", "--moduli", "1e8", "--members", "2", "--end", "0.1", "--quiet"]
    res = CliRunner().invoke(app, ["study", "--out", str(tmp_path / "b"), *again])
    assert res.exit_code == 0, res.output
    tip = {n: read_series(tmp_path / "a" / "runs" / n)["baffle_ux_tip"] for n in names}
    same = read_series(tmp_path / "b" / "runs" / names[1])["baffle_ux_tip"]
    assert np.array_equal(same, tip[names[1]])
    assert not np.array_equal(tip[names[1]], tip[names[2]])
    assert not np.array_equal(tip[names[0]], tip[names[1]])
    scale = np.abs(tip[names[0]]).max()
    assert scale > 1e-4  # the tip moves (0.1 mm and more at E = 1e8 in 0.1 s)
    first = slice(0, 4)  # the rows to t = 0.015 s
    assert np.abs(tip[names[1]] - tip[names[2]])[first].max() < 1e-9 * scale
    with open(tmp_path / "a" / "summary.csv", encoding="utf-8") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["members"] == "3"
    lo, mean, hi = (float(row[f"max_tip_mm{e}"]) for e in ("_lo", "", "_hi"))
    assert lo <= mean <= hi and lo < hi
    assert np.isclose(mean, np.mean([1e3 * np.abs(v).max() for v in tip.values()]))


def test_the_explain_preset_runs_each_factor_as_an_ensemble_beside_the_base(tmp_path):
    """`--preset explain` for two factors at E = 1e9, two members, for 0.03 s: the base
    (the study's case at 3 mm) and each factor in its own folder, its one change in its
    case (water at rest on the ground starts moving in the tank's frame, the base's at
    rest); the report's section has a row for each, and the dissipation figure; an unknown
    factor is refused, naming the allowed ones."""
    out = tmp_path / "ex"
    args = ["study", "--out", str(out), "--preset", "explain", "--factors",
            "start_on_ground,c_30", "--moduli", "1e9", "--members", "2", "--end", "0.03",
            "--workers", "2", "--quiet"]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert list(rows_of(out)) == ["E1e+09_dx3mm", "E1e+09_dx3mm_m1"]
    for name, text in (("start_on_ground", 'water = "at_rest_on_ground"'),
                       ("c_30", "sound_speed = 30.0")):  # fmt: skip
        folder = out / "explain" / name / "runs"
        assert sorted(p.name for p in folder.glob("E*")) == ["E1e+09_dx3mm", "E1e+09_dx3mm_m1"]
        assert text in (folder / "E1e+09_dx3mm_m1" / "case.toml").read_text()
    ground = read_series(out / "explain" / "start_on_ground" / "runs" / "E1e+09_dx3mm")
    base = read_series(out / "runs" / "E1e+09_dx3mm")
    assert ground["kinetic"][0] > 0.0 == base["kinetic"][0]
    report = (out / "report.md").read_text()
    assert "## Why these numbers differ from the paper's" in report
    assert "| base | the study's case at dx = 3 mm | 1e+09 | 2 |" in report
    assert "| start_on_ground |" in report and "| c_30 |" in report
    assert (out / "figures" / "fig7_dissipation.png").exists()
    res = CliRunner().invoke(app, ["study", "--out", str(out), "--preset", "explain",
                                   "--factors", "c_31"])  # fmt: skip
    assert res.exit_code == 2 and "c_31" in res.output and "c_30" in res.output
