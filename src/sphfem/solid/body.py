"""A solid of a case: its mesh, model, integrator, loads and named points."""

import numpy as np

from sphfem.motion import add_body_forces_serial
from sphfem.solid.dynamics import SolidState, WilsonTheta
from sphfem.solid.mesh import plate_mesh
from sphfem.solid.model import Material, Structure

FACE_SEGMENTS = {"lower": 0, "end": 1, "upper": 2, "start": 3}


def faces_off_the_walls(mesh, tank):
    """Boundary segments of a solid that water can touch: not those lying on a tank wall
    (a baffle's clamped foot on the floor, a plate's ends against the side walls), which
    would push particles through the wall."""
    x = mesh.nodes[mesh.boundary]  # (n_seg, 2 nodes, 2)
    tol = 1e-9 * max(tank.length, tank.height)
    on_wall = np.zeros(len(mesh.boundary), dtype=bool)
    for axis, plane in ((0, 0.0), (0, tank.length), (1, 0.0), (1, tank.height)):
        on_wall |= np.all(np.abs(x[:, :, axis] - plane) < tol, axis=1)
    return np.nonzero(~on_wall)[0]


class SolidBody:
    """Built from a case's `Solid` entry (sphfem.case.Solid) and its structural solver."""

    def __init__(self, spec, solver, tank=None):
        self.spec = spec
        self.name = spec.name
        mesh = plate_mesh(
            spec.base,
            spec.length,
            spec.thickness,
            spec.elements_along,
            spec.elements_through,
            spec.direction,
        )
        clamped = {
            "start": [mesh.edge_nodes("start")],
            "end": [mesh.edge_nodes("end")],
            "both": [mesh.edge_nodes("start"), mesh.edge_nodes("end")],
            "none": [np.zeros(0, dtype=np.int64)],
            "all": [np.arange(len(mesh.nodes))],
        }[spec.clamp]
        m = spec.material
        self.mesh = mesh
        self.structure = Structure(
            mesh,
            Material(m.young, m.poisson, m.density, m.plane),
            np.unique(np.concatenate(clamped)),
            damping=spec.damping,
            lumped_mass=spec.lumped_mass,
            element=spec.element,
        )
        self.integrator = WilsonTheta(self.structure, solver.theta, solver.iterations)
        self.point_nodes = {
            name: int(np.argmin(np.hypot(*(mesh.nodes - np.asarray(p)).T)))
            for name, p in spec.points.items()
        }
        self.static_load = self._static_loads()
        # loads of a uniform unit acceleration along x and y (a tank that does not roll)
        self.unit_body_loads = (
            self.structure.body_force(1.0, 0.0),
            self.structure.body_force(0.0, 1.0),
        )
        self.state: SolidState | None = None
        self._shape_of, self._shape = None, None  # (u the shape is of, (displacement, x))
        # cumulative work on the solid: by the contact, by its loads (gravity, frame
        # forces, case loads); with its kinetic + strain energy the energy ledger closes
        self.work = np.zeros(2)  # (contact work, load work) [J/m]
        self.energy0 = None  # kinetic + strain less work, at the start
        # the segments water can touch: all, less those lying on the tank's walls
        self.contact_faces = (
            np.arange(len(mesh.boundary)) if tank is None else faces_off_the_walls(mesh, tank)
        )
        self.faces = np.ascontiguousarray(mesh.boundary[self.contact_faces])  # (n, 2) nodes

    def face_segments(self, face):
        """Boundary segment indices of a mesh face (the ring runs lower, end, upper, start)."""
        ni, nj = self.mesh.n_along, self.mesh.n_through
        sizes = [ni, nj, ni, nj]
        k = FACE_SEGMENTS[face]
        start = sum(sizes[:k])
        return np.arange(start, start + sizes[k])

    def _static_loads(self):
        s = self.structure
        total = np.zeros(s.n_free)
        for load in self.spec.loads:
            if load.type == "point":
                node = int(np.argmin(np.hypot(*(self.mesh.nodes - np.asarray(load.at)).T)))
                total += s.nodal_force(node, *load.force)
            else:
                total += s.pressure_load(load.pressure, self.face_segments(load.face))
        return total

    def body_load(self, motion, kin, gravity):
        """Gravity and the tank frame's forces on the current configuration."""
        s = self.structure
        bx, by = motion.uniform_body_force(kin, gravity)
        if kin.omega == 0.0 and kin.alpha == 0.0:  # uniform: no Euler, centrifugal, Coriolis
            ux, uy = self.unit_body_loads
            return bx * ux + by * uy + self.static_load
        x, v = self.mesh.nodes, np.zeros_like(self.mesh.nodes)
        if self.state is not None:
            x = self.positions()
            v = s.asm.expand(self.state.v).reshape(-1, 2)
        b = np.zeros_like(x)
        add_body_forces_serial(b, x, v, bx, by, kin.omega, kin.alpha, *motion.pivot)
        return s.body_force(b) + self.static_load

    def start(self, motion, kin, gravity):
        self.state = self.integrator.initial_state(self.body_load(motion, kin, gravity))
        self.start_ledger()

    def start_ledger(self):
        """The energy ledger's start: kinetic + strain energy less the work done so far."""
        self.energy0 = self.energy() - self.work.sum()

    def advance(self, motion, kin_now, kin_next, gravity, dt):
        r_now = self.body_load(motion, kin_now, gravity)
        r_next = self.body_load(motion, kin_next, gravity)
        u0 = self.state.u
        self.state = self.integrator.step(self.state, dt, r_now, r_next)
        self.work[1] += 0.5 * float((r_now + r_next) @ (self.state.u - u0))

    def displacement(self):
        """Full nodal displacement (n_nodes, 2), read-only."""
        return self._current_shape()[0]

    def positions(self):
        """Nodal positions now, mesh.nodes + displacement (n_nodes, 2), read-only."""
        return self._current_shape()[1]

    def _current_shape(self):
        # a coupled step asks for the shape some six times: computed once per state.u
        # (a new array each step; nothing writes into it in place)
        u_free = self.state.u
        if self._shape_of is not u_free:
            u = self.structure.asm.expand(u_free).reshape(-1, 2)
            x = self.mesh.nodes + u
            u.flags.writeable = x.flags.writeable = False
            self._shape_of, self._shape = u_free, (u, x)
        return self._shape

    def measure(self) -> dict[str, float]:
        s, st = self.structure, self.state
        u = self.displacement()
        row = {}
        for name, node in self.point_nodes.items():
            row[f"{self.name}_ux_{name}"] = u[node, 0]
            row[f"{self.name}_uy_{name}"] = u[node, 1]
        kinetic = s.kinetic_energy(st.v)
        strain = s.strain_energy(u.ravel(), st.modes)
        row[f"{self.name}_kinetic"] = kinetic
        row[f"{self.name}_strain"] = strain
        row[f"{self.name}_contact_work"] = self.work[0]
        row[f"{self.name}_load_work"] = self.work[1]
        # what the solid took in as work and does not hold: Wilson-theta's numerical
        # damping of its high modes, the frequencies an impulsive contact excites
        row[f"{self.name}_dissipated"] = self.work.sum() - (kinetic + strain - self.energy0)
        return row

    def columns(self) -> dict[str, str]:
        cols = {}
        for name in self.point_nodes:
            cols[f"{self.name}_ux_{name}"] = "m"
            cols[f"{self.name}_uy_{name}"] = "m"
        cols[f"{self.name}_kinetic"] = "J/m"
        cols[f"{self.name}_strain"] = "J/m"
        cols[f"{self.name}_contact_work"] = "J/m"
        cols[f"{self.name}_load_work"] = "J/m"
        cols[f"{self.name}_dissipated"] = "J/m"
        return cols

    ARRAYS = ("u", "v", "a", "modes")
    LEDGERS = ("work",)

    def energy(self) -> float:
        """Kinetic + strain energy [J/m]."""
        return self.structure.kinetic_energy(self.state.v) + self.structure.strain_energy(
            self.displacement().ravel(), self.state.modes
        )

    def arrays(self) -> dict[str, np.ndarray]:
        out = {f"{self.name}/{k}": getattr(self.state, k) for k in self.ARRAYS}
        out[f"{self.name}/energy0"] = np.array([self.energy0 or 0.0])
        return out | {f"{self.name}/{k}": getattr(self, k) for k in self.LEDGERS}

    def restore(self, arrays, t):
        self.state = SolidState(t, *(arrays[f"{self.name}/{k}"] for k in self.ARRAYS))
        for k in self.LEDGERS:
            if f"{self.name}/{k}" in arrays:  # absent from older checkpoints
                setattr(self, k, np.array(arrays[f"{self.name}/{k}"]))
        self.energy0 = float(arrays[f"{self.name}/energy0"][0])
