"""The size estimate: particle count, time step and steps against a run, and the refusal
of a case too large for memory (the field named, before any allocation)."""

import tracemalloc
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sphfem import Simulation, load_case
from sphfem.case import CaseError, lattice_points
from sphfem.cli import app
from sphfem.estimate import check_fits, estimate
from tests.conftest import tank_case

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_counts_and_time_step_match_the_run():
    case = tank_case(end_time=0.1)
    est = estimate(case)
    assert est.particles == len(lattice_points(case))  # one block: the count is exact
    sim = Simulation(case)
    vel_n, acc = sim.state.vel, sim.fluid_rates(sim.state, sim.motion.kinematics(0.0))[3]
    assert est.time_step == pytest.approx(sim.time_step(vel_n, acc), rel=1e-12)
    res = sim.run()
    # the tank at rest keeps its first step; the estimate allows for a developed flow
    assert res.steps <= est.steps <= 1.15 * res.steps


def test_a_case_too_large_for_memory_is_refused_naming_the_spacing():
    case = load_case(EXAMPLES / "headline_tank.toml", settings=["resolution.spacing=1e-5"])
    tracemalloc.start()
    with pytest.raises(CaseError, match=r"resolution.spacing = 1e-05: .* allowed: spacing >= "):
        Simulation(case)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 5e6  # 3e8 particles' lattice (4.8 GB) was never allocated
    res = CliRunner().invoke(
        app, ["check", str(EXAMPLES / "headline_tank.toml"), "--set", "resolution.spacing=1e-5"]
    )
    assert res.exit_code == 2 and "resolution.spacing" in res.output


def test_the_spacing_it_suggests_fits():
    case = load_case(EXAMPLES / "headline_tank.toml", settings=["resolution.spacing=1e-4"])
    total = 2e9  # 3e6 particles need about 3.6 GB
    with pytest.raises(CaseError) as exc:
        check_fits(case, total)
    allowed = float(str(exc.value).split("spacing >= ")[1].split()[0])
    assert 1e-4 < allowed < 2e-4
    fits = load_case(EXAMPLES / "headline_tank.toml", settings=[f"resolution.spacing={allowed}"])
    assert check_fits(fits, total).memory_bytes <= total
    finer = load_case(
        EXAMPLES / "headline_tank.toml", settings=[f"resolution.spacing={0.97 * allowed}"]
    )
    with pytest.raises(CaseError):
        check_fits(finer, total)
