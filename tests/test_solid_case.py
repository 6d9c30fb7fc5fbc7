"""Solid-only cases run from case data: a suddenly loaded baffle, energy, outputs, resume."""

import json

import h5py
import meshio
import numpy as np
import pytest

from sphfem import CaseError, Simulation
from sphfem.case import case_from_dict
from sphfem.output.vtk import read_index
from tests.conftest import resumed_after_crash

E, NU, RHO, L, T = 1.0e7, 0.3, 7850.0, 0.08, 0.003
D = E * T**3 / (12 * (1 - NU**2))
F1 = 0.07938 * np.sqrt(E / RHO)  # analytic_checks.txt, plane strain
P = 0.05  # N/m at the tip


def baffle_case(**extra):
    data = {
        "name": "baffle",
        "end_time": 3.0 / F1,
        "gravity": 0.0,
        "tank": {"length": 0.3, "height": 0.2},
        "solids": [
            {
                "name": "baffle",
                "base": [0.15, 0.0],
                "length": L,
                "thickness": T,
                "material": {"young": E, "poisson": NU, "density": RHO},
                "points": {"tip": [0.15, L]},
                "loads": [{"type": "point", "at": [0.15, L], "force": [P, 0.0]}],
            }
        ],
        "solver": {"time_step": 1.0 / F1 / 200},
        "output": {"series_interval": 1.0 / F1 / 100},
    }
    data |= extra
    return case_from_dict(data)


def test_suddenly_loaded_baffle_swings_about_its_static_deflection():
    """A dead tip load applied at t = 0 to the undamped baffle: the tip oscillates
    between 0 and twice P L^3 / (3D) at the first dry frequency. The step also
    excites the high modes, which Wilson-theta damps within the first steps (with
    an overshoot it is known for); after the first cycle, kinetic plus strain
    energy minus the load's work stays constant: mode 1 at dt = T1/200 keeps its
    energy."""
    s = Simulation(baffle_case()).run().series
    t, ux = s["t"], s["baffle_ux_tip"]
    static = P * L**3 / (3 * D)
    assert abs(ux.max() / (2 * static) - 1) < 0.03
    crossings = t[1:][np.diff(np.signbit(ux - static).astype(int)) != 0]
    period = 2 * np.mean(np.diff(crossings))
    print(f"peak/2 {ux.max() / 2:.4e} vs {static:.4e}; period {period:.4f} vs {1 / F1:.4f}")
    assert abs(period * F1 - 1) < 0.02
    work = P * ux
    balance = (s["baffle_kinetic"] + s["baffle_strain"] - work)[t > 1 / F1]
    print(f"energy balance drift {np.ptp(balance) / work.max():.2e} of the peak work")
    assert np.ptp(balance) < 1e-2 * work.max()


def snapshot_index(run) -> list[tuple[float, str]]:
    return read_index(run / "snapshots" / "solid_baffle.pvd")


def test_solid_run_writes_snapshots_and_resumes_bit_for_bit(tmp_path):
    case = baffle_case(
        output={"series_interval": 0.01, "snapshot_interval": 0.1, "checkpoint_interval": 0.2}
    )
    full = Simulation(case).run(out=tmp_path / "full").series

    resumed = resumed_after_crash(case, tmp_path / "cut", 0.5)
    for k in full:
        assert np.array_equal(full[k], resumed[k]), k
    pvd = (tmp_path / "full" / "snapshots" / "solid_baffle.pvd").read_text()
    assert pvd.count("<DataSet") == len(np.arange(0, case.end_time, 0.1)) + 1  # + the end
    # the resumed run's snapshots: those written after its checkpoint (the kill came at
    # 0.5 s, the checkpoint at 0.4 s) dropped from the index and written again, once each,
    # each the same as the uninterrupted run's
    full_snaps, cut_snaps = snapshot_index(tmp_path / "full"), snapshot_index(tmp_path / "cut")
    assert cut_snaps == full_snaps
    for _, name in full_snaps:
        a, b = (meshio.read(tmp_path / run / "snapshots" / name) for run in ("full", "cut"))
        assert np.array_equal(a.points, b.points), name
        assert np.array_equal(a.point_data["displacement"], b.point_data["displacement"]), name
    assert json.loads((tmp_path / "full" / "status.json").read_text())["state"] == "finished"
    with h5py.File(tmp_path / "full" / "series.h5") as f:
        assert f["baffle_ux_tip"].attrs["unit"] == "m"


def test_solid_only_case_needs_a_time_step_and_a_plate_inside_the_tank():
    with pytest.raises(CaseError, match="solver.time_step: required"):
        baffle_case(solver={})
    bad = baffle_case().model_dump(mode="json")
    bad["solids"][0]["length"] = 0.3
    with pytest.raises(CaseError, match=r"solids\[0\] \(baffle\): the plate leaves the tank"):
        case_from_dict(bad)


def test_a_point_off_its_plate_and_plates_that_overlap_are_named():
    """A point or point load goes to the nearest node, so one off the plate would record
    or load a node far from it; solids have no contact with each other, so they may
    touch but not overlap."""
    good = baffle_case().model_dump(mode="json")
    bad = json.loads(json.dumps(good))
    bad["solids"][0]["points"]["tip"] = [0.15, L + 0.05]
    with pytest.raises(
        CaseError, match=r"solids\[0\]\.points\.tip = \[0\.15, 0\.13\]: 0\.05 m off"
    ):
        case_from_dict(bad)
    bad = json.loads(json.dumps(good))
    bad["solids"][0]["loads"][0]["at"] = [0.15 + 0.01, L]
    with pytest.raises(CaseError, match=r"solids\[0\]\.loads\[0\]\.at = .*: 0\.0085 m off"):
        case_from_dict(bad)
    # within half an element of the plate (a rounded coordinate) is on it
    near = json.loads(json.dumps(good))
    near["solids"][0]["points"]["tip"] = [0.15, L + 1e-5]
    case_from_dict(near)
    second = dict(good["solids"][0], name="top", points={}, loads=[], length=0.05)
    on_tip = json.loads(json.dumps(good))
    on_tip["solids"].append(dict(second, base=[0.15, L]))  # standing on the tip: touching
    case_from_dict(on_tip)
    crossing = json.loads(json.dumps(good))
    crossing["solids"].append(dict(second, base=[0.125, 0.04], direction=[1.0, 0.0]))
    with pytest.raises(CaseError, match=r"solids\[1\] \(top\) overlaps solids\[0\] \(baffle\)"):
        case_from_dict(crossing)


def test_a_solid_leaving_the_tank_stops_the_run_saying_where(tmp_path):
    """Solids have no contact with the tank's walls, so a node past one stops the run. A
    free plate (clamp = "none") dropped from 10 mm falls freely (Wilson-theta integrates a
    uniform acceleration exactly) and the run stops in the step that carries it below the
    floor, when its lower face (y0 - thickness/2) gets there: sqrt(2 (y0 - t/2) / g),
    naming the solid and the node."""
    from sphfem.simulation import SimulationUnstable

    y0, dt = 0.01, 1e-3
    case = baffle_case(
        gravity=9.81,
        end_time=0.2,
        solver={"time_step": dt},
        output={"series_interval": 0.01},
        solids=[
            {
                "name": "plate",
                "base": [0.1, y0],
                "direction": [1.0, 0.0],
                "length": 0.05,
                "thickness": 0.003,
                "clamp": "none",
                "material": {"young": E, "poisson": NU, "density": RHO},
            }
        ],
    )
    with pytest.raises(SimulationUnstable, match=r"solid plate left the tank: node \d+") as err:
        Simulation(case).run(out=tmp_path / "fall")
    status = json.loads((tmp_path / "fall" / "status.json").read_text())  # says so too
    assert status["reason"] == "solid_left_tank" and status["step"] == err.value.step
    assert status["t"] == err.value.time and status["where"][1] < 0.0
    hit = np.sqrt(2 * (y0 - 0.0015) / 9.81)
    assert hit <= err.value.time < hit + dt
    assert err.value.position[1] < 0.0
    assert err.value.step == round(err.value.time / dt)
