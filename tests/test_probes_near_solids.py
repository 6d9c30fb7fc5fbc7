"""Probes beside and above a solid: they read the water as the SPH pairs see it."""

import numpy as np
import pytest

from sphfem import CaseError, Simulation
from sphfem.case import case_from_dict

RHO, G, DX = 1000.0, 9.81, 0.005


def two_basins_case(**probes):
    """A rigid wall 5 mm thick across a 0.3 m tank, reaching above the water: 0.10 m of
    water on its left, 0.06 m on its right, at rest (hydrostatic density)."""
    return case_from_dict(
        {
            "name": "two_basins",
            "end_time": 1e-4,
            "tank": {"length": 0.3, "height": 0.2},
            "fluid": {
                "density": RHO,
                "sound_speed": 20.0,
                "blocks": [
                    {"x": [0.0, 0.1475], "y": [0.0, 0.10]},
                    {"x": [0.1525, 0.3], "y": [0.0, 0.06]},
                ],
            },
            "resolution": {"spacing": DX},
            "solids": [
                {
                    "name": "wall",
                    "base": [0.15, 0.0],
                    "length": 0.15,
                    "thickness": 0.005,
                    "elements_along": 30,
                    "elements_through": 1,
                    "clamp": "all",
                    "material": {"young": 2e11, "poisson": 0.3, "density": 7850.0},
                }
            ],
            "probes": probes,
            "output": {"series_interval": 1e-4},
        }
    )


def first_row(case):
    s = Simulation(case).run().series
    return {k: v[0] for k, v in s.items()}


def test_a_pressure_probe_beside_a_solid_reads_its_own_side():
    """At rest the pressure is rho g (level - y) on each side, a linear field the probe's
    linear fit reproduces exactly. Probes on the wall's faces and 2 mm off them (their
    kernels, 2h = 13.3 mm, reach well across the 5 mm wall) read their own basin's
    pressure to 1e-6. Before the probes knew of solids, all four read 0: beside the wall
    the colour of both sides together looks like a free surface's, so they counted as
    dry."""
    probes = {
        "left_face": [0.1475, 0.03],
        "right_face": [0.1525, 0.03],
        "left_near": [0.1455, 0.02],
        "right_near": [0.1545, 0.02],
    }
    row = first_row(two_basins_case(pressure=probes))
    for name, (_, y) in probes.items():
        level = 0.10 if name.startswith("left") else 0.06
        assert row[f"p_{name}"] == pytest.approx(RHO * G * (level - y), rel=1e-6), name
    # the same field probed as if there were no solid: the check above tells them apart
    sim = Simulation(two_basins_case(pressure=probes))
    fld, *_ = sim.fluid_rates(sim.state, sim.motion.kinematics(0.0))
    blind = sim.scheme.pressure(fld, np.array(list(probes.values())))
    for (name, (_, y)), p in zip(probes.items(), blind, strict=True):
        level = 0.10 if name.startswith("left") else 0.06
        assert abs(p / (RHO * G * (level - y)) - 1.0) > 0.1, name


def test_the_surface_above_a_submerged_solid_is_the_water_level():
    """A rigid block 5 mm wide standing 0.04 m on the floor, under 0.10 m of water. A
    surface probe on the block's centre line reads the level as a probe away from it
    does, within a quarter spacing (the scan's step); the scan used to start inside the
    block and read the point dry (0). Where the wall of the two basins stands out of the
    water, the probe reads 0."""
    case = case_from_dict(
        two_basins_case().model_dump(mode="json")
        | {
            "fluid": {
                "density": RHO,
                "sound_speed": 20.0,
                "blocks": [{"x": [0.0, 0.3], "y": [0.0, 0.10]}],
            },
            "solids": [dict(two_basins_case().model_dump(mode="json")["solids"][0], length=0.04)],
            "probes": {"surface": {"above": 0.15, "away": 0.05}},
        }
    )
    row = first_row(case)
    assert row["eta_away"] == pytest.approx(0.10, abs=0.25 * DX)
    assert row["eta_above"] == pytest.approx(row["eta_away"], abs=0.25 * DX)
    sim = Simulation(case)
    fld, *_ = sim.fluid_rates(sim.state, sim.motion.kinematics(0.0))
    assert sim.scheme.surface(fld, [0.15])[0] == 0.0  # scanned from the floor, as before
    row = first_row(two_basins_case(surface={"at_wall": 0.15}))
    assert row["eta_at_wall"] == 0.0


def test_a_pressure_probe_inside_a_solid_is_named():
    with pytest.raises(
        CaseError, match=r"probes\.pressure\.inside = \[0\.15, 0\.05\]: inside solids\[0\] \(wall\)"
    ):
        two_basins_case(pressure={"inside": [0.15, 0.05]})
    two_basins_case(pressure={"on_face": [0.1475, 0.05]})  # on a face: allowed
