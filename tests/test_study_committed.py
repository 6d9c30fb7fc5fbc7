"""The committed study (docs/study) against its committed series: every number of
members.csv and summary.csv recomputed from the runs' series.csv, the three headline
measures by a few lines of NumPy written from the report's definitions alone, the rest by
sphfem.study.report as `sphfem report` makes them."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from sphfem.study.report import ENSEMBLE_MEASURES, RUN_COLUMNS, load_run, summary_row

STUDY = Path(__file__).resolve().parents[1] / "docs" / "study"
F = 2.4  # Hz, the paper's forcing


def read_csv(path):
    with open(path, encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


MEMBERS = read_csv(STUDY / "members.csv")
SUMMARY = read_csv(STUDY / "summary.csv")


def number(text):
    """A cell of the table as a number (a bool as 1 or 0)."""
    return {"True": 1.0, "False": 0.0}[text] if text in ("True", "False") else float(text)


def headline(t, ux):
    """The largest |ux|; the largest in t < 2 T; the median over the cycles
    [k T, (k + 1) T), k = n - 6 ... n - 1 (n whole cycles in the series, the last one's
    end sample its own; from k = 0 in a run stopped before six), of each cycle's largest
    |ux|. In mm."""
    a = np.abs(ux)
    n = int(np.floor(t[-1] * F + 1e-6))
    peaks = []
    for k in range(max(n - 6, 0), n):
        inside = (t >= k / F - 1e-9) & (t < (k + 1) / F - 1e-9)
        if k == n - 1:
            inside |= np.isclose(t, t[-1])
        peaks.append(a[inside].max())
    steady = 1e3 * float(np.median(peaks)) if peaks else math.nan  # none: stopped early
    return 1e3 * a.max(), 1e3 * a[t < 2 / F - 1e-9].max(), steady


def test_the_committed_study_has_its_ensembles():
    """The nine moduli at dx = 3 mm, five members each or more; the 1.5 mm rows; each
    member's folder holds its series. (Not all finished: at E = 1e6 and 2e6 Pa, dx = 3 mm,
    some stop, solid_unresolved or a particle inside the baffle; the report says so.)"""
    at = {}
    for r in SUMMARY:
        at.setdefault(float(r["spacing"]), {})[float(r["young"])] = int(r["members"])
    assert len(at.get(0.0015, {})) == 9
    assert len(at.get(0.003, {})) == 9 and min(at[0.003].values()) >= 5
    assert len(MEMBERS) == sum(sum(v.values()) for v in at.values())
    assert all((STUDY / "runs" / r["run"] / "series.csv").exists() for r in MEMBERS)


@pytest.mark.parametrize("row", MEMBERS, ids=[r["run"] for r in MEMBERS])
def test_each_runs_measures_are_its_series(row):
    run = load_run(STUDY / "runs" / row["run"])
    t, ux = run.series["t"], run.series["baffle_ux_tip"]
    largest, startup, steady = headline(t, ux)
    assert float(row["max_tip_mm"]) == pytest.approx(largest, rel=1e-12)
    assert float(row["startup_tip_mm"]) == pytest.approx(startup, rel=1e-12)
    assert float(row["steady_tip_mm"]) == pytest.approx(steady, rel=1e-12, nan_ok=True)
    again = summary_row(run)
    for c in RUN_COLUMNS:
        if c == "run":
            continue
        want = again[c]
        got = number(row[c])
        if isinstance(want, float) and math.isnan(want):
            assert math.isnan(got), c
        else:
            assert got == pytest.approx(float(want), rel=1e-12, abs=1e-12), c


def test_each_ensembles_row_is_its_members_mean_and_range():
    members = {}
    for r in MEMBERS:
        members.setdefault((float(r["spacing"]), float(r["young"])), []).append(r)
    for s in SUMMARY:
        rows = members[(float(s["spacing"]), float(s["young"]))]
        assert int(s["members"]) == len(rows)
        assert int(s["finished"]) == sum(r["finished"] == "True" for r in rows)
        rows = [r for r in rows if r["finished"] == "True"] or rows  # the finished members
        for c in ENSEMBLE_MEASURES:
            if c.endswith("phase_deg"):
                continue  # angles: on the circle (tested in test_measures.py)
            v = np.array([float(r[c]) for r in rows])
            assert float(s[c]) == pytest.approx(v.mean(), rel=1e-12), c
            assert float(s[f"{c}_lo"]) == v.min() and float(s[f"{c}_hi"]) == v.max(), c
