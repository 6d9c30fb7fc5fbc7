"""A dry baffle in a moving tank: the solid under the frame's forces alone, against the
quasi-static deflection of a cantilever under a uniform load (Euler-Bernoulli plus
Timoshenko's shear, plane strain). The tank's motion comes from record files that ramp
it smoothly to a steady acceleration or a steady roll; damping settles the baffle."""

import numpy as np
import pytest

from sphfem import Simulation
from sphfem.case import case_from_dict

E, NU, RHO, L, T = 1.0e9, 0.3, 7850.0, 0.08, 0.003
D = E * T**3 / (12 * (1 - NU**2))
G, KAPPA = E / (2 * (1 + NU)), 5.0 / 6.0
F1 = 0.07938 * np.sqrt(E / RHO)  # the first dry frequency, plane strain (28 Hz)


def cantilever_tip(q):
    """Tip deflection of the clamped baffle under a uniform load q [N/m^2 of its
    length, per unit width]: bending q L^4 / 8D, shear q L^2 / (2 kappa G t)."""
    return q * L**4 / (8 * D) + q * L**2 / (2 * KAPPA * G * T)


def smooth_ramp(path, final, ramp=0.3, end=1.5, dt=0.005):
    """A record (time, value) rising smoothly (3s^2 - 2s^3) from 0 to `final` over
    `ramp` seconds, then held."""
    t = np.arange(0.0, end + dt, dt)
    s = np.clip(t / ramp, 0.0, 1.0)
    np.savetxt(path, np.column_stack([t, final * (3 * s**2 - 2 * s**3)]))
    return path


def baffle_in(motion, gravity, tmp_path):
    case = case_from_dict(
        {
            "name": "dry",
            "end_time": 1.0,
            "gravity": gravity,
            "tank": {"length": 0.3, "height": 0.2},
            "motion": motion,
            "solids": [
                {
                    "name": "baffle",
                    "base": [0.15, 0.0],
                    "length": L,
                    "thickness": T,
                    "damping": 2 * 0.7 * 2 * np.pi * F1,  # 70 % of critical in mode 1
                    "material": {"young": E, "poisson": NU, "density": RHO},
                    "points": {"tip": [0.15, L]},
                }
            ],
            "solver": {"time_step": 1.0 / F1 / 100},
            "output": {"series_interval": 0.01},
        },
        base_dir=tmp_path,
    )
    sim = Simulation(case)
    return sim, sim.run().series


def test_a_dry_baffle_in_an_accelerating_tank_bends_as_under_its_inertia(tmp_path):
    """The tank accelerates at a = 2 m/s^2 along x (no gravity): in its frame the baffle
    carries -rho t a along its length; settled, its tip is within 1 % of the
    cantilever's deflection (0.0975 mm), towards -x."""
    a = 2.0
    record = smooth_ramp(tmp_path / "ax.dat", a)
    motion = {"x": {"type": "record", "file": str(record), "quantity": "acceleration"}}
    _, s = baffle_in(motion, 0.0, tmp_path)
    late = s["t"] > 0.7
    tip = s["baffle_ux_tip"][late]
    expected = -cantilever_tip(RHO * T * a)
    print(f"tip {tip.mean():.4e} m vs {expected:.4e} ({100 * (tip.mean() / expected - 1):+.2f} %)")
    assert np.ptp(tip) < 1e-3 * abs(expected)  # settled
    assert abs(tip.mean() / expected - 1) < 0.01


@pytest.mark.parametrize("angle", [10.0, -20.0])
def test_a_dry_baffle_in_a_rolled_tank_bends_under_the_tilted_gravity(tmp_path, angle):
    """The tank rolls smoothly to a held angle about its floor's centre: at rest in its
    frame again, the baffle carries gravity's component across it, rho t g sin(angle),
    and its tip deflects as the cantilever under it, within 1 % (the component along it,
    g cos(angle), compresses it by 0.6 % of its buckling load), towards the side of that
    component (its sign from the frame's gravity, which test_motion.py checks).
    Measured: +0.18 % at 10 deg, +0.15 % at -20 deg; the accelerating tank -0.43 %."""
    record = smooth_ramp(tmp_path / "roll.dat", angle)
    motion = {"roll": {"pivot": [0.15, 0.0], "unit": "deg",
                       "signal": {"type": "record", "file": str(record)}}}  # fmt: skip
    sim, s = baffle_in(motion, 9.81, tmp_path)
    late = s["t"] > 0.7
    tip = s["baffle_ux_tip"][late]
    (gx, _), _ = sim.motion.gravity_in_frame(sim.motion.kinematics(1.0), 9.81)
    assert abs(abs(gx) - 9.81 * np.sin(np.radians(abs(angle)))) < 1e-9
    expected = cantilever_tip(RHO * T * gx)
    print(f"tip {tip.mean():.4e} m vs {expected:.4e} ({100 * (tip.mean() / expected - 1):+.2f} %)")
    assert np.ptp(tip) < 1e-3 * abs(expected)
    assert abs(tip.mean() / expected - 1) < 0.01
