"""`sphfem plot` on a fluid-only and a coupled run: the files, and figures that hold the
series and the snapshot asked for (the figures are caught as they are saved)."""

import tomllib
from pathlib import Path

import matplotlib.figure
import meshio
import numpy as np
import pytest
from typer.testing import CliRunner

from sphfem import Simulation
from sphfem.case import case_from_dict
from sphfem.cli import app
from sphfem.output.series import read_series
from tests.conftest import tank_case

EXAMPLES = Path(__file__).parent.parent / "examples"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("plots")
    fluid = tank_case(end_time=0.06, resolution={"spacing": 0.01},
                      motion={"x": {"type": "harmonic", "amplitude": 0.01, "frequency": 2.4}},
                      probes={"pressure": {"bottom": [0.15, 0.0]}, "surface": {"left": 0.0}},
                      output={"series_interval": 0.005, "snapshot_interval": 0.02})  # fmt: skip
    Simulation(fluid).run(out=root / "fluid")
    d = tomllib.loads((EXAMPLES / "headline_baffle.toml").read_text())
    d |= {"end_time": 0.02, "output": {"series_interval": 0.002, "snapshot_interval": 0.01}}
    d["resolution"]["spacing"] = 0.005
    Simulation(case_from_dict(d)).run(out=root / "coupled")
    return root


@pytest.fixture
def saved(monkeypatch):
    """The figures as they are saved: [(path, figure)]."""
    caught = []
    real = matplotlib.figure.Figure.savefig

    def catch(fig, path, *args, **kwargs):
        caught.append((Path(path), fig))
        return real(fig, path, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", catch)
    return caught


@pytest.mark.parametrize("run, columns", [("fluid", ["p_bottom", "eta_left"]),
                                          ("coupled", ["baffle_ux_tip", "kinetic"])])  # fmt: skip
def test_plot_draws_the_series_asked_for_and_the_last_snapshot(runs, saved, run, columns):
    folder = runs / run
    args = ["plot", str(folder)] + [a for c in columns for a in ("-c", c)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    figures = dict(saved)
    assert set(figures) == {folder / "series.png", folder / "particles.png"}
    assert all(p.stat().st_size > 1000 for p in figures)
    series = read_series(folder)
    axes = [ax for ax in figures[folder / "series.png"].axes]
    assert [ax.get_ylabel().split(" [")[0] for ax in axes] == columns
    for ax, c in zip(axes, columns, strict=True):
        x, y = ax.lines[0].get_data()
        assert np.array_equal(x, series["t"]) and np.array_equal(y, series[c]), c
    last = meshio.read(sorted((folder / "snapshots").glob("fluid_*.vtu"))[-1])
    particles = figures[folder / "particles.png"].axes[0]
    scatter = particles.collections[0]
    assert np.array_equal(scatter.get_offsets(), last.points[:, :2])
    assert np.array_equal(scatter.get_array(), last.point_data["pressure"])
    drawn = len(particles.collections) - 1  # the solids' meshes after the particles
    assert drawn == (1 if run == "coupled" else 0)
    if run == "coupled":
        assert len(particles.collections[1].get_paths()) == 200  # the baffle's 50 x 4 quads


def test_plot_at_draws_the_nearest_snapshot_and_names_a_missing_column(runs, saved):
    folder = runs / "fluid"
    assert CliRunner().invoke(app, ["plot", str(folder), "--at", "0.021"]).exit_code == 0
    title = dict(saved)[folder / "particles.png"].axes[0].get_title()
    assert title.startswith("t = 0.02 s")
    res = CliRunner().invoke(app, ["plot", str(folder), "-c", "no_such"])
    assert res.exit_code == 2 and "no series column no_such" in " ".join(res.output.split())
