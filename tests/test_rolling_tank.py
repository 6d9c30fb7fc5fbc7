"""The rolling tank of examples/rolling_tank.toml, driven by the measured roll record of
Idelsohn et al. (2008) (examples/data/idelsohn2008_rolling_tank_roll_angle.dat), at a
coarse dx = 8 mm for its first 1.3 s (one roll period is 1.21 s)."""

from pathlib import Path

import numpy as np

from sphfem import Simulation, load_case

EXAMPLES = Path(__file__).parent.parent / "examples"
RECORD = EXAMPLES / "data" / "idelsohn2008_rolling_tank_roll_angle.dat"


def test_the_rolling_tank_follows_its_record_and_keeps_its_oil():
    """The tank's angle in the series is the record's, read independently and
    interpolated linearly, within 0.01 deg (the code's cubic spline differs from the
    straight lines between the 0.01 s samples by about 1e-3 deg); it reaches the
    record's 3.9 deg; the run finishes with every particle inside the closed tank and
    the oil's mass unchanged."""
    case = load_case(EXAMPLES / "rolling_tank.toml",
                     {"end_time": 1.3, "resolution": {"spacing": 0.008},
                      "output": {"series_interval": 0.01, "snapshot_interval": 0.0}})  # fmt: skip
    sim = Simulation(case)
    mass0 = sim.state.mass.sum()
    result = sim.run()
    s = result.series
    t_rec, deg = np.loadtxt(RECORD, delimiter=",", comments="#", unpack=True)
    reference = np.radians(np.interp(s["t"], t_rec, deg))
    err = np.abs(s["roll"] - reference).max()
    print(f"largest roll difference {np.degrees(err):.2e} deg")
    assert err < np.radians(0.01)
    assert np.degrees(np.abs(s["roll"]).max()) > 3.5
    assert abs(s["t"][-1] - 1.3) < 1e-9
    pos = result.state.pos
    assert np.all(
        (pos[:, 0] >= 0) & (pos[:, 0] <= 0.609) & (pos[:, 1] >= 0) & (pos[:, 1] <= 0.3445)
    )
    assert result.state.mass.sum() == mass0
