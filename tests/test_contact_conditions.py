"""The contact's conditions held through whole coupled runs (docs/method.md section 4):
no-slip, the gap, and no contact on faces lying on a tank wall."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

import sphfem.coupling.methods as methods
import sphfem.simulation as simulation
from sphfem.case import case_from_dict
from sphfem.coupling import step

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def baffle_tank(coupling, young=1.0e6, spacing=0.005, end_time=0.1):
    """The example's tank and light baffle, coarse and short: the soft baffle bends and
    the water slides along its faces."""
    d = tomllib.loads((EXAMPLES / "headline_baffle.toml").read_text())
    d |= {"end_time": end_time, "output": {"series_interval": 0.01, "snapshot_interval": 0}}
    d["resolution"]["spacing"] = spacing
    d["solids"][0]["material"]["young"] = young
    d["coupling"] = {"method": "contact"} | coupling
    return simulation.Simulation(case_from_dict(d, EXAMPLES))


def slip_in_a_run(monkeypatch, contact):
    """Each coupled step of the baffle tank: every invader the contact moved, its
    velocity after the step against the face's velocity at t + dt under it, along the
    tangent of the row that held it (the face as the contact's last pass saw it: at
    the end of the step the face may have turned a few degrees more, and a particle
    arriving at 1-2 m/s along the normal then shows that much of it along the turned
    tangent). Returns (largest slip, largest tangential speed) [m/s]."""
    found = {}
    find = step.find_invaders

    def recording(*args):
        out = find(*args)
        if len(args) == 6:  # a pass's search (the checks after it pass four arguments)
            found["pass"] = out
        return out

    monkeypatch.setattr(step, "find_invaders", recording)
    # the NumPy passes for frictionless contact too (equal to the compiled ones to
    # round-off: test_contact.py), which search through find_invaders
    monkeypatch.setattr(step, "COMPILED_PASSES", False)
    couple = methods.advance_coupled
    worst = {"slip": 0.0, "speed": 0.0, "held": 0}

    def checked(body, motion, kin_now, kin_next, gravity, dt, pos, vel, mass, *args, **kw):
        found.pop("pass", None)
        before = vel.copy()
        n = couple(body, motion, kin_now, kin_next, gravity, dt, pos, vel, mass, *args, **kw)
        if n == 0 or "pass" not in found:
            return n
        part, seg, eta, normal, _ = found["pass"]
        moved = kw["near"][part]
        held = np.any(vel[moved] != before[moved], axis=1)
        v = body.structure.asm.expand(body.state.v).reshape(-1, 2)
        nodes = body.faces[seg]
        v_face = (1 - eta)[:, None] * v[nodes[:, 0]] + eta[:, None] * v[nodes[:, 1]]
        tangent = np.column_stack([-normal[:, 1], normal[:, 0]])
        slip = np.abs(np.einsum("ij,ij->i", tangent, vel[moved] - v_face))[held]
        speed = np.abs(np.einsum("ij,ij->i", tangent, v_face))[held]
        if held.any():
            worst["slip"] = max(worst["slip"], slip.max())
            worst["speed"] = max(worst["speed"], speed.max())
            worst["held"] += int(held.sum())
        return n

    monkeypatch.setattr(methods, "advance_coupled", checked)
    baffle_tank({"contact": contact}).run()
    print(f"{contact}: {worst['held']} corrections, largest slip {worst['slip']:.3e} m/s, "
          f"faces' tangential speed up to {worst['speed']:.3e} m/s")  # fmt: skip
    assert worst["held"] > 1000 and worst["speed"] > 0.05  # the water met a moving face
    return worst["slip"], worst["speed"]


def test_no_slip_contact_holds_every_invader_to_its_face_through_a_run(monkeypatch):
    """`contact = "no_slip"`, the soft baffle (1e6 Pa) swaying in the coarse tank for 0.1
    s: every particle the contact moves leaves with the tangential velocity of the face
    under it, to round-off (1e-9 of the faces' speeds). Measured: 6e-16 m/s at faces
    moving up to 0.3 m/s. The frictionless contact, under the same check, leaves
    slips of the order of those speeds (next test): the check can fail."""
    slip, speed = slip_in_a_run(monkeypatch, "no_slip")
    assert slip < 1e-9 * speed


def test_frictionless_contact_leaves_the_tangential_velocity_alone(monkeypatch):
    """The same run with the paper's frictionless contact: the particles keep their own
    tangential velocity, which differs from the faces' by up to a good part of their
    speed (measured: 1.35 m/s against faces moving up to 1.16 m/s)."""
    slip, speed = slip_in_a_run(monkeypatch, "frictionless")
    assert slip > 0.1 * speed


def distance_to_faces(points, x, faces):
    """Each point's distance to the nearest of the segments x[faces] (brute force)."""
    a, b = x[faces[:, 0]], x[faces[:, 1]]
    ab = b - a
    along = np.einsum("pfk,fk->pf", points[:, None, :] - a[None], ab)
    t = np.clip(along / np.einsum("fk,fk->f", ab, ab), 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=-1).min(axis=1)


def closest_to_the_faces(monkeypatch, gap):
    """The baffle tank with `gap` (in spacings), E = 1e7 Pa: the smallest distance of any
    particle near the baffle to its faces after each coupled step [spacings]."""
    couple = methods.advance_coupled
    closest = [np.inf]

    def checked(body, motion, kin_now, kin_next, gravity, dt, pos, vel, mass, *args, **kw):
        n = couple(body, motion, kin_now, kin_next, gravity, dt, pos, vel, mass, *args, **kw)
        near = kw["near"]
        if len(near):
            d = distance_to_faces(pos[near], body.positions(), body.faces)
            closest[0] = min(closest[0], d.min())
        return n

    monkeypatch.setattr(methods, "advance_coupled", checked)
    sim = baffle_tank({"gap": gap}, young=1.0e7)
    sim.run()
    return closest[0] / sim.case.resolution.spacing


def test_the_contact_holds_the_water_its_gap_off_the_faces(monkeypatch):
    """`gap = 0.5`: after every coupled step no particle is nearer the baffle's faces than
    the gap, but for the linearised constraint's second-order residue (bound set
    beforehand: 2 % of the gap). Measured: 0.4945 dx, 1.1 % inside."""
    closest = closest_to_the_faces(monkeypatch, 0.5)
    print(f"closest particle {closest:.4f} dx from the faces, gap 0.5 dx")
    assert closest > 0.98 * 0.5


def test_the_gap_check_catches_a_contact_aiming_short(monkeypatch):
    """The check above can fail: a contact that aims its invaders at 0.9 of the gap
    leaves particles there (measured: 0.441 dx)."""
    monkeypatch.setattr(step, "contact_aim", lambda radius, gap: 0.9 * gap)
    closest = closest_to_the_faces(monkeypatch, 0.5)
    print(f"closest particle {closest:.4f} dx from the faces, aimed at 0.45 dx")
    assert closest < 0.98 * 0.5


@pytest.mark.parametrize("keep_wall_faces", [False, True])
def test_a_face_on_the_floor_takes_no_contact(keep_wall_faces):
    """The baffle's foot lies on the floor. A particle found just inside the baffle above
    its foot (0.2 mm up, 0.3 mm in from the left face) goes back out through the left
    face, the nearest face water can reach. Left in the contact (what faces_off_the_walls
    prevents), the foot is the nearest face and pushes it through the floor."""
    sim = baffle_tank({})
    body = sim.solids[0]
    if keep_wall_faces:
        body.faces = np.ascontiguousarray(body.mesh.boundary)
    pos = np.array([[0.15 - 0.0015 + 3e-4, 2e-4]])
    vel, mass = np.zeros((1, 2)), np.array([1000.0 * 0.005**2])
    link = sim.coupling.links[0]
    step.touch_rigid(body, link, 1e-4, pos, vel, mass, sim.case.h)  # the faces as they stand
    print(f"the particle ends at {pos[0]}")
    if keep_wall_faces:
        assert pos[0, 1] < 0.0  # through the floor
    else:
        assert pos[0, 1] == pytest.approx(2e-4, abs=1e-12)
        assert pos[0, 0] < 0.15 - 0.0015  # out through the left face
