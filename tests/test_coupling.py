"""The coupled SPH-FEM step (METHOD.md section 4) against a static reference."""

from pathlib import Path

from sphfem import Simulation, load_case

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_water_column_on_an_elastic_plate_settles_on_the_static_deflection():
    """examples/hydrostatic_plate.toml (dx = 25 mm, 3,200 particles): the water falls
    onto the plate and rings acoustically; averaged over 0.5-1.5 s the mid-span
    deflection is within 5 % of thin-plate theory (6.8604e-5 m; the dry FE plate under
    the same load gives 7.0003e-5 m, its shear included) and the contact force carries
    the water's weight within 5 %. No particle ends a step inside the plate (the run
    would stop). Measured: -6.988e-5 m (+1.9 %), contact 101 % of the weight."""
    case = load_case(EXAMPLES / "hydrostatic_plate.toml")
    s = Simulation(case).run().series
    late = s["t"] > 0.5
    w = -s["plate_uy_mid"][late].mean()
    force = -s["plate_contact_fy"][late].mean()
    weight = 1000.0 * 9.81 * 2.0 * 1.0
    print(
        f"mid-span {w:.4e} m ({100 * (w / 6.8604e-5 - 1):.1f} %), "
        f"contact {force:.0f} N/m ({100 * force / weight:.1f} % of the weight)"
    )
    assert abs(w / 6.8604e-5 - 1) < 0.05
    assert abs(force / weight - 1) < 0.05
    assert s["plate_invaders"].max() > 0  # the contact did the work
