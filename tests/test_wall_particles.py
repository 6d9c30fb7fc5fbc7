"""Wall particles on a solid's faces (coupling method wall_particles)."""

import numpy as np
import pytest

from sphfem.coupling.wall_particles import WallParticles, wall_pressure, wall_rates
from sphfem.fluid.eos import density_from_pressure, tait_pressure
from sphfem.fluid.kernel import CUBIC_SPLINE, WENDLAND_C2, kernel_values
from sphfem.solid.mesh import plate_mesh

RHO0, C0, G = 1000.0, 20.0, 9.81
DX = 0.002
H = 1.33 * DX


def baffle_walls(thickness=0.003):
    """A vertical baffle 0.08 m tall, clamped at the floor: its wall particles."""
    mesh = plate_mesh((0.1, 0.0), 0.08, thickness, 40, 2)
    walls = WallParticles(mesh.nodes, mesh.boundary, thickness, DX, H)
    return mesh, walls


def resting_water(x0, x1, top):
    """A hydrostatic lattice block x0 < x < x1, 0 < y < top."""
    xs = np.arange(x0 + DX / 2, x1, DX)
    ys = np.arange(DX / 2, top, DX)
    pos = np.array([(x, y) for x in xs for y in ys])
    pres = RHO0 * G * (top - pos[:, 1])
    rho = density_from_pressure(pres, RHO0, C0)
    return pos, rho, tait_pressure(rho, RHO0, C0), rho * DX * DX


def wet_baffle():
    """The baffle at rest with 0.06 m of resting water on its left, dx/2 off its face:
    (wall particle kinematics, water (pos, rho, pres, mass), wall pressures)."""
    mesh, walls = baffle_walls()
    zero = np.zeros_like(mesh.nodes)
    kin = walls.kinematics(mesh.nodes, zero, zero)
    wpos, anchor, normal, _, wacc = kin
    pos, rho, pres, mass = resting_water(0.0, 0.1 - 0.0015 - DX / 2, 0.06)
    wp = wall_pressure(wpos, anchor, normal, wacc, pos, rho, pres, 0.0, -G, H, CUBIC_SPLINE)
    return walls, kin, (pos, rho, pres, mass), wp


def test_wall_pressure_continues_the_hydrostatic_column():
    """Water at rest (0.06 m deep) left of the baffle: each wall particle of the wet face
    below the surface's kernel reach gets rho g (depth at its own height) within 0.1 % of
    rho g times the water depth (Adami's extrapolation with gravity is exact for a
    linear field: measured 0.00 %)."""
    _, (wpos, _, normal, _, _), _, wp = wet_baffle()
    wet = (normal[:, 0] < -0.5) & (wpos[:, 1] < 0.06 - 2 * H) & (wpos[:, 1] > 2 * H)
    expected = RHO0 * G * (0.06 - wpos[wet, 1])
    err = np.abs(wp[wet] - expected).max() / (RHO0 * G * 0.06)
    print(f"{wet.sum()} wall particles, largest error {100 * err:.2f} % of rho g H")
    assert wet.sum() > 20 and err < 1e-3


def test_the_dry_side_feels_nothing_and_the_forces_balance():
    """Water on the left of a 3 mm baffle only (its kernel reaches 2h = 5.3 mm, across the
    baffle): the wall particles of the right face get no pressure and no force, those of
    the left face push; the water's momentum rate from the walls is minus the walls'
    force to round-off."""
    walls, (wpos, anchor, normal, wvel, _), (pos, rho, pres, mass), wp = wet_baffle()
    wr = density_from_pressure(wp, RHO0, C0)
    acc, drho, force = np.zeros((len(pos), 2)), np.zeros(len(pos)), np.zeros((len(wpos), 2))
    vel, sound = np.zeros_like(pos), C0 * (rho / RHO0) ** 3
    wall_rates(
        pos, vel, rho, pres, sound, mass, wpos, wvel, wr, wp, RHO0 * walls.volume,
        anchor, normal, C0, H, 0.2, 1.0, 0.001, CUBIC_SPLINE, acc, drho, force,
    )  # fmt: skip
    dry = normal[:, 0] > 0.5
    assert np.all(wp[dry] == 0.0) and np.all(force[dry] == 0.0)
    assert force[normal[:, 0] < -0.5, 0].sum() > 0.0  # the water pushes the baffle right
    total = mass @ acc
    np.testing.assert_allclose(total, -force.sum(axis=0), atol=1e-12 * np.abs(force).sum())


@pytest.mark.parametrize("kernel", [CUBIC_SPLINE, WENDLAND_C2])
def test_the_cell_search_finds_the_same_sums_as_all_pairs(kernel):
    """wall_pressure and wall_rates look for each particle's partners in the 3 x 3 cells
    of side 2h around it: on water jittered around both faces of the baffle, moving, the
    pressures, rates and wall forces equal those of a direct sum over all pairs (NumPy,
    the same formulas) to 1e-12, with the kernel the case chose."""
    from sphfem.coupling.wall_particles import pair_coefficient

    rng = np.random.default_rng(7)
    mesh, walls = baffle_walls()
    zero = np.zeros_like(mesh.nodes)
    wpos, anchor, normal, wvel, wacc = walls.kinematics(mesh.nodes, zero, zero)
    wvel = rng.normal(0.0, 0.1, wvel.shape)
    left, *_ = resting_water(0.08, 0.1 - 0.0015, 0.07)
    right, *_ = resting_water(0.1 + 0.0015, 0.12, 0.07)
    pos = np.vstack([left, right]) + rng.uniform(-0.3 * DX, 0.3 * DX, (len(left) + len(right), 2))
    pres = RHO0 * G * (0.07 - pos[:, 1]) + rng.normal(0.0, 50.0, len(pos))
    rho = density_from_pressure(pres, RHO0, C0)
    vel, mass, sound = rng.normal(0.0, 0.2, pos.shape), rho * DX * DX, C0 * (rho / RHO0) ** 3
    wp = wall_pressure(wpos, anchor, normal, wacc, pos, rho, pres, 0.0, -G, H, kernel)
    wr = density_from_pressure(wp, RHO0, C0)
    acc, drho, force = np.zeros((len(pos), 2)), np.zeros(len(pos)), np.zeros((len(wpos), 2))
    wmass = RHO0 * walls.volume
    wall_rates(
        pos, vel, rho, pres, sound, mass, wpos, wvel, wr, wp, wmass,
        anchor, normal, C0, H, 0.2, 1.0, 0.001, kernel, acc, drho, force,
    )  # fmt: skip
    # the direct sums
    d = wpos[:, None, :] - pos[None, :, :]  # (wall, water, 2)
    r = np.linalg.norm(d, axis=2)
    front = np.einsum("bfk,bk->bf", pos[None, :, :] - anchor[:, None, :], normal) >= 0.0
    pairs = (r < 2 * H) & front
    w = np.where(pairs, kernel_values(r, H, kernel), 0.0)
    sw = w.sum(axis=1)
    srx, sry = (w * d[:, :, 0]) @ rho, (w * d[:, :, 1]) @ rho
    num = w @ pres + (0.0 - wacc[:, 0]) * srx + (-G - wacc[:, 1]) * sry
    expected_p = np.where(sw > 0, np.maximum(num / np.where(sw > 0, sw, 1.0), 0.0), 0.0)
    np.testing.assert_allclose(wp, expected_p, rtol=1e-12, atol=1e-12 * expected_p.max())
    e_acc, e_drho, e_force = np.zeros_like(acc), np.zeros_like(drho), np.zeros_like(force)
    for b, f in zip(*np.nonzero(pairs), strict=True):
        dx, dy = -d[b, f]
        coef, cont = pair_coefficient(
            dx, dy, vel[f, 0] - wvel[b, 0], vel[f, 1] - wvel[b, 1], rho[f], pres[f], sound[f],
            wr[b], wp[b], C0, wmass[b], H, 0.2, 1.0, 0.001, kernel,
        )  # fmt: skip
        e_acc[f] += coef * np.array([dx, dy])
        e_drho[f] += cont
        e_force[b] -= mass[f] * coef * np.array([dx, dy])
    assert pairs.sum() > 500 and np.abs(force).max() > 0.0
    for got, want in ((acc, e_acc), (drho, e_drho), (force, e_force)):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
