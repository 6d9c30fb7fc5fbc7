"""The Tait equation of state (docs/method.md section 2) against its own definitions."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sphfem.fluid.eos import (
    compressive_energy,
    density_from_pressure,
    sound_speed,
    tait_b,
    tait_pressure,
)

RHO0, C0 = 1000.0, 20.0


@settings(deadline=None)  # the first call compiles
@given(st.floats(0.9, 1.1))
def test_the_sound_speed_is_the_pressure_slope(ratio):
    """c^2 = dP/drho: the sound speed against a central difference of the pressure (the
    difference's error, (drho)^2/6 P''', is below 1e-8 here)."""
    rho, d = RHO0 * ratio, 1e-3
    slope = (tait_pressure(rho + d, RHO0, C0) - tait_pressure(rho - d, RHO0, C0)) / (2 * d)
    assert abs(sound_speed(rho, RHO0, C0) ** 2 / slope - 1.0) < 1e-8


@settings(deadline=None)
@given(st.floats(-0.5, 5.0))
def test_density_and_pressure_are_inverses(p_over_b):
    """rho(P(rho)) = rho and P(rho0) = 0, for pressures from -B/2 to 5B."""
    b = tait_b(RHO0, C0)
    rho = density_from_pressure(p_over_b * b, RHO0, C0)
    assert abs(tait_pressure(rho, RHO0, C0) / b - p_over_b) < 1e-12
    assert tait_pressure(RHO0, RHO0, C0) == 0.0


def test_arrays_keep_their_shape_and_numbers_stay_numbers():
    rho = np.full((3, 2), 1001.0)
    assert tait_pressure(rho, RHO0, C0).shape == (3, 2)
    assert np.ndim(tait_pressure(1001.0, RHO0, C0)) == 0


def test_the_compressive_energy_is_the_work_of_the_pressure():
    """e(rho) = int P / rho^2 drho from rho0: the closed form against the trapezoid rule."""
    rho = np.linspace(RHO0, 1.02 * RHO0, 20001)
    integrand = tait_pressure(rho, RHO0, C0) / rho**2
    work = np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(rho))
    assert abs(compressive_energy(np.array([rho[-1]]), 1.0, RHO0, C0) / work - 1.0) < 1e-7
