"""The fluid solver against analytic solutions and experiments (coarse resolutions).

Every case here is the paper's scheme (alpha = 0.2, beta = 1, eta^2 = 0.001,
XSPH 0.05, no density filter) unless a test says otherwise.
"""

from pathlib import Path

import numpy as np
import pytest

from sphfem import Simulation
from sphfem.case import case_from_dict
from tests.conftest import TANK_L, WATER_H, sloshing_frequencies, tank_case, zero_crossings

DATA = Path(__file__).parent / "data"
RHO, G = 1000.0, 9.81


@pytest.mark.parametrize("delta_sph", [0.0, 0.1])
def test_hydrostatic_tank_settles_to_rho_g_h(delta_sph):
    """With and without delta-SPH: its density diffusion acts on rho - rho_hydrostatic,
    so it must leave the hydrostatic state alone."""
    case = tank_case(
        end_time=1.0,
        scheme={"delta_sph": delta_sph},
        probes={"pressure": {"bottom": [0.15, 0.0], "corner": [0.0, 0.0], "mid": [0.15, 0.05]}},
    )
    s = Simulation(case).run().series
    late = s["t"] > 0.7
    p_bottom = s["p_bottom"][late].mean()
    # measured: 0.987 rho g H. The 1.3 % deficit is the cubic spline's gradient
    # error on a lattice at h = 1.33 dx (sum V r grad W = 1.013, test_kernel), so it
    # does not shrink with dx at fixed h/dx.
    assert abs(p_bottom / (RHO * G * WATER_H) - 1) < 0.03
    assert abs(s["p_corner"][late].mean() / (RHO * G * WATER_H) - 1) < 0.03
    assert abs(s["p_mid"][late].mean() / (RHO * G * WATER_H / 2) - 1) < 0.03
    # nothing moved out of place: no wall contact, all particles kept
    assert s["wall_reflections"][-1] == 0
    assert np.all(s["particles"] == s["particles"][0])
    # the start-up transient is an acoustic oscillation, tiny and decaying
    early = s["t"] < 0.3
    assert s["kinetic"].max() < 1e-6 * s["potential"][0]
    assert s["kinetic"][late].mean() < 0.7 * s["kinetic"][early].mean()

    if delta_sph == 0.0:
        # unforced: artificial viscosity only dissipates (dissipation >= 0, to round-off)
        assert s["dissipated"].min() > -1e-6 * abs(s["potential"][0])
    else:
        # density diffusion is not a dissipation: it moves density, and with it energy.
        # Measured: the total grows by 2.6e-4 of the potential energy in 1 s.
        assert abs(s["dissipated"]).max() < 1e-3 * abs(s["potential"][0])


@pytest.mark.parametrize("shifting", ["none", "delta_plus"])
@pytest.mark.parametrize("dataset", ["a2.25in", "a1.125in"])
def test_dam_break_front_against_martin_moyce(dataset, shifting):
    """Collapse of a column a x 2a (a = 2.25 in), 20 particles across a.

    The SPH front leads the experiment, as free-slip SPH does in the literature
    (the experiment's gate release and bed friction delay it). Measured at
    a/dx = 20 over 0.8 <= T <= 4.5: lead 4.8-14.4 %, mean 10.0 % (a2.25in data)
    and 3.3-16.4 %, mean 8.8 % (a1.125in). The test bounds the mean lead to
    0-15 % and every point to -5..+20 % (the digitised data carry 1-2 %).

    """
    a = 0.05715
    ref = np.loadtxt(DATA / f"martin_moyce1952_{dataset}.dat")
    ref = ref[ref[:, 0] <= 4.5]
    scale = np.sqrt(a / (2 * G))  # t = T * sqrt(a / 2g)
    case = case_from_dict(
        {
            "end_time": 4.5 * scale,
            "tank": {"length": 8 * a, "height": 3 * a},
            "fluid": {"blocks": [{"x": [0, a], "y": [0, 2 * a]}]},
            "resolution": {"spacing": a / 20},
            "scheme": {"shifting": shifting},
        }
    )
    sim = Simulation(case)
    times, fronts = [], []
    sim.run(progress=lambda st: (times.append(st.t), fronts.append(st.pos[:, 0].max())))
    front = (np.array(fronts) + 0.5 * case.resolution.spacing) / a  # leading particle's edge
    z = np.interp(ref[:, 0], np.array(times) / scale, front)
    lead = z / ref[:, 1] - 1
    print(f"{dataset}: lead per point {np.round(100 * lead, 1)} %, mean {100 * lead.mean():.1f} %")
    assert 0.0 < lead.mean() < 0.15
    assert np.all((lead > -0.05) & (lead < 0.20))


@pytest.mark.parametrize("shifting", ["none", "delta_plus"])
def test_free_sloshing_first_mode_period(shifting):
    """Mode 1 of the headline tank, started with its linear velocity field.

    phi = B cos(kx) cosh(ky) gives eta = a cos(kx) sin(wt); a = 3 mm. The period
    from the zero crossings of eta at the left wall must be within 3 % of linear
    theory, f1 = 1.4253 Hz (analytic_checks.txt). Measured at dx = 5 mm: -1.9 %.
    """
    case = tank_case(
        end_time=2.2,
        probes={"surface": {"left": 0.0}},
        output={"series_interval": 0.002},
        scheme={"shifting": shifting},
    )
    sim = Simulation(case)
    k = np.pi / TANK_L
    w = sloshing_frequencies(TANK_L, WATER_H, 1)
    assert abs(w / (2 * np.pi) - 1.4253) < 1e-4  # the reference value
    b = 0.003 * w / (k * np.sinh(k * WATER_H))
    x, y = sim.state.pos.T
    sim.state.vel[:, 0] = -b * k * np.sin(k * x) * np.cosh(k * y)
    sim.state.vel[:, 1] = b * k * np.cos(k * x) * np.sinh(k * y)
    s = sim.run().series
    eta = s["eta_left"] - s["eta_left"][0]
    crossings = zero_crossings(s["t"], eta)[1:]  # drop the crossing at t = 0
    period = 2 * np.mean(np.diff(crossings))
    error = period * w / (2 * np.pi) - 1
    print(f"period {period:.4f} s, theory {2 * np.pi / w:.4f} s, error {100 * error:.2f} %")
    assert len(crossings) >= 5
    assert abs(error) < 0.03
    # the first upswing is the initial amplitude (a = 3 mm), less the artificial damping
    assert 0.0025 < np.max(eta[s["t"] < crossings[0]]) < 0.0031


def linear_sway_response(x, amplitude, omega, length, depth, g=G, modes=400):
    """Steady free-surface elevation amplitude at x for sway x_g = A sin(w t), w < w1.

    Linear potential theory in the tank frame: eta(x, t) = (A w^2 / g) sin(w t)
    sum_{n odd} a_n cos(k_n x) w_n^2 / (w_n^2 - w^2), a_n = -4L / (n pi)^2,
    the cosine series of x - L/2. Returns the coefficient of sin(w t).
    """
    n = np.arange(1, 2 * modes, 2)
    k = n * np.pi / length
    wn2 = g * k * np.tanh(k * depth)
    a_n = -4 * length / (n * np.pi) ** 2
    return amplitude * omega**2 / g * np.sum(a_n * np.cos(k * x) * wn2 / (wn2 - omega**2))


def theory_as_probed(sim, amplitude, omega):
    """Linear sway theory at the two walls as the run's own surface probe reads it: a
    field at rest on the run's lattice whose columns are stretched to the theory's
    elevation (each particle's volume dx times its column's spacing), probed at x = 0
    and L. The probe's colour function smooths the surface over 2h, and the mirror
    ghosts fold the wall's slope into a ridge, so it reads the wall's elevation low by
    an error of order h: 1.7 % at dx = 5 mm, 0.8 % at 2.5 mm."""
    dx = sim.case.resolution.spacing
    nx, ny = round(TANK_L / dx), round(WATER_H / dx)
    x = (np.arange(nx) + 0.5) * dx
    eta = np.array([linear_sway_response(xi, amplitude, omega, TANK_L, WATER_H) for xi in x])
    column = (WATER_H + eta) / ny  # each column's vertical spacing
    pos = np.column_stack(
        [np.repeat(x, ny), (np.tile(np.arange(ny), nx) + 0.5) * np.repeat(column, ny)]
    )
    rho = RHO * dx / np.repeat(column, ny)
    field = sim.scheme.field(pos, np.zeros_like(pos), rho, np.full(len(pos), RHO * dx * dx))
    return sim.scheme.surface(field, [0.0, TANK_L]) - WATER_H


@pytest.mark.parametrize("shifting", ["none", "delta_plus"])
def test_forced_sway_below_resonance_matches_linear_theory(shifting):
    """Sway A = 10 mm at f = 0.7 Hz (0.49 f1), ramped over two periods, without XSPH.

    The response at both walls, fitted at the forcing frequency over the last three
    periods, must match linear theory as the probe reads it (theory_as_probed: 3.68
    mm against 3.74 mm at dx = 5 mm) within 7 % in amplitude, and be in phase with it
    (the out-of-phase part within 10 % of the theory's amplitude).

    Where the paper's scheme misses the theory, measured at dx = 5 mm, c0 = 10 m/s,
    alpha = 0.2, without shifting (docs/validation.md), of its -9.3 % and -8.9 %:
    - XSPH (eps 0.05) takes 3.3 and 3.2 points: without it -6.0 % and -5.7 %. Of them
      0.9 and 1.8 come from its sum over the walls' mirror ghosts, whose normal
      velocity is reversed (summed over the fluid alone: -8.4 % and -7.1 %), the rest
      from its sum over the water;
    - the probe 1.7 points (above);
    - the SPH tank's first mode is 1.9 % fast (test_free_sloshing_first_mode_period),
      which takes 1.2 points from the first mode's amplification;
    - and not a static error: a constant acceleration tilts the surface to within
      +3.6 % of a / g.
    The rest, about 3 points, and the phase lag (the out-of-phase part, 4-6 % of the
    amplitude) are not taken apart. Part of the deficit falls with h (-9.3/-8.9,
    -7.1/-6.0, -5.4/-6.2 % at dx = 5, 3.5, 2.5 mm with XSPH); the lag is what a damping
    ratio of about 0.035 gives, the order of the artificial viscosity's 2 nu k^2 (a
    hypothesis, not tested).
    Measured here (2026-12-17): without shifting -4.4 % and -4.0 % against the theory
    as probed, out of phase 6.0 % and 5.4 %; with shifting -0.8 % and -3.4 %, out of
    phase 9.4 % and 9.2 %: the phase check has little margin with shifting, whose
    damping adds to the viscosity's. A forcing 5 % weaker fails it (the next test).
    """
    errors, lags = forced_sway(shifting)
    for error, lag in zip(errors, lags, strict=True):
        assert abs(error) < 0.07
        assert abs(lag) < 0.10  # no phase lag below resonance


def forced_sway(shifting, weaker=1.0):
    """The run of the test above, its forcing amplitude times `weaker`. Returns (the
    amplitude errors at the left and right walls against the theory as probed, the
    out-of-phase parts over the theory's amplitude)."""
    f, A = 0.7, 0.01
    period = 1 / f
    end = 5.5 * period
    case = tank_case(
        end_time=end,
        fluid={"sound_speed": 10.0},
        motion={
            "x": {"type": "harmonic", "amplitude": weaker * A, "frequency": f, "ramp": 2 * period}
        },
        probes={"surface": {"left": 0.0, "right": TANK_L}},
        scheme={"shifting": shifting, "xsph": 0.0},
    )
    sim = Simulation(case)
    w = 2 * np.pi * f
    probed = theory_as_probed(sim, A, w)
    s = sim.run().series
    late = s["t"] >= end - 3 * period
    t = s["t"][late]
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    errors, lags = [], []
    for probe, x, theory in (("left", 0.0, probed[0]), ("right", TANK_L, probed[1])):
        coef = np.linalg.lstsq(basis, s[f"eta_{probe}"][late] - WATER_H, rcond=None)[0]
        exact = linear_sway_response(x, A, w, TANK_L, WATER_H)
        errors.append(coef[0] / theory - 1)
        lags.append(coef[1] / exact)
        print(
            f"{probe}: sin {coef[0] * 1e3:.3f} mm, cos {coef[1] * 1e3:.3f} mm, theory "
            f"{exact * 1e3:.3f} mm, as probed {theory * 1e3:.3f} mm: error "
            f"{100 * errors[-1]:+.1f} % ({100 * (coef[0] / exact - 1):+.1f} % of the exact)"
        )
    return errors, lags


def test_the_sway_check_catches_a_forcing_5_percent_weaker():
    """The forced sway's 7 % bound against a run shaken 5 % less than the theory
    assumes (without shifting, where the deficit is the larger): it must fail."""
    errors, _ = forced_sway("none", weaker=0.95)
    assert max(abs(e) for e in errors) > 0.07


def linear_roll_response(x, theta0, omega, length, depth, g=G, modes=4000):
    """Steady free-surface elevation amplitude at x (tank frame) for a roll theta =
    theta0 sin(w t) about the bottom's centre, w < w1.

    Linear potential theory: the absolute velocity is irrotational, Phi = theta' Psi +
    sum beta_n cos(k_n x) cosh(k_n y) / cosh(k_n h), Psi the Stokes-Joukowski potential
    of the rectangle (d Psi/dn = (z x r).n on its four sides: Psi = -(x - L/2) y + F, F
    harmonic with F_x = 0 at the side walls, F_y = 2 (x - L/2) at y = 0 and h). The
    surface's conditions in the tank frame, gravity's potential g (y + theta (x - L/2)),
    give per mode eta_n'' + w_n^2 eta_n = -w_n^2 (theta e_n + theta'' Psi_n / g), e_n =
    -4L / (n pi)^2 the cosine series of x - L/2 (odd n) and Psi_n = e_n (2 tanh(k_n h /
    2) / k_n - h) that of Psi at y = h. Quasi-static, eta = -theta (x - L/2): the
    surface stays level. Returns the coefficient of sin(w t)."""
    n = np.arange(1, 2 * modes, 2)
    k = n * np.pi / length
    wn2 = g * k * np.tanh(k * depth)
    e_n = -4 * length / (n * np.pi) ** 2
    psi_n = e_n * (2 / k * np.tanh(k * depth / 2) - depth)
    eta_n = -wn2 * theta0 * (e_n - omega**2 * psi_n / g) / (wn2 - omega**2)
    return np.sum(eta_n * np.cos(k * x))


def test_linear_roll_response_is_level_when_slow():
    """The roll's theory (above) in its quasi-static limit: the surface level in the
    inertial frame, -theta (x - L/2) in the tank's, to the series' truncation."""
    theta = np.radians(2.0)
    for x in (0.0, 0.05, TANK_L):
        slow = linear_roll_response(x, theta, 1e-6, TANK_L, WATER_H)
        assert slow == pytest.approx(-theta * (x - TANK_L / 2), abs=1e-3 * theta * TANK_L)


def test_rolling_below_resonance_matches_linear_theory():
    """Roll 2 degrees at f = 0.7 Hz (0.49 f1) about the bottom's centre, ramped over two
    periods, with the gravity, Euler, centrifugal and Coriolis terms of the tank frame at
    work all the time (the slow-roll test below checks the hold only). The response at
    both walls, fitted at the forcing frequency over the last three periods, must match
    linear theory within 10 % in amplitude and be in phase with it (the paper's scheme,
    XSPH on: the sway test's bounds before it left XSPH out). Theory: 6.842 mm at the
    walls, of which 0.22 mm is the rotation's own potential (6.626 mm without it).
    Measured with shifting, dx = 5 mm, c0 = 10 m/s: -4.0 % (left), +2.7 % (right), their
    mean -0.6 %; without shifting -6.4 % and -6.0 %."""
    f, degrees = 0.7, 2.0
    period = 1 / f
    end = 5.5 * period
    signal = {"type": "harmonic", "amplitude": degrees, "frequency": f, "ramp": 2 * period}
    case = tank_case(
        end_time=end,
        fluid={"sound_speed": 10.0},
        motion={"roll": {"pivot": [TANK_L / 2, 0.0], "unit": "deg", "signal": signal}},
        probes={"surface": {"left": 0.0, "right": TANK_L}},
        scheme={"shifting": "delta_plus"},
    )
    s = Simulation(case).run().series
    w = 2 * np.pi * f
    late = s["t"] >= end - 3 * period
    t = s["t"][late]
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    errors = []
    for probe, x in (("left", 0.0), ("right", TANK_L)):
        coef = np.linalg.lstsq(basis, s[f"eta_{probe}"][late] - WATER_H, rcond=None)[0]
        theory = linear_roll_response(x, np.radians(degrees), w, TANK_L, WATER_H)
        errors.append(coef[0] / theory - 1)
        print(
            f"{probe}: sin {coef[0] * 1e3:.3f} mm, cos {coef[1] * 1e3:.3f} mm, "
            f"theory {theory * 1e3:.3f} mm, error {100 * errors[-1]:+.1f} %"
        )
        assert abs(errors[-1]) < 0.10
        assert abs(coef[1]) < 0.1 * abs(theory)  # no phase lag below resonance
    print(f"mean of the walls {100 * np.mean(errors):+.1f} %")


def test_slow_roll_reaches_the_tilted_hydrostatic_surface(tmp_path):
    """Roll the tank to 10 degrees about its bottom centre from a record file.

    The roll angle rises smoothly over 2 s (about three sloshing periods) and
    is then held for 1.5 s. The free surface must end level in the inertial
    frame: slope -tan(10 deg) in the tank frame within 3 %, and the mean level
    unchanged (volume). Measured at dx = 5 mm: slope error 0.2 %.
    """
    t = np.linspace(0, 3.5, 351)
    angle = np.where(t < 2.0, 10.0 * 0.5 * (1 - np.cos(np.pi * t / 2.0)), 10.0)
    record = tmp_path / "roll.dat"
    np.savetxt(
        record, np.column_stack([t, angle]), delimiter=",", header="time [s], roll angle [deg]"
    )
    case = tank_case(
        end_time=3.5,
        motion={
            "roll": {
                "pivot": [0.15, 0.0],
                "unit": "deg",
                "signal": {"type": "record", "file": str(record)},
            }
        },
        probes={"surface": {"a": 0.05, "b": 0.25, "c": 0.15}},
        output={"series_interval": 0.01},
    )
    s = Simulation(case).run().series
    assert abs(s["roll"][-1] - np.radians(10.0)) < 1e-9
    late = s["t"] > 3.0
    eta = {k: s[f"eta_{k}"][late].mean() for k in "abc"}
    slope = (eta["b"] - eta["a"]) / 0.20
    expected = -np.tan(np.radians(10.0))
    print(f"slope {slope:.5f}, expected {expected:.5f}, error {100 * (slope / expected - 1):.2f} %")
    assert abs(slope / expected - 1) < 0.03
    assert abs(eta["c"] - WATER_H) < 0.001
